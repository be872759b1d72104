"""Pinhole camera with radial/tangential distortion, ``camera.json`` I/O, and a default placement.

Conventions follow OpenCV so that ``cv2.projectPoints`` is the reference: a world point X (mm)
goes to camera coordinates ``R @ X + t``, is divided by depth, distorted with
(k1, k2, p1, p2, k3) and mapped to pixels by K. The world is right-handed with Y up; the camera
looks along its +z axis with x to the right and y down in the image.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gpdmgraph.atomic import write_text
from gpdmgraph.errors import CameraError
from gpdmgraph.validate import check_array, check_int, check_number, load_json

CAMERA_KEYS = ("width", "height", "fps", "K", "R", "t", "dist")
MAX_IMAGE_SIDE = 16384
"""Largest accepted image width or height in pixels."""
_SHAPES = {"K": (3, 3), "R": (3, 3), "t": (3,), "dist": (5,)}


@dataclass(frozen=True)
class Camera:
    """A calibrated camera: image size (px), frame rate, intrinsics K, pose (R, t), distortion."""

    width: int
    height: int
    fps: float
    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))

    def __post_init__(self) -> None:
        for name, shape in _SHAPES.items():
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape:
                raise CameraError(f"field {name!r} must have shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise CameraError(f"field {name!r} has a non-finite value")
            object.__setattr__(self, name, value)
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CameraError(f"image size must be positive, got {self.width} x {self.height}")
        if not (math.isfinite(float(self.fps)) and float(self.fps) > 0):
            raise CameraError(f"field 'fps' must be positive, got {self.fps}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "fps", float(self.fps))
        K = self.K
        if K[0, 0] <= 0 or K[1, 1] <= 0 or abs(np.linalg.det(K)) < 1e-9:
            raise CameraError("field 'K' is not invertible (focal lengths must be positive)")
        if np.any(K[2] != (0.0, 0.0, 1.0)) or K[1, 0] != 0.0 or K[0, 1] != 0.0:
            raise CameraError("field 'K' must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] "
                              "(no skew, as OpenCV)")
        R = self.R
        if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise CameraError("field 'R' is not a rotation matrix")

    @property
    def focal(self) -> float:
        """Mean focal length in pixels (for converting mm radii to px at a depth)."""
        return 0.5 * float(self.K[0, 0] + self.K[1, 1])

    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates (mm): ``-R^T t``."""
        return -self.R.T @ self.t

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) mm -> camera coordinates (..., 3) mm."""
        points = np.asarray(points)
        dtype = np.float32 if points.dtype == np.float32 else np.float64
        return points @ self.R.T.astype(dtype) + self.t.astype(dtype)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (..., 2) of world points (..., 3) mm, all at once.

        Float32 input is projected in float32 (the likelihood's hot path); anything else in
        float64. Points at or behind the camera get a depth of 1e-3 mm instead of dividing by 0.
        """
        cam = self.to_camera(points)
        return self.project_camera(cam)

    def project_camera(self, cam: np.ndarray) -> np.ndarray:
        """Pixel coordinates (..., 2) of camera-frame points (..., 3) mm."""
        z = np.maximum(cam[..., 2], 1e-3)
        x = cam[..., 0] / z
        y = cam[..., 1] / z
        k1, k2, p1, p2, k3 = (float(v) for v in self.dist)
        if k1 or k2 or p1 or p2 or k3:
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            xy = x * y
            xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x)
            yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy
            x, y = xd, yd
        K = self.K
        u = K[0, 0] * x + K[0, 2]
        v = K[1, 1] * y + K[1, 2]
        return np.stack([u, v], axis=-1).astype(x.dtype, copy=False)

    def pixel_rays(self) -> np.ndarray:
        """Unit ray directions (H, W, 3) in world coordinates through every pixel centre."""
        import cv2

        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64),
                           np.arange(self.height, dtype=np.float64))
        pix = np.stack([u.ravel(), v.ravel()], axis=-1).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pix, self.K, self.dist).reshape(-1, 2)
        rays = np.concatenate([norm, np.ones((norm.shape[0], 1))], axis=1) @ self.R
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        return rays.reshape(self.height, self.width, 3)

    def to_dict(self) -> dict:
        """The ``camera.json`` content."""
        return {
            "width": self.width,
            "height": self.height,
            "fps": self.fps,
            "K": self.K.tolist(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "dist": self.dist.tolist(),
        }

    def save(self, path: str | Path) -> Path:
        """Write ``camera.json`` atomically; returns the path."""
        return write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def from_dict(cls, data: object, path: str | Path | None = None) -> Camera:
        """Validate a parsed ``camera.json``: a missing or malformed key is a CameraError."""
        if not isinstance(data, dict):
            raise CameraError("camera file must hold a JSON object", path)
        values = {}
        for key in CAMERA_KEYS:
            if key not in data:
                raise CameraError(f"missing key {key!r}", path)
            value = data[key]
            if key in _SHAPES:
                try:
                    array = np.asarray(value)
                except (TypeError, ValueError):
                    array = np.asarray(None)
                if array.dtype.kind not in "iuf" or array.shape != _SHAPES[key]:
                    raise CameraError(f"key {key!r} must be numbers of shape {_SHAPES[key]}",
                                      path)
                values[key] = check_array(array, key, shape=_SHAPES[key], error=CameraError,
                                          path=path)
            elif key in ("width", "height"):
                values[key] = check_int(value, f"key {key!r}", low=1, high=MAX_IMAGE_SIDE,
                                        error=CameraError, path=path)
            else:
                values[key] = check_number(value, f"key {key!r}", low=0.0, low_open=True,
                                           high=10000.0, error=CameraError, path=path)
        try:
            return cls(**values)
        except CameraError as exc:
            raise CameraError(str(exc), path) from None

    @classmethod
    def load(cls, path: str | Path) -> Camera:
        """Read and validate ``camera.json``."""
        path = Path(path)
        return cls.from_dict(load_json(path, error=CameraError, max_bytes=1 << 20), path)

    @classmethod
    def look_at(cls, eye: np.ndarray, target: np.ndarray, focal: float, width: int = 640,
                height: int = 480, fps: float = 60.0) -> Camera:
        """A distortion-free camera at ``eye`` (mm) looking at ``target``, world Y up."""
        eye = np.asarray(eye, dtype=np.float64)
        forward = np.asarray(target, dtype=np.float64) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, (0.0, 1.0, 0.0))
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        K = np.array([[focal, 0.0, width / 2.0], [0.0, focal, height / 2.0], [0.0, 0.0, 1.0]])
        return cls(width, height, fps, K, R, -R @ eye, np.zeros(5))

    @classmethod
    def default_for(cls, path_points: np.ndarray, width: int = 640, height: int = 480,
                    fps: float = 60.0, distance: float = 4500.0, height_mm: float = 1500.0,
                    azimuth_deg: float = 30.0, max_focal: float = 900.0,
                    margin_px: float = 24.0) -> Camera:
        """A HumanEva-like camera that keeps a subject's whole path in view.

        The camera stands ``height_mm`` above the ground, ``distance`` mm from the middle of
        the path (root positions (T, 3) mm), looking across the path's main direction turned by
        ``azimuth_deg`` (0 is a side view, 90 looks along the path). The default 30 sees the
        subject cross the view diagonally, both arms and both legs showing, with most of the
        path across the line of sight, which a monocular view measures far better than depth.
        The focal length is the largest (at most ``max_focal``) that keeps a 1.9 m tall, 0.9 m wide
        box around every path point ``margin_px`` inside the image.
        """
        path = np.asarray(path_points, dtype=np.float64).reshape(-1, 3)
        ground = path[:, [0, 2]]
        middle = 0.5 * (ground.min(axis=0) + ground.max(axis=0))
        centred = ground - ground.mean(axis=0)
        if np.abs(centred).max() > 1.0:
            direction = np.linalg.svd(centred, full_matrices=False)[2][0]
        else:
            direction = np.array([1.0, 0.0])
        normal = np.array([direction[1], -direction[0]])
        if normal[1] < 0:
            normal = -normal
        a = math.radians(azimuth_deg)
        view = np.array([math.cos(a) * normal[0] - math.sin(a) * normal[1],
                         math.sin(a) * normal[0] + math.cos(a) * normal[1]])
        eye = np.array([middle[0] + distance * view[0], height_mm, middle[1] + distance * view[1]])
        target = np.array([middle[0], 950.0, middle[1]])
        probe = cls.look_at(eye, target, 1.0, width, height, fps)
        offsets = np.array([[dx, dy, dz] for dx in (-450.0, 450.0) for dy in (0.0, 1900.0)
                            for dz in (-450.0, 450.0)])
        box = (np.column_stack([ground[:, 0], np.zeros(len(ground)), ground[:, 1]])[:, None]
               + offsets[None]).reshape(-1, 3)
        cam = probe.to_camera(box)
        if np.any(cam[:, 2] <= 100.0):
            raise CameraError(f"the path comes within 0.1 m of a camera {distance:.0f} mm away; "
                              "choose a larger distance")
        xn = np.abs(cam[:, 0] / cam[:, 2]).max()
        yn = np.abs(cam[:, 1] / cam[:, 2]).max()
        focal = min(max_focal, (width / 2.0 - margin_px) / xn, (height / 2.0 - margin_px) / yn)
        return cls.look_at(eye, target, focal, width, height, fps)

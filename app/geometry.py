"""Drawing helpers shared by the 3D scene and the exports, vectorised over cones and points.

* :func:`cones_mesh` turns the body model's 10 truncated cones of one pose into one triangle
  mesh (one scene message per body per frame instead of ten).
* :func:`draw_bodies` paints bodies' cones over a video frame, as the coach's 2D view and the
  overlay MP4 show them.
* :func:`weight_colors` maps particle weights to colours (dark blue, low, to yellow, high).
* :class:`Islands` places each latent space as its own small 3D island in the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.camera import Camera

TRACKED_RGB = (230, 120, 30)
TRUTH_RGB = (40, 170, 90)
PICKED_RGB = (60, 110, 230)


def cones_mesh(body: BodyModel, markers: np.ndarray, sections: int = 12,
               scale: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (10*(2S+2), 3) float32, faces (10*4S, 3) uint32) of one pose's cones, in
    ``scale`` units per mm (metres by default)."""
    starts, ends, r0, r1 = body.cones(np.asarray(markers, dtype=np.float64).reshape(15, 3))
    axis = ends - starts
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    w = np.where(length > 1e-9, axis / np.maximum(length, 1e-9), (0.0, 1.0, 0.0))
    helper = np.where(np.abs(w[:, :1]) < 0.9, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    u = np.cross(w, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(w, u)
    angles = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    ring = (np.cos(angles)[None, :, None] * u[:, None] + np.sin(angles)[None, :, None] * v[:, None])
    bottom = starts[:, None] + r0[:, None, None] * ring
    top = ends[:, None] + r1[:, None, None] * ring
    vertices = np.concatenate([bottom, top, starts[:, None], ends[:, None]], axis=1)
    n = sections
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1),
                            np.stack([np.full(n, 2 * n), j, i], 1),
                            np.stack([np.full(n, 2 * n + 1), n + i, n + j], 1)])
    offsets = (np.arange(len(starts)) * (2 * n + 2))[:, None, None]
    all_faces = (faces[None] + offsets).reshape(-1, 3)
    return ((vertices * scale).reshape(-1, 3).astype(np.float32),
            all_faces.astype(np.uint32))


def cone_polygons(body: BodyModel, camera: Camera, markers: np.ndarray) -> np.ndarray:
    """(10, 4, 2) image quads (px) of the cones' outlines seen from the camera."""
    starts, ends, r0, r1 = body.cones(np.asarray(markers, dtype=np.float64).reshape(15, 3))
    ends_pts = np.stack([starts, ends], axis=1)                  # (10, 2, 3)
    depth = np.maximum(camera.to_camera(ends_pts)[..., 2], 1.0)  # (10, 2)
    uv = camera.project(ends_pts)                                # (10, 2, 2)
    radius_px = np.stack([r0, r1], axis=1) * camera.focal / depth
    d = uv[:, 1] - uv[:, 0]
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
    side = normal[:, None] * radius_px[..., None]                # (10, 2, 2)
    return np.stack([uv[:, 0] + side[:, 0], uv[:, 1] + side[:, 1],
                     uv[:, 1] - side[:, 1], uv[:, 0] - side[:, 0]], axis=1)


def draw_bodies(image: np.ndarray, camera: Camera, body: BodyModel,
                bodies: list[tuple[np.ndarray, tuple[int, int, int], float]],
                scale: float = 1.0) -> np.ndarray:
    """A copy of ``image`` (RGB or BGR as the colours given) with each body's cones painted.

    ``bodies`` is a list of (markers (15, 3) mm, colour, fill opacity); ``scale`` is the image's
    size relative to the camera's (to draw on a downscaled frame).
    """
    out = image.copy()
    shift = 3
    for markers, color, alpha in bodies:
        quads = np.round(cone_polygons(body, camera, markers) * scale * (1 << shift)).astype(
            np.int32)
        layer = out.copy()
        cv2.fillPoly(layer, list(quads), color, lineType=cv2.LINE_AA, shift=shift)
        cv2.addWeighted(layer, alpha, out, 1.0 - alpha, 0.0, dst=out)
        cv2.polylines(out, list(quads), True, color, 1, lineType=cv2.LINE_AA, shift=shift)
    return out


_STOPS = np.array([[40, 30, 110], [30, 110, 170], [40, 180, 120], [250, 220, 40]], np.float64)


def weight_colors(weights: np.ndarray) -> np.ndarray:
    """(P, 3) uint8 colours of particle weights, scaled to the frame's largest weight."""
    w = np.asarray(weights, dtype=np.float64)
    top = w.max() if w.size and w.max() > 0 else 1.0
    x = np.clip(w / top, 0.0, 1.0) * (len(_STOPS) - 1)
    lo = np.minimum(np.floor(x).astype(np.intp), len(_STOPS) - 2)
    frac = (x - lo)[:, None]
    return (_STOPS[lo] * (1.0 - frac) + _STOPS[lo + 1] * frac).astype(np.uint8)


@dataclass(frozen=True)
class Islands:
    """Where each latent space is drawn: a centre and scale per space so its latent points fit
    in a cube of ``size`` metres, the islands in a row beside the body."""

    centers: np.ndarray   # (K, d) latent centre of each space
    scales: np.ndarray    # (K,) metres per latent unit
    origins: np.ndarray   # (K, 3) island centre in the scene (metres)

    @classmethod
    def fit(cls, latents: list[np.ndarray], size: float = 0.8, gap: float = 0.4,
            anchor: tuple[float, float, float] = (0.0, 2.4, -2.0),
            axis: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> Islands:
        """Islands for spaces whose latent points (N_k, d) are given, laid out in a row along
        ``axis`` centred on ``anchor``."""
        k = len(latents)
        centers, scales = [], []
        for z in latents:
            z = np.asarray(z, dtype=np.float64).reshape(-1, np.shape(z)[-1])
            lo, hi = z.min(axis=0), z.max(axis=0)
            centers.append(0.5 * (lo + hi))
            scales.append(size / max(float((hi - lo).max()), 1e-9))
        step = (np.arange(k) - 0.5 * (k - 1)) * (size + gap)
        direction = np.asarray(axis, dtype=np.float64)
        direction = direction / max(np.linalg.norm(direction), 1e-12)
        origins = np.asarray(anchor, dtype=np.float64) + step[:, None] * direction
        return cls(np.array(centers), np.array(scales), origins)

    def to_scene(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(P, 3) scene points of latent points z (P, d) in spaces (P,); d < 3 pads with 0."""
        space = np.asarray(space, dtype=np.intp)
        local = (np.asarray(z, dtype=np.float64) - self.centers[space]) * self.scales[space, None]
        if local.shape[1] < 3:
            local = np.pad(local, ((0, 0), (0, 3 - local.shape[1])))
        return (local[:, :3] + self.origins[space]).astype(np.float32)

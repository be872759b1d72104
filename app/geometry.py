"""Drawing helpers shared by the 3D scene and the exports, vectorised over cones and points.

* :func:`cones_mesh` turns the body model's 10 truncated cones of one pose into one triangle
  mesh (one scene message per body per frame instead of ten).
* :func:`draw_bodies` paints bodies' cones over a video frame, as the coach's 2D view and the
  overlay MP4 show them.
* :class:`Islands` places each latent space as its own small 3D island in the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gpdmgraph.vision.body import BodyModel, cones_mesh_arrays
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.likelihood import project_cones


def cones_mesh(body: BodyModel, markers: np.ndarray, sections: int = 12,
               scale: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (10*(2S+2), 3) float32, faces (10*4S, 3) uint32) of one pose's cones, in
    ``scale`` units per mm (metres by default)."""
    vertices, faces = cones_mesh_arrays(body, markers, sections)
    return (vertices * scale).astype(np.float32), faces.astype(np.uint32)


def cone_polygons(body: BodyModel, camera: Camera, markers: np.ndarray) -> np.ndarray:
    """(10, 4, 2) image quads (px) of the cones' outlines seen from the camera, as the
    likelihood projects them."""
    markers = np.asarray(markers, dtype=np.float64).reshape(1, 15, 3)
    return project_cones(markers, camera, body).corners()[0].astype(np.float64)


def draw_bodies(image: np.ndarray, camera: Camera, body: BodyModel,
                bodies: list[tuple[np.ndarray, tuple[int, int, int], float]],
                scale: float = 1.0) -> np.ndarray:
    """A copy of ``image`` (RGB or BGR as the colours given) with each body's cones painted.

    ``bodies`` is a list of (markers (15, 3) mm, colour, fill opacity[, outline px]): opacity 0
    draws the outline only; ``scale`` is the image's size relative to the camera's (to draw on
    a downscaled frame).
    """
    out = image.copy()
    shift = 3
    for markers, color, alpha, *outline in bodies:
        quads = np.round(cone_polygons(body, camera, markers) * scale * (1 << shift)).astype(
            np.int32)
        if alpha > 0:
            layer = out.copy()
            cv2.fillPoly(layer, list(quads), color, lineType=cv2.LINE_AA, shift=shift)
            cv2.addWeighted(layer, alpha, out, 1.0 - alpha, 0.0, dst=out)
        cv2.polylines(out, list(quads), True, color, outline[0] if outline else 1,
                      lineType=cv2.LINE_AA, shift=shift)
    return out


def fit_to_aspect(image: np.ndarray, aspect: float, fill: int = 24) -> np.ndarray:
    """``image`` padded (centred, with grey ``fill``) to the width / height ratio ``aspect``,
    so a viewer that stretches it to a window of that shape does not distort it."""
    h, w = image.shape[:2]
    if w / h < aspect:
        pad = int(round(h * aspect)) - w
        return cv2.copyMakeBorder(image, 0, 0, pad // 2, pad - pad // 2, cv2.BORDER_CONSTANT,
                                  value=(fill,) * 3)
    pad = int(round(w / aspect)) - h
    if pad <= 0:
        return image
    return cv2.copyMakeBorder(image, pad // 2, pad - pad // 2, 0, 0, cv2.BORDER_CONSTANT,
                              value=(fill,) * 3)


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

"""Picking a latent point with a click ray, without viser: which learned point or particle of an
island the ray passes nearest, and where its decoded pose is drawn."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.geometry import Islands
from gpdmgraph.vision.camera import Camera


@dataclass
class Pick:
    """A latent point the user clicked: where it is and the pose it decodes to."""

    space: int
    index: int
    kind: str                 # "training frame" or "particle"
    z: np.ndarray             # (d,)
    pose: np.ndarray | None   # (D,) decoded pose vector, None without a model
    markers: np.ndarray | None  # (15, 3) mm, placed beside the tracked body

    def describe(self) -> str:
        return f"space {self.space}, {self.kind} {self.index}"


def nearest_to_ray(points: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> int:
    """Index of the point (N, 3) nearest the ray (points behind the origin count as far)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / max(np.linalg.norm(d), 1e-12)
    rel = np.asarray(points, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    along = rel @ d
    dist = np.linalg.norm(rel - along[:, None] * d, axis=1)
    return int(np.argmin(np.where(along > 0, dist, np.inf)))


def pick_in_island(islands: Islands, space: int, trajectory: np.ndarray,
                   particles_space: np.ndarray, particles_z: np.ndarray,
                   origin, direction) -> tuple[str, int, np.ndarray]:
    """The learned point of ``trajectory`` (N, d) or the particle in ``space`` (of the frame's
    particles (P,), (P, d)) nearest the click ray: (kind, index, latent point). The index is
    the training frame's within the space, or the particle's among all particles."""
    mask = particles_space == space
    z_particles = particles_z[mask]
    z_all = np.concatenate([trajectory, z_particles]) if len(z_particles) else trajectory
    points = islands.to_scene(np.full(len(z_all), space), z_all)
    i = nearest_to_ray(points, np.asarray(origin), np.asarray(direction))
    if i < len(trajectory):
        return "training frame", i, z_all[i]
    return "particle", int(np.flatnonzero(mask)[i - len(trajectory)]), z_all[i]


def side_offset_mm(camera: Camera | None) -> np.ndarray:
    """(2,) ground offset (mm) of one metre to the right as the video camera sees it (+x
    without a camera): where a picked pose stands beside the tracked body."""
    if camera is None:
        return np.array([1000.0, 0.0])
    right = camera.R[0, [0, 2]]
    return 1000.0 * right / max(np.linalg.norm(right), 1e-9)

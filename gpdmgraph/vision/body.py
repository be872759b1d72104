"""The tracker's body model: the 10 truncated cones of the HumanEva baseline (Sigal et al. 2010).

Each cone runs between two of the 15 evaluation markers (order ``MARKER_NAMES``), with a radius at
its start and at its end in mm; the calves run on past the ankle markers down to the soles, so
that they cover the feet, which the 10 cones have no part for (an uncovered pair of feet makes
the silhouette terms pull the body towards the camera, where its legs reach lower in the image).
Radii are fixed fractions of the segment lengths of one reference pose, so the model scales with
the skeleton it is built from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CONE_NAMES = ("torso", "head", "lupperarm", "llowerarm", "rupperarm", "rlowerarm",
              "lthigh", "lcalf", "rthigh", "rcalf")
# (start, end) marker indices into MARKER_NAMES
# ("pelvis", "thorax", "head", "lshoulder", "lelbow", "lwrist", "rshoulder", "relbow", "rwrist",
#  "lhip", "lknee", "lankle", "rhip", "rknee", "rankle").
CONE_MARKERS = np.array([(0, 1), (1, 2), (3, 4), (4, 5), (6, 7), (7, 8),
                         (9, 10), (10, 11), (12, 13), (13, 14)], dtype=np.intp)
ANKLES = np.array([11, 14], dtype=np.intp)
"""The ankle markers, where the calves' axes turn down to the soles."""
# (start, end) radius as a fraction of the cone's own length: a torso about 24 cm across, a
# neck-and-head cone widening to the skull, arms and legs tapering towards the hands and feet.
RADIUS_FRACTIONS = np.array([
    (0.30, 0.33),   # torso: pelvis -> thorax
    (0.22, 0.36),   # head: thorax -> top of the head
    (0.17, 0.14),   # left upper arm: shoulder -> elbow
    (0.17, 0.14),   # left lower arm: elbow -> wrist
    (0.17, 0.14),   # right upper arm
    (0.17, 0.14),   # right lower arm
    (0.19, 0.13),   # left thigh: hip -> knee
    (0.13, 0.09),   # left calf: knee -> ankle
    (0.19, 0.13),   # right thigh
    (0.13, 0.09),   # right calf
])


@dataclass(frozen=True)
class BodyModel:
    """Cone radii (10, 2) in mm (column 0 at the cone's start marker, column 1 at its end), and
    the height of the soles below the ankle markers (mm), where the feet meet the floor."""

    radii: np.ndarray
    sole_mm: float = 60.0

    def __post_init__(self) -> None:
        radii = np.asarray(self.radii, dtype=np.float64)
        if radii.shape != (len(CONE_NAMES), 2) or not np.all(radii > 0):
            raise ValueError(f"radii must be positive with shape (10, 2), got {radii.shape}")
        object.__setattr__(self, "radii", radii)

    @classmethod
    def from_markers(cls, markers: np.ndarray) -> BodyModel:
        """Scale the cones to a skeleton from its markers (15, 3) or (T, 15, 3) mm."""
        markers = np.asarray(markers, dtype=np.float64).reshape(-1, 15, 3)
        lengths = np.median(segment_lengths(markers), axis=0)
        # left and right limbs share one size, as one person's do
        return cls(RADIUS_FRACTIONS * _symmetric(lengths)[:, None])

    def scaled(self, radius_scale: float = 1.0, sole_mm: float | None = None) -> BodyModel:
        """The same body with every radius times ``radius_scale`` (and another sole height)."""
        return BodyModel(self.radii * radius_scale,
                         self.sole_mm if sole_mm is None else float(sole_mm))

    def cone_points(self, markers: np.ndarray, dtype: type = np.float64) -> np.ndarray:
        """The markers (..., 15, 3) mm with the ankles lowered ``sole_mm`` to the soles: the
        points the cones run between."""
        points = np.array(markers, dtype=dtype)
        points[..., ANKLES, 1] -= dtype(self.sole_mm)
        return points

    def cones(self, markers: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(starts (..., 10, 3), ends (..., 10, 3), r0 (10,), r1 (10,)) for markers (..., 15, 3)."""
        markers = self.cone_points(markers)
        return (markers[..., CONE_MARKERS[:, 0], :], markers[..., CONE_MARKERS[:, 1], :],
                self.radii[:, 0], self.radii[:, 1])

    def meshes(self, markers: np.ndarray, sections: int = 24) -> list:
        """The 10 cones of one pose (15, 3) mm as closed ``trimesh.Trimesh`` frusta (mm)."""
        starts, ends, r0, r1 = self.cones(np.asarray(markers, dtype=np.float64).reshape(15, 3))
        return [frustum_mesh(a, b, ra, rb, sections) for a, b, ra, rb in zip(starts, ends, r0, r1,
                                                                               strict=True)]


def segment_lengths(markers: np.ndarray) -> np.ndarray:
    """Lengths (..., 10) mm of the 10 cone axes."""
    markers = np.asarray(markers)
    return np.linalg.norm(markers[..., CONE_MARKERS[:, 1], :] - markers[..., CONE_MARKERS[:, 0], :],
                          axis=-1)


def _symmetric(lengths: np.ndarray) -> np.ndarray:
    """Average each left segment with its right twin (cones 2-5 arms, 6-9 legs)."""
    out = lengths.copy()
    for left, right in ((2, 4), (3, 5), (6, 8), (7, 9)):
        out[left] = out[right] = 0.5 * (lengths[left] + lengths[right])
    return out


def frustum_mesh(start: np.ndarray, end: np.ndarray, r_start: float, r_end: float,
                 sections: int = 24):
    """A closed truncated cone from ``start`` to ``end`` (mm) as a ``trimesh.Trimesh``."""
    import trimesh

    start = np.asarray(start, dtype=np.float64)
    axis = np.asarray(end, dtype=np.float64) - start
    length = float(np.linalg.norm(axis))
    w = axis / length if length > 1e-9 else np.array([0.0, 1.0, 0.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(w, helper)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    angles = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    ring = np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v
    vertices = np.concatenate([start + r_start * ring, start + axis + r_end * ring,
                               start[None], (start + axis)[None]])
    i = np.arange(sections)
    j = (i + 1) % sections
    n = sections
    sides = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1)])
    bottom = np.stack([np.full(n, 2 * n), j, i], 1)
    top = np.stack([np.full(n, 2 * n + 1), n + i, n + j], 1)
    return trimesh.Trimesh(vertices, np.concatenate([sides, bottom, top]), process=False)

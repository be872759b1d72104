"""The tracker's body model: the 10 truncated cones of the HumanEva baseline (Sigal et al. 2010).

Each cone runs between two of the 15 evaluation markers (order ``MARKER_NAMES``), with a radius at
its start and at its end in mm; the calves run on past the ankle markers down to the soles, so
that they cover the feet, which the 10 cones have no part for (an uncovered pair of feet makes
the silhouette terms pull the body towards the camera, where its legs reach lower in the image).
The torso's cross-section is an ellipse, wider than deep, as in the baseline's elliptical cones;
the other nine are round. Radii are fixed fractions of the segment lengths of one reference pose,
so the model scales with the skeleton it is built from. The hands reach on past the wrists
(``hand_fraction`` of the forearm); the likelihood counts them only as covering foreground.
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
PELVIS, THORAX, LSHOULDER, RSHOULDER, LHIP, RHIP = 0, 1, 3, 6, 9, 12
WRISTS, ELBOWS = np.array([5, 8], dtype=np.intp), np.array([4, 7], dtype=np.intp)
# (start, end) radius as a fraction of the cone's own length: a torso about 32 cm across the hips
# and 39 cm across the shoulders (and 20 cm deep, TORSO_DEPTH_FRACTIONS), a neck-and-head cone
# widening to the skull, arms and legs tapering towards the hands and feet.
RADIUS_FRACTIONS = np.array([
    (0.42, 0.52),   # torso, half-width across the hips and the shoulders: pelvis -> thorax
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
TORSO_DEPTH_FRACTIONS = np.array([0.27, 0.27])
"""The torso's half-depth front to back at the pelvis and the thorax, as fractions of its length."""


@dataclass(frozen=True)
class BodyModel:
    """Cone radii (10, 2) in mm (column 0 at the cone's start marker, column 1 at its end), the
    torso's half-depth (2,) mm front to back at the pelvis and the thorax, the height of the
    soles below the ankle markers (mm), where the feet meet the floor, how far the hands
    reach on past the wrists, as a share of the forearm (elbow to wrist), and the floor's
    height (world y, mm), below which no sole goes.

    Every cone is round except the torso, whose cross-section is an ellipse: ``radii[0]`` is its
    half-width across the shoulders and hips, ``torso_depth`` its half-depth (a chest is about
    half as deep as it is wide, so a round torso is too narrow seen from the front and too wide
    seen from the side).
    """

    radii: np.ndarray
    sole_mm: float = 60.0
    torso_depth: np.ndarray | None = None
    hand_fraction: float = 0.3
    floor_mm: float | None = 0.0
    """The soles stop at the floor: an ankle lower than ``sole_mm`` above it (a crouch, a foot
    rolled onto its edge) puts its sole on the floor, not under it. A sole 30 mm too low in the
    image reads as about 100 mm further away through the ground-contact term, and on the gesture
    capture the true poses were tracked 100 mm too far (``benchmarks/root_diagnostics.py``).
    None: no floor, the soles always ``sole_mm`` below the ankles."""

    def __post_init__(self) -> None:
        radii = np.asarray(self.radii, dtype=np.float64)
        if radii.shape != (len(CONE_NAMES), 2) or not np.all(radii > 0):
            raise ValueError(f"radii must be positive with shape (10, 2), got {radii.shape}")
        depth = radii[0] if self.torso_depth is None else np.asarray(self.torso_depth, float)
        if depth.shape != (2,) or not np.all(depth > 0):
            raise ValueError(f"torso_depth must be two positive mm, got {depth}")
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "torso_depth", depth)

    @classmethod
    def from_markers(cls, markers: np.ndarray) -> BodyModel:
        """Scale the cones to a skeleton from its markers (15, 3) or (T, 15, 3) mm."""
        markers = np.asarray(markers, dtype=np.float64).reshape(-1, 15, 3)
        lengths = np.median(segment_lengths(markers), axis=0)
        # left and right limbs share one size, as one person's do
        return cls(RADIUS_FRACTIONS * _symmetric(lengths)[:, None],
                   torso_depth=TORSO_DEPTH_FRACTIONS * lengths[0])

    def scaled(self, radius_scale: float = 1.0, sole_mm: float | None = None) -> BodyModel:
        """The same body with every radius times ``radius_scale`` (and another sole height)."""
        return BodyModel(self.radii * radius_scale,
                         self.sole_mm if sole_mm is None else float(sole_mm),
                         self.torso_depth * radius_scale, self.hand_fraction, self.floor_mm)

    def cone_points(self, markers: np.ndarray, dtype: type = np.float64) -> np.ndarray:
        """The markers (..., 15, 3) mm (world) with the ankles lowered ``sole_mm`` to the soles,
        but not below the floor: the points the cones run between."""
        points = np.array(markers, dtype=dtype)
        points[..., ANKLES, 1] -= dtype(self.sole_mm)
        if self.floor_mm is not None:
            points[..., ANKLES, 1] = np.maximum(points[..., ANKLES, 1], dtype(self.floor_mm))
        return points

    def hand_tips(self, points: np.ndarray) -> np.ndarray:
        """(..., 2, 3) the left and right hand tips for markers or cone points (..., 15, 3): each
        wrist moved on along its forearm by ``hand_fraction`` (in any frame the markers are in)."""
        wrists = points[..., WRISTS, :]
        return wrists + points.dtype.type(self.hand_fraction) * (wrists - points[..., ELBOWS, :])

    def torso_half_widths(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) half-widths (mm) of the torso's outline at the pelvis and the thorax, seen
        from the origin, for cone points (..., 15, 3) in camera coordinates (mm).

        An elliptical section (half-width ``a`` along the body's left-right axis ``l``,
        half-depth ``b`` along its front-back axis ``s``) seen along a ray ``e`` shows its extent
        across both the torso's axis and the ray, ``sqrt((a e.s)^2 + (b e.l)^2) / |e'|`` with
        ``e'`` the ray's part across the axis. Vectorised over poses, in the points' dtype.
        """
        dtype = points.dtype.type
        eps = dtype(1e-6)
        axis = _unit(points[..., THORAX, :] - points[..., PELVIS, :], eps)
        across = (points[..., RSHOULDER, :] - points[..., LSHOULDER, :]
                  + points[..., RHIP, :] - points[..., LHIP, :])
        left_right = _unit(across - np.einsum("...i,...i->...", across, axis)[..., None] * axis,
                           eps)
        front_back = np.cross(axis, left_right)
        ends = points[..., [PELVIS, THORAX], :]                         # (..., 2, 3) the rays
        along_l = np.einsum("...ki,...i->...k", ends, left_right)
        along_s = np.einsum("...ki,...i->...k", ends, front_back)
        a, b = self.radii[0].astype(dtype), self.torso_depth.astype(dtype)
        across_sq = np.maximum(along_l * along_l + along_s * along_s, eps)
        return np.sqrt((a * a * along_s * along_s + b * b * along_l * along_l) / across_sq)

    def sections(self, markers: np.ndarray) -> tuple[np.ndarray, ...]:
        """The cones of one pose (15, 3) mm as elliptical frusta: (starts (10, 3), ends (10, 3),
        u (10, 3), v (10, 3), start semi-axes (10, 2), end semi-axes (10, 2)), with u, v unit
        vectors across each axis (the torso's u left-right, v front-back) and the semi-axes
        along u and v."""
        points = self.cone_points(np.asarray(markers, dtype=np.float64).reshape(15, 3))
        starts, ends = points[CONE_MARKERS[:, 0]], points[CONE_MARKERS[:, 1]]
        w = _unit(ends - starts, 1e-9)
        w[np.linalg.norm(ends - starts, axis=1) < 1e-9] = (0.0, 1.0, 0.0)
        helper = np.where(np.abs(w[:, :1]) < 0.9, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        u = _unit(np.cross(w, helper), 1e-9)
        across = points[RSHOULDER] - points[LSHOULDER] + points[RHIP] - points[LHIP]
        across -= (across @ w[0]) * w[0]
        if np.linalg.norm(across) > 1e-6:
            u[0] = across / np.linalg.norm(across)
        v = np.cross(w, u)
        semi0 = np.repeat(self.radii[:, :1], 2, axis=1)
        semi1 = np.repeat(self.radii[:, 1:], 2, axis=1)
        semi0[0, 1], semi1[0, 1] = self.torso_depth
        return starts, ends, u, v, semi0, semi1

    def meshes(self, markers: np.ndarray, sections: int = 24) -> list:
        """The 10 cones of one pose (15, 3) mm as closed ``trimesh.Trimesh`` frusta (mm)."""
        import trimesh

        vertices, faces = cones_mesh_arrays(self, markers, sections)
        per = 2 * sections + 2
        return [trimesh.Trimesh(vertices[k * per:(k + 1) * per], faces[:4 * sections],
                                process=False) for k in range(len(CONE_NAMES))]


def cones_mesh_arrays(body: BodyModel, markers: np.ndarray, sections: int = 24
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (10 (2S + 2), 3) mm, faces (10 4S, 3)) of one pose's 10 closed frusta as one
    triangle mesh: per cone a ring of S points at each end, then the two end centres."""
    starts, ends, u, v, semi0, semi1 = body.sections(markers)
    angles = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    cos, sin = np.cos(angles)[None, :, None], np.sin(angles)[None, :, None]

    def ring(centres: np.ndarray, semi: np.ndarray) -> np.ndarray:
        return (centres[:, None] + semi[:, None, :1] * cos * u[:, None]
                + semi[:, None, 1:] * sin * v[:, None])

    vertices = np.concatenate([ring(starts, semi0), ring(ends, semi1), starts[:, None],
                               ends[:, None]], axis=1)
    n = sections
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1),
                            np.stack([np.full(n, 2 * n), j, i], 1),
                            np.stack([np.full(n, 2 * n + 1), n + i, n + j], 1)])
    offsets = (np.arange(len(starts)) * (2 * n + 2))[:, None, None]
    return vertices.reshape(-1, 3), (faces[None] + offsets).reshape(-1, 3)


def _unit(vectors: np.ndarray, eps: float) -> np.ndarray:
    """Vectors (..., 3) scaled to unit length (near-zero ones stay near zero)."""
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), eps)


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

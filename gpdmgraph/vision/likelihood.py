"""Edge + bidirectional silhouette log-likelihood of many poses at once (HumanEva baseline).

For P poses (markers (P, 15, 3) mm) the 10 cones are projected to image trapezoids: the cone's
axis between its two projected end points (markers, the calves ending at the soles), with
half-widths ``f * r / depth`` at each end (for the elliptical torso, ``r`` is its outline's
half-width seen from the camera). Three costs, each a mean in [0, 1] (Deutscher and
Reid; Sigal, Balan and Black 2010):

* edge: ``(1 - e)^2`` averaged over points on each trapezoid's two long sides, read off the
  blurred edge map;
* model outside the foreground: ``1 - fg`` averaged over points filling each trapezoid (area
  weighted), read off a blurred foreground;
* foreground not covered by the model: the share of a grid sample of foreground pixels that lie
  in no trapezoid, with a soft margin of ``coverage_margin_px`` so the cost changes smoothly.
  Here the lower arms reach on over the hands (``BodyModel.hand_fraction``): a hand explains the
  foreground it covers (from behind the torso it is often all the image shows of a far arm),
  but the wrist's bend is not modelled, so the hands' edges and overlap with the background are
  not scored.

``log p = -(edge_weight * edge + outside_weight * outside + uncovered_weight * uncovered)``.
Everything is array arithmetic on (P, 10, samples) in float32: gathers from the observation's
precomputed maps, and one small matrix product per block of poses for the coverage test.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gpdmgraph.vision.body import CONE_MARKERS, CONE_NAMES, BodyModel
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.observe import Observation

CALVES = [CONE_NAMES.index("lcalf"), CONE_NAMES.index("rcalf")]
"""The cones that end at the soles."""
LOWER_ARMS = [CONE_NAMES.index("llowerarm"), CONE_NAMES.index("rlowerarm")]
"""The cones that reach on to the hands in the coverage term."""
_BLOCK = 64  # poses per coverage block: keeps the (block, 40, N) product in cache


@dataclass(frozen=True)
class LikelihoodSettings:
    """Weights and sample counts of the likelihood; saved with every run."""

    edge_weight: float = 12.0
    """Log-likelihood per unit of edge cost (mean ``(1 - edge)^2`` on the cones' sides)."""
    outside_weight: float = 12.0
    """Log-likelihood per unit of model area lying outside the foreground."""
    uncovered_weight: float = 12.0
    """Log-likelihood per unit of foreground area the model leaves uncovered."""
    edge_samples: int = 8
    """Points sampled along each of a cone's two projected sides."""
    fill_along: int = 5
    """Rows of points filling each cone's projection, along its axis."""
    fill_across: int = 3
    """Points per row filling each cone's projection, across its axis."""
    ground_weight: float = 12.0
    """Log-likelihood per unit of ground-contact cost (how far, as a share of
    ``ground_cap_px``, the nearer sole lies from where the silhouette meets the floor)."""
    ground_cap_px: float = 20.0
    """Sole-to-floor-contact distance (px) at which the ground-contact cost saturates."""
    coverage_margin_px: float = 2.0
    """Width (px) of the soft boundary in the coverage test: a foreground point this far inside
    a cone counts fully covered, this far outside not at all."""


@dataclass(frozen=True)
class ProjectedCones:
    """The 10 cones of P poses in the image (all float32, px)."""

    start: np.ndarray   # (P, 10, 2)
    end: np.ndarray     # (P, 10, 2) (the calves' ends are the soles)
    axis: np.ndarray    # (P, 10, 2) unit direction start -> end
    length: np.ndarray  # (P, 10)
    r0: np.ndarray      # (P, 10) half-width at the start
    r1: np.ndarray      # (P, 10) half-width at the end
    depth: np.ndarray   # (P, 10) mean camera depth (mm) of the cone's two ends
    hands: np.ndarray   # (P, 2, 2) the left and right hand tips

    @property
    def normal(self) -> np.ndarray:
        return np.stack([-self.axis[..., 1], self.axis[..., 0]], axis=-1)

    def reaching_hands(self) -> ProjectedCones:
        """The same cones with the lower arms running on to the hand tips."""
        end, axis, length = self.end.copy(), self.axis.copy(), self.length.copy()
        d = self.hands - self.start[:, LOWER_ARMS]
        reach = np.maximum(np.sqrt((d * d).sum(axis=-1)), np.float32(1e-3))
        end[:, LOWER_ARMS], axis[:, LOWER_ARMS], length[:, LOWER_ARMS] = \
            self.hands, d / reach[..., None], reach
        return replace(self, end=end, axis=axis, length=length)

    def corners(self) -> np.ndarray:
        """(P, 10, 4, 2) px corners of each cone's trapezoid, going round it."""
        n = self.normal
        side0, side1 = self.r0[..., None] * n, self.r1[..., None] * n
        return np.stack([self.start + side0, self.end + side1, self.end - side1,
                         self.start - side0], axis=-2)


def project_cones(markers: np.ndarray, camera: Camera, body: BodyModel) -> ProjectedCones:
    """Project the cones of markers (P, 15, 3) mm to image trapezoids."""
    m = body.cone_points(np.reshape(markers, (-1, 15, 3)), np.float32)
    cam = camera.to_camera(m)
    pix = camera.project_camera(cam)
    depth = np.maximum(cam[..., 2], np.float32(1.0))
    a = pix[:, CONE_MARKERS[:, 0]]
    b = pix[:, CONE_MARKERS[:, 1]]
    f = np.float32(camera.focal)
    r0 = f * body.radii[:, 0].astype(np.float32) / depth[:, CONE_MARKERS[:, 0]]
    r1 = f * body.radii[:, 1].astype(np.float32) / depth[:, CONE_MARKERS[:, 1]]
    torso = f * body.torso_half_widths(cam) / depth[:, CONE_MARKERS[0]]   # (P, 2) elliptical
    r0[:, 0], r1[:, 0] = torso[:, 0], torso[:, 1]
    d = b - a
    length = np.sqrt((d * d).sum(axis=-1))
    length = np.maximum(length, np.float32(1e-3))
    mean_depth = 0.5 * (depth[:, CONE_MARKERS[:, 0]] + depth[:, CONE_MARKERS[:, 1]])
    hands = camera.project_camera(body.hand_tips(cam))
    return ProjectedCones(a, b, d / length[..., None], length, r0, r1, mean_depth, hands)


def _gather(padded: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Nearest-pixel values of a 1-px zero-padded map at image coordinates (x, y)."""
    h, w = padded.shape
    ix = np.clip(np.rint(x).astype(np.int32) + 1, 0, w - 1)
    iy = np.clip(np.rint(y).astype(np.int32) + 1, 0, h - 1)
    return padded.ravel()[iy * w + ix]


def _points(cones: ProjectedCones, t: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image points ``start + t L u + s r(t) n`` for fractions t (K,) and side offsets s (K,)."""
    t = t.astype(np.float32)
    s = s.astype(np.float32)
    along = cones.length[..., None] * t                                    # (P, 10, K)
    across = (cones.r0[..., None] + (cones.r1 - cones.r0)[..., None] * t) * s
    ux, uy = cones.axis[..., 0:1], cones.axis[..., 1:2]
    x = cones.start[..., 0:1] + along * ux - across * uy
    y = cones.start[..., 1:2] + along * uy + across * ux
    return x, y


# Which cones can hide which cone's edges: arms and torso hide each other, and each leg hides
# the other. These are the occlusions of walking and gestures seen from the side; a cone's edge
# point is hidden when it lies inside one of these cones and that cone is nearer the camera.
_OCCLUDERS = {0: (2, 3, 4, 5), 2: (0,), 3: (0,), 4: (0,), 5: (0,),
              6: (8, 9), 7: (8, 9), 8: (6, 7), 9: (6, 7)}


def _pairs() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The (cone, occluder) pairs of ``_OCCLUDERS`` sorted by cone: cone and occluder indices,
    the start of each cone's run of pairs (for reduceat) and the cones that have occluders."""
    cone = np.array([c for c, occ in _OCCLUDERS.items() for _ in occ], dtype=np.intp)
    occluder = np.array([o for occ in _OCCLUDERS.values() for o in occ], dtype=np.intp)
    starts = np.flatnonzero(np.r_[True, cone[1:] != cone[:-1]])
    return cone, occluder, starts, cone[starts]


_PAIRS = _pairs()


def _visible(cones: ProjectedCones, depth: np.ndarray, x: np.ndarray, y: np.ndarray
             ) -> np.ndarray:
    """(P, 10 * K) float32: 1 where an edge point (x, y (P, 10, K)) is not hidden by a nearer
    cone (per ``_OCCLUDERS``, cones' mean depths (P, 10) deciding which is nearer).

    Every (cone, occluder) pair tests all K points of its cone at once: (P, pairs, K) arrays,
    with the occluder's geometry (P, pairs, 1) broadcast along the points.
    """
    cone, occ, starts, tested = _PAIRS
    ux, uy = cones.axis[:, occ, 0:1], cones.axis[:, occ, 1:2]
    length = cones.length[:, occ, None]
    half = np.float32(0.5) * length
    r0 = cones.r0[:, occ, None]
    slope = (cones.r1[:, occ, None] - r0) / length
    # in place where it can be: these (P, pairs, K) arrays are most of the edge term's time
    dx = x[:, cone]
    dx -= cones.start[:, occ, 0:1]
    dy = y[:, cone]
    dy -= cones.start[:, occ, 1:2]
    t = dx * ux
    t += dy * uy                                      # along the occluder's axis
    dx *= uy
    dy *= ux
    dx -= dy
    across = np.abs(dx, out=dx)                       # distance from it
    hidden = np.abs(np.subtract(t, half, out=dy), out=dy) <= half
    t *= slope
    t += r0                                           # the occluder's radius there
    hidden &= across <= t
    hidden &= (depth[:, occ] < depth[:, cone])[..., None]
    visible = np.ones(x.shape, np.float32)
    visible[:, tested] = ~np.logical_or.reduceat(hidden, starts, axis=1)
    return visible.reshape(len(x), -1)


def edge_cost(cones: ProjectedCones, obs: Observation, settings: LikelihoodSettings) -> np.ndarray:
    """(P,) mean ``(1 - edge)^2`` over the visible points on the cones' projected sides."""
    k = settings.edge_samples
    t = np.tile((np.arange(k) + 0.5) / k, 2)
    s = np.repeat([-1.0, 1.0], k)
    x, y = _points(cones, t, s)
    miss = 1.0 - _gather(obs.edges_padded, x, y)
    visible = _visible(cones, cones.depth, x, y)
    total = (miss * miss).reshape(len(x), -1)
    return (total * visible).sum(axis=1) / np.maximum(visible.sum(axis=1), np.float32(1.0))


def outside_cost(cones: ProjectedCones, obs: Observation,
                 settings: LikelihoodSettings) -> np.ndarray:
    """(P,) share of the model's projected area (area weighted over cones) off the foreground."""
    na, nc = settings.fill_along, settings.fill_across
    t = np.repeat((np.arange(na) + 0.5) / na, nc)
    s = np.tile((np.arange(nc) + 0.5) / nc * 2.0 - 1.0, na)
    x, y = _points(cones, t, s)
    off = 1.0 - _gather(obs.fg_soft, x, y).mean(axis=-1)                    # (P, 10)
    area = cones.length * (cones.r0 + cones.r1)
    return (off * area).sum(axis=1) / np.maximum(area.sum(axis=1), np.float32(1e-6))


def uncovered_cost(cones: ProjectedCones, obs: Observation,
                   settings: LikelihoodSettings) -> np.ndarray:
    """(P,) share of sampled foreground pixels that fall in none of the pose's cones (the lower
    arms reaching on to the hands).

    A point q is inside a trapezoid when four affine functions of q are all <= 0: -t, t - L,
    s - r(t) and -s - r(t) (t along the axis, s across it). Their coefficients for every pose and
    cone form one (P * 40, 3) matrix, so the test of all points is a matrix product; the signed
    margin max-over-sides, min-over-cones becomes a soft coverage through a linear ramp.
    """
    q = obs.fg_points
    n_poses = cones.length.shape[0]
    if len(q) == 0:
        return np.zeros(n_poses, np.float32)
    cones = cones.reaching_hands()
    ux, uy = cones.axis[..., 0], cones.axis[..., 1]
    nx, ny = -uy, ux
    ax, ay = cones.start[..., 0], cones.start[..., 1]
    ua = ux * ax + uy * ay
    na = nx * ax + ny * ay
    k = (cones.r1 - cones.r0) / cones.length
    coef = np.stack([
        np.stack([-ux, -uy, ua], axis=-1),
        np.stack([ux, uy, -ua - cones.length], axis=-1),
        np.stack([nx - k * ux, ny - k * uy, -na + k * ua - cones.r0], axis=-1),
        np.stack([-nx - k * ux, -ny - k * uy, na + k * ua - cones.r0], axis=-1),
    ], axis=1).astype(np.float32)                                           # (P, 4, 10, 3)
    qh = np.concatenate([q.T, np.ones((1, len(q)), np.float32)]).astype(np.float32)  # (3, N)
    covered = np.empty(n_poses, np.float32)
    half = np.float32(0.5 / settings.coverage_margin_px)
    for lo in range(0, n_poses, _BLOCK):
        block = coef[lo:lo + _BLOCK]
        g = (block.reshape(-1, 3) @ qh).reshape(len(block), 4, 10, -1)
        # sides outermost, then cones: both reductions combine whole contiguous slabs, in place
        np.maximum(g[:, 0], g[:, 1], out=g[:, 0])
        np.maximum(g[:, 2], g[:, 3], out=g[:, 2])
        margin = np.maximum(g[:, 0], g[:, 2], out=g[:, 0]).min(axis=1)      # (B, N)
        margin *= -half
        margin += np.float32(0.5)
        covered[lo:lo + _BLOCK] = np.clip(margin, 0.0, 1.0, out=margin).mean(axis=1)
    return 1.0 - covered


def ground_cost(cones: ProjectedCones, obs: Observation,
                settings: LikelihoodSettings) -> np.ndarray:
    """(P,) ground-contact cost in [0, 1]: the depth cue of a monocular view.

    The calves' projected ends are the soles (``body.sole_mm`` below the ankle markers); their
    distance to the nearest floor-contact pixel of the silhouette (the bottom of the feet) is
    read off the observation's distance map; the cost is the nearer foot's distance as a share of
    ``ground_cap_px`` (one foot may be in the air). Moving the body along the camera's depth
    axis moves its soles up or down the image while its outline hardly changes, so this term
    pins the depth that the silhouette and edge terms leave nearly free.
    """
    pix = cones.end[:, CALVES]                                              # (P, 2, 2)
    distance = _gather(obs.floor_px, pix[..., 0], pix[..., 1])
    cap = np.float32(settings.ground_cap_px)
    return (np.minimum(distance, cap) / cap).min(axis=1)


def likelihood_terms(markers: np.ndarray, observation: Observation, camera: Camera,
                     body: BodyModel, settings: LikelihoodSettings = LikelihoodSettings()
                     ) -> dict[str, np.ndarray]:
    """The four costs (P,) each in [0, 1]: ``edge``, ``outside``, ``uncovered``, ``ground``."""
    cones = project_cones(markers, camera, body)
    return {"edge": edge_cost(cones, observation, settings),
            "outside": outside_cost(cones, observation, settings),
            "uncovered": uncovered_cost(cones, observation, settings),
            "ground": ground_cost(cones, observation, settings)}


def log_likelihood(markers: np.ndarray, observation: Observation, camera: Camera,
                   body: BodyModel, settings: LikelihoodSettings = LikelihoodSettings()
                   ) -> np.ndarray:
    """(P,) float64 log-likelihood (up to a constant) of poses given by markers (P, 15, 3) mm."""
    terms = likelihood_terms(markers, observation, camera, body, settings)
    total = (settings.edge_weight * terms["edge"].astype(np.float64)
             + settings.outside_weight * terms["outside"]
             + settings.uncovered_weight * terms["uncovered"]
             + settings.ground_weight * terms["ground"])
    return -total

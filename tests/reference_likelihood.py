"""The likelihood's costs in plain numpy over all poses at once: the reference that the
compiled kernel (gpdmgraph.vision.cone_costs) must agree with, to float32 rounding.

This is the vectorised implementation the library used before the kernel (at 1000 poses it
spent most of its time writing and reading (P, pairs, K) and (P, 40, N) temporaries); tests and
benchmarks/bench_likelihood.py compare against it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gpdmgraph.vision.body import CONE_NAMES
from gpdmgraph.vision.likelihood import LikelihoodSettings, ProjectedCones, project_cones
from gpdmgraph.vision.observe import Observation

CALVES = [CONE_NAMES.index("lcalf"), CONE_NAMES.index("rcalf")]
LOWER_ARMS = [CONE_NAMES.index("llowerarm"), CONE_NAMES.index("rlowerarm")]
_BLOCK = 64  # poses per coverage block: keeps the (block, 40, N) product in cache


def reaching_hands(cones: ProjectedCones) -> ProjectedCones:
    """The same cones with the lower arms running on to the hand tips."""
    end, axis, length = cones.end.copy(), cones.axis.copy(), cones.length.copy()
    d = cones.hands - cones.start[:, LOWER_ARMS]
    reach = np.maximum(np.sqrt((d * d).sum(axis=-1)), np.float32(1e-3))
    end[:, LOWER_ARMS], axis[:, LOWER_ARMS], length[:, LOWER_ARMS] = \
        cones.hands, d / reach[..., None], reach
    return replace(cones, end=end, axis=axis, length=length)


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
    cones = reaching_hands(cones)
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


def reference_terms(markers, observation, camera, body,
                    settings: LikelihoodSettings = LikelihoodSettings()) -> dict[str, np.ndarray]:
    """The four costs (P,) as numpy computes them: what ``likelihood_terms`` must equal."""
    cones = project_cones(markers, camera, body)
    return {"edge": edge_cost(cones, observation, settings),
            "outside": outside_cost(cones, observation, settings),
            "uncovered": uncovered_cost(cones, observation, settings),
            "ground": ground_cost(cones, observation, settings)}

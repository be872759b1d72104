"""The likelihood's four costs of many poses, compiled: one pass over each pose's 10 cones.

:mod:`gpdmgraph.vision.likelihood` defines the costs (edge, model outside the foreground,
foreground left uncovered, ground contact). Computed with numpy over all poses at once they need
(P, pairs, points) and (P, 40, N) temporaries: most of the time went into writing and reading
those. Here each pose is scored on its own, its few hundred sample points in registers and
one (N,) row of coverage margins, so the cost per pose does not grow with P.

The arithmetic is that of the numpy definitions, in the same float32 operations and order, so
the sample points, pixel reads and occlusion decisions are the same; sums are accumulated in
float64 (numpy sums float32 pairwise), so the costs agree to float32 rounding (a test keeps the
numpy version as the reference). Compiled with numba on first use, cached on disk
(``cache=True``: later processes load the machine code) and run without the GIL, so the
observation of the next frame on the filter's worker thread goes on meanwhile.
"""

from __future__ import annotations

import numba
import numpy as np

from gpdmgraph.vision.body import CONE_NAMES

F32 = np.float32

# Which cones can hide which cone's edges: arms and torso hide each other, and each leg hides
# the other. These are the occlusions of walking and gestures seen from the side; a cone's edge
# point is hidden when it lies inside one of these cones and that cone is nearer the camera.
OCCLUDERS = {0: (2, 3, 4, 5), 2: (0,), 3: (0,), 4: (0,), 5: (0,),
             6: (8, 9), 7: (8, 9), 8: (6, 7), 9: (6, 7)}
_OCC_START = np.cumsum([0] + [len(OCCLUDERS.get(c, ())) for c in range(10)]).astype(np.int64)
_OCC_INDEX = np.array([o for c in range(10) for o in OCCLUDERS.get(c, ())], dtype=np.int64)
_LOWER_ARMS = (CONE_NAMES.index("llowerarm"), CONE_NAMES.index("rlowerarm"))
"""The cones that reach on to the hands in the coverage term."""
_CALVES = (CONE_NAMES.index("lcalf"), CONE_NAMES.index("rcalf"))
"""The cones that end at the soles."""


@numba.njit(cache=True, nogil=True, inline="always")
def _index(x, size):
    """Index into a 1-px padded axis of ``size`` of the nearest pixel to image coordinate x:
    ``clip(rint(x) + 1, 0, size - 1)`` as the numpy gather computes it, clamped before the
    conversion (so off the map, and NaN, read the border) and without branches."""
    return int(np.rint(min(max(x, F32(-1.0)), F32(size - 2)))) + 1


@numba.njit(cache=True, nogil=True, inline="always")
def _read(padded, x, y):
    """Nearest-pixel value of a 1-px padded map at image point (x, y)."""
    h, w = padded.shape
    return padded[_index(y, h), _index(x, w)]


@numba.njit(cache=True, nogil=True)
def _edge(p, start, axis, length, r0, r1, depth, edges, t_edge, occ_start, occ_index, near,
          xs, ys, hidden):
    """Mean (1 - edge)^2 over the visible points on pose p's cones' two long sides.

    ``near`` (4,) is scratch space for the occluders of one cone that are nearer the camera
    (only those can hide its points); ``xs``, ``ys`` and ``hidden`` (2 k,) for one cone's
    points: they are placed, then tested against each nearer occluder, in loops without
    branches (vector registers), and last read off the edge map in order. The tests are the
    same comparisons, so the same points count, and the sum runs in the same order."""
    one = F32(1.0)
    half_f = F32(0.5)
    total = 0.0
    count = 0.0
    k = t_edge.shape[0]
    for c in range(10):
        n_near = 0
        for j in range(occ_start[c], occ_start[c + 1]):
            if depth[p, occ_index[j]] < depth[p, c]:
                near[n_near] = occ_index[j]
                n_near += 1
        sx, sy = start[p, c, 0], start[p, c, 1]
        ux, uy = axis[p, c, 0], axis[p, c, 1]
        ln, start_r, dr = length[p, c], r0[p, c], r1[p, c] - r0[p, c]
        for side in range(2):
            s = F32(-1.0) if side == 0 else one
            for i in range(k):
                t = t_edge[i]
                along = ln * t
                across = (start_r + dr * t) * s
                xs[side * k + i] = sx + along * ux - across * uy
                ys[side * k + i] = sy + along * uy + across * ux
        m = 2 * k
        hidden[:m] = False
        for j in range(n_near):
            o = near[j]
            ox, oy = axis[p, o, 0], axis[p, o, 1]
            ox0, oy0 = start[p, o, 0], start[p, o, 1]
            half = half_f * length[p, o]
            slope = (r1[p, o] - r0[p, o]) / length[p, o]
            r0o = r0[p, o]
            for i in range(m):
                dx = xs[i] - ox0
                dy = ys[i] - oy0
                a = dx * ox + dy * oy
                hidden[i] |= (abs(a - half) <= half) & (abs(dx * oy - dy * ox) <= a * slope + r0o)
        for i in range(m):
            if not hidden[i]:
                miss = one - _read(edges, xs[i], ys[i])
                total += miss * miss
                count += 1.0
    return total / max(count, 1.0)


@numba.njit(cache=True, nogil=True)
def _outside(p, start, axis, length, r0, r1, fg_soft, t_fill, s_fill, values):
    """Share of pose p's projected area (area weighted over cones) off the foreground.
    ``values`` (len(t_fill),) is scratch space: the reads of one cone, made in a loop without
    branches, then summed."""
    one = F32(1.0)
    n = t_fill.shape[0]
    off_area = 0.0
    area_sum = 0.0
    for c in range(10):
        sx, sy = start[p, c, 0], start[p, c, 1]
        ux, uy = axis[p, c, 0], axis[p, c, 1]
        ln, start_r, dr = length[p, c], r0[p, c], r1[p, c] - r0[p, c]
        for i in range(n):
            t = t_fill[i]
            along = ln * t
            across = (start_r + dr * t) * s_fill[i]
            values[i] = _read(fg_soft, sx + along * ux - across * uy,
                              sy + along * uy + across * ux)
        fg = 0.0
        for i in range(n):
            fg += values[i]
        area = ln * (r0[p, c] + r1[p, c])
        off_area += (one - F32(fg / n)) * area
        area_sum += area
    return off_area / max(area_sum, 1e-6)


@numba.njit(cache=True, nogil=True)
def _uncovered(p, start, axis, length, r0, r1, hands, qx, qy, half, margin):
    """Share of the foreground points (qx, qy (N,)) that no cone of pose p covers, the lower
    arms reaching on to the hands, with a linear ramp of width 1 / half px across each boundary.

    A point q is inside a trapezoid when four affine functions of q are all <= 0: -t, t - L,
    s - r(t) and -s - r(t) (t along the axis, s across it); its margin is the largest of them,
    and its best margin (``margin`` (N,), scratch space) the smallest over the cones. The loop
    over the points has no branches, so it runs on vector registers.
    """
    n = qx.shape[0]
    if n == 0:
        return 0.0
    margin[:] = np.inf
    for c in range(10):
        ux, uy = axis[p, c, 0], axis[p, c, 1]
        ln = length[p, c]
        ax, ay = start[p, c, 0], start[p, c, 1]
        for arm in range(2):
            if c == _LOWER_ARMS[arm]:
                dx = hands[p, arm, 0] - ax
                dy = hands[p, arm, 1] - ay
                ln = max(np.sqrt(dx * dx + dy * dy), F32(1e-3))
                ux, uy = dx / ln, dy / ln
        nx, ny = -uy, ux
        ua = ux * ax + uy * ay
        na = nx * ax + ny * ay
        k = (r1[p, c] - r0[p, c]) / ln
        a0, b0, c0 = -ux, -uy, ua
        a1, b1, c1 = ux, uy, -ua - ln
        a2, b2, c2 = nx - k * ux, ny - k * uy, -na + k * ua - r0[p, c]
        a3, b3, c3 = -nx - k * ux, -ny - k * uy, na + k * ua - r0[p, c]
        for i in range(n):
            x, y = qx[i], qy[i]
            g = max(max(a0 * x + b0 * y + c0, a1 * x + b1 * y + c1),
                    max(a2 * x + b2 * y + c2, a3 * x + b3 * y + c3))
            margin[i] = min(margin[i], g)
    neg_half = -half
    covered = 0.0
    for i in range(n):
        covered += min(max(margin[i] * neg_half + F32(0.5), F32(0.0)), F32(1.0))
    return 1.0 - covered / n


@numba.njit(cache=True, nogil=True)
def _ground(p, end, floor_px, cap):
    """Nearer sole's distance to the silhouette's floor contact, as a share of ``cap`` px."""
    best = np.inf
    for c in _CALVES:
        d = min(_read(floor_px, end[p, c, 0], end[p, c, 1]), cap) / cap
        best = min(best, d)
    return best


@numba.njit(cache=True, nogil=True)
def cone_costs(start, end, axis, length, r0, r1, depth, hands, edges, fg_soft, floor_px,
               qx, qy, t_edge, t_fill, s_fill, half, cap):
    """(P, 4) float32 edge, outside, uncovered and ground costs of P poses' projected cones
    (the :class:`~gpdmgraph.vision.likelihood.ProjectedCones` arrays, float32), the
    observation's padded maps and its foreground points' x (N,) and y (N,)."""
    n_poses = start.shape[0]
    out = np.empty((n_poses, 4), np.float32)
    margin = np.empty(qx.shape[0], np.float32)
    near = np.empty(4, np.int64)
    values = np.empty(t_fill.shape[0], np.float32)
    xs = np.empty(2 * t_edge.shape[0], np.float32)
    ys = np.empty(2 * t_edge.shape[0], np.float32)
    hidden = np.empty(2 * t_edge.shape[0], np.bool_)
    occ_start, occ_index = _OCC_START, _OCC_INDEX
    for p in range(n_poses):
        out[p, 0] = _edge(p, start, axis, length, r0, r1, depth, edges, t_edge, occ_start,
                          occ_index, near, xs, ys, hidden)
        out[p, 1] = _outside(p, start, axis, length, r0, r1, fg_soft, t_fill, s_fill, values)
        out[p, 2] = _uncovered(p, start, axis, length, r0, r1, hands, qx, qy, half, margin)
        out[p, 3] = _ground(p, end, floor_px, cap)
    return out

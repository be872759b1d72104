"""The cones' image trapezoids from camera-frame points, compiled: one pass per pose.

:func:`gpdmgraph.vision.likelihood.project_cones` projects each pose's 15 cone points, reads
the cones' ends and depths off them, scales the radii and measures the axes: two dozen numpy
operations over (P, 15) and (P, 10) float32 arrays and fancy-indexed copies, about 0.9 ms at
1000 poses on the AMD EPYC of 2026-12-21 (the camera transform and the torso's outline, which
stay in numpy, another 0.5). This kernel does those element-wise steps pose by pose, with the
very operations numpy makes in the same order and types (float32, the pixel mapping in
float64 then rounded, as numpy promotes it; no fastmath; NaN through the clamps as
``np.maximum`` passes it), so the arrays are the same to the bit (a test compares them with
the numpy version). For a camera without lens distortion only; the numpy version does the
rest.
"""

from __future__ import annotations

import numba
import numpy as np

from gpdmgraph.vision.body import CONE_MARKERS, ELBOWS, WRISTS

F32 = np.float32
_STARTS = np.ascontiguousarray(CONE_MARKERS[:, 0], dtype=np.int64)
_ENDS = np.ascontiguousarray(CONE_MARKERS[:, 1], dtype=np.int64)
_WRISTS = np.ascontiguousarray(WRISTS, dtype=np.int64)
_ELBOWS = np.ascontiguousarray(ELBOWS, dtype=np.int64)


@numba.njit(cache=True, nogil=True, inline="always")
def _clamp_below(x, low):
    """``np.maximum(x, low)`` for one float32 (NaN stays NaN)."""
    return x if (x > low or x != x) else low


@numba.njit(cache=True, nogil=True, inline="always")
def _pixel(cx, cy, cz, k00, k02, k11, k12):
    """``Camera.project_camera`` of one camera-frame point without distortion: the depth
    clamped to 1e-3 (float32), x / z and y / z in float32, then K's row times them in float64
    (numpy promotes a float32 array times a float64 scalar) rounded back to float32."""
    z = _clamp_below(cz, F32(1e-3))
    x = cx / z
    y = cy / z
    return F32(k00 * np.float64(x) + k02), F32(k11 * np.float64(y) + k12)


@numba.njit(cache=True, nogil=True)
def project_cone_arrays(cam, torso_widths, focal_radii, focal, hand_fraction, k00, k02, k11,
                        k12, start, end, axis, length, r0, r1, depth, hands):
    """Fill :class:`~gpdmgraph.vision.likelihood.ProjectedCones`' arrays (float32, given
    empty) from camera-frame cone points ``cam`` (P, 15, 3) float32, the torso's outline
    half-widths (P, 2) mm and ``focal_radii`` (10, 2) = focal * radii (float32)."""
    n_poses = cam.shape[0]
    pix = np.empty((15, 2), np.float32)
    zc = np.empty(15, np.float32)
    one = F32(1.0)
    half = F32(0.5)
    floor = F32(1e-3)
    for p in range(n_poses):
        for m in range(15):
            pix[m, 0], pix[m, 1] = _pixel(cam[p, m, 0], cam[p, m, 1], cam[p, m, 2],
                                          k00, k02, k11, k12)
            zc[m] = _clamp_below(cam[p, m, 2], one)
        for c in range(10):
            a, b = _STARTS[c], _ENDS[c]
            ax, ay = pix[a, 0], pix[a, 1]
            dx = pix[b, 0] - ax
            dy = pix[b, 1] - ay
            ln = _clamp_below(np.sqrt(dx * dx + dy * dy), floor)
            start[p, c, 0], start[p, c, 1] = ax, ay
            end[p, c, 0], end[p, c, 1] = pix[b, 0], pix[b, 1]
            axis[p, c, 0], axis[p, c, 1] = dx / ln, dy / ln
            length[p, c] = ln
            if c == 0:
                r0[p, c] = focal * torso_widths[p, 0] / zc[a]
                r1[p, c] = focal * torso_widths[p, 1] / zc[b]
            else:
                r0[p, c] = focal_radii[c, 0] / zc[a]
                r1[p, c] = focal_radii[c, 1] / zc[b]
            depth[p, c] = half * (zc[a] + zc[b])
        for h in range(2):
            w, e = _WRISTS[h], _ELBOWS[h]
            tx = cam[p, w, 0] + hand_fraction * (cam[p, w, 0] - cam[p, e, 0])
            ty = cam[p, w, 1] + hand_fraction * (cam[p, w, 1] - cam[p, e, 1])
            tz = cam[p, w, 2] + hand_fraction * (cam[p, w, 2] - cam[p, e, 2])
            hands[p, h, 0], hands[p, h, 1] = _pixel(tx, ty, tz, k00, k02, k11, k12)

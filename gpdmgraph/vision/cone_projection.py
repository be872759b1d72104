"""The cones' image trapezoids from camera-frame points, compiled: one pass per pose.

:func:`gpdmgraph.vision.likelihood.project_cones` projects each pose's 15 cone points, reads
the cones' ends and depths off them, scales the radii and measures the axes: two dozen numpy
operations over (P, 15) and (P, 10) float32 arrays and fancy-indexed copies, about 0.9 ms at
1000 poses on the AMD EPYC of 2026-12-21 (the camera transform and the torso's outline another
0.7). This kernel does those element-wise steps pose by pose, with the
very operations numpy makes in the same order and types (float32, the pixel mapping in
float64 then rounded, as numpy promotes it; no fastmath; NaN through the clamps as
``np.maximum`` passes it), so the arrays are the same to the bit (a test compares them with
the numpy version). For a camera without lens distortion only; the numpy version does the
rest.

The camera transform ``points @ R^T + t`` is numpy's float32 matmul, which for (P, 15, 3)
points makes one OpenBLAS sgemm call per pose (0.43 ms at 1000 poses, 0.04 ms here).
:func:`camera_points` repeats what OpenBLAS's sgemm kernel computes for an inner dimension of 3
(fused multiply-adds into a zeroed accumulator, in order, then the alpha = 1, beta = 0 store),
and is used only where an import-time check finds it equal to numpy's to the bit
(:data:`EXACT_TRANSFORM`; 13.5M seeded coordinates checked on the AMD EPYC of 2026-12-21:
0 mismatches); elsewhere numpy's matmul runs. The torso's outline
(:func:`torso_half_widths`) likewise, its three-term dot products and norms summed left to
right as numpy's einsum and add.reduce sum three terms (:data:`EXACT_TORSO`).
"""

from __future__ import annotations

import numba
import numpy as np

from gpdmgraph.fused import fma
from gpdmgraph.vision.body import (
    CONE_MARKERS,
    ELBOWS,
    LHIP,
    LSHOULDER,
    PELVIS,
    RHIP,
    RSHOULDER,
    THORAX,
    WRISTS,
)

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


@numba.njit("void(f4[:, :, ::1], f4[:, ::1], f4[::1], f4[:, :, ::1])", cache=True,
            nogil=True)
def _camera_points_kernel(points, RT, t, out):
    """out <- points @ RT + t, each product as OpenBLAS's sgemm kernel forms it."""
    zero = F32(0.0)
    one = F32(1.0)
    for p in range(points.shape[0]):
        for m in range(points.shape[1]):
            x0, x1, x2 = points[p, m, 0], points[p, m, 1], points[p, m, 2]
            for j in range(3):
                acc = fma(x0, RT[0, j], zero)
                acc = fma(x1, RT[1, j], acc)
                acc = fma(x2, RT[2, j], acc)
                out[p, m, j] = fma(acc, one, zero) + t[j]


def _numpy_camera_points(points: np.ndarray, RT: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``Camera.to_camera``'s arithmetic: numpy's matmul, then the translation."""
    return points @ RT + t


def _transform_agrees() -> bool:
    """Whether the kernel gives numpy's bits on seeded points (a rotation and translation of
    a camera's size; zeros and tiny values included)."""
    rng = np.random.default_rng(20261221)
    angle = rng.uniform(0.0, 2.0 * np.pi, 3)
    c, s = np.cos(angle), np.sin(angle)
    R = (np.array([[c[0], -s[0], 0], [s[0], c[0], 0], [0, 0, 1]])
         @ np.array([[1, 0, 0], [0, c[1], -s[1]], [0, s[1], c[1]]]))
    RT = np.ascontiguousarray(R.T.astype(np.float32))
    t = np.array([120.5, -830.25, 5400.0], dtype=np.float32)
    points = (rng.normal(0.0, 1.0, (200, 15, 3)) * 10.0 ** rng.uniform(-3, 3.5, (200, 1, 1))
              ).astype(np.float32)
    points[:4] = 0.0
    points[4:8] *= np.float32(-1e-30)
    out = np.empty_like(points)
    _camera_points_kernel(points, RT, t, out)
    want = _numpy_camera_points(points, RT, t)
    return bool(np.array_equal(out.view(np.int32), want.view(np.int32)))


EXACT_TRANSFORM = _transform_agrees()
"""True where :func:`camera_points` computes with the kernel (it equals numpy's matmul to the
bit here)."""


def camera_points(points: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Camera-frame float32 points (P, M, 3) of world points (P, M, 3) float32 for a camera's
    R, t: ``Camera.to_camera``'s result, bit for bit."""
    RT = np.ascontiguousarray(R.T.astype(np.float32))
    t32 = np.ascontiguousarray(t.astype(np.float32))
    if not EXACT_TRANSFORM:
        return _numpy_camera_points(points, RT, t32)
    points = np.ascontiguousarray(points, dtype=np.float32)
    out = np.empty_like(points)
    _camera_points_kernel(points, RT, t32, out)
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _unit3(v0, v1, v2, eps):
    """``body._unit`` of one float32 3-vector: v / max(|v|, eps), |v|^2 summed left to right
    as numpy's add.reduce sums three."""
    n = np.sqrt((v0 * v0 + v1 * v1) + v2 * v2)
    n = n if (n > eps or n != n) else eps
    return v0 / n, v1 / n, v2 / n


@numba.njit("void(f4[:, :, ::1], f4[::1], f4[::1], f4[:, ::1])", cache=True, nogil=True)
def torso_half_widths_kernel(cam, half_width, half_depth, out):
    """``BodyModel.torso_half_widths`` of camera-frame cone points (P, 15, 3) float32 into
    out (P, 2): the same float32 operations in the same order (the three-term dot products
    and norms summed left to right, as numpy's einsum and add.reduce do for three terms)."""
    eps = F32(1e-6)
    for p in range(cam.shape[0]):
        a0, a1, a2 = _unit3(cam[p, THORAX, 0] - cam[p, PELVIS, 0],
                            cam[p, THORAX, 1] - cam[p, PELVIS, 1],
                            cam[p, THORAX, 2] - cam[p, PELVIS, 2], eps)
        c0 = cam[p, RSHOULDER, 0] - cam[p, LSHOULDER, 0] + cam[p, RHIP, 0] - cam[p, LHIP, 0]
        c1 = cam[p, RSHOULDER, 1] - cam[p, LSHOULDER, 1] + cam[p, RHIP, 1] - cam[p, LHIP, 1]
        c2 = cam[p, RSHOULDER, 2] - cam[p, LSHOULDER, 2] + cam[p, RHIP, 2] - cam[p, LHIP, 2]
        d = (c0 * a0 + c1 * a1) + c2 * a2
        l0, l1, l2 = _unit3(c0 - d * a0, c1 - d * a1, c2 - d * a2, eps)
        f0 = a1 * l2 - a2 * l1
        f1 = a2 * l0 - a0 * l2
        f2 = a0 * l1 - a1 * l0
        for k in range(2):
            m = PELVIS if k == 0 else THORAX
            e0, e1, e2 = cam[p, m, 0], cam[p, m, 1], cam[p, m, 2]
            along_l = (e0 * l0 + e1 * l1) + e2 * l2
            along_s = (e0 * f0 + e1 * f1) + e2 * f2
            across_sq = along_l * along_l + along_s * along_s
            across_sq = across_sq if (across_sq > eps or across_sq != across_sq) else eps
            a, b = half_width[k], half_depth[k]
            out[p, k] = np.sqrt((a * a * along_s * along_s + b * b * along_l * along_l)
                                / across_sq)


def _torso_agrees() -> bool:
    """Whether the kernel gives ``BodyModel.torso_half_widths``' bits on seeded poses (a
    standing body's cone points, turned, moved and jittered; degenerate ones included)."""
    from gpdmgraph.vision.body import BodyModel

    rng = np.random.default_rng(20261222)
    base = rng.normal(0.0, 300.0, (15, 3))
    body = BodyModel.from_markers(base[None])
    cam = (base + rng.normal(0.0, 1.0, (400, 15, 3)) * 10.0 ** rng.uniform(-2, 2.5, (400, 1, 1))
           + np.array([0.0, 0.0, 4000.0])).astype(np.float32)
    cam[0] = cam[0, :1]
    cam[1, [THORAX, PELVIS]] = cam[1, PELVIS]
    out = np.empty((len(cam), 2), np.float32)
    torso_half_widths_kernel(cam, body.radii[0].astype(np.float32),
                             body.torso_depth.astype(np.float32), out)
    want = body.torso_half_widths(cam)
    return bool(np.array_equal(out.view(np.int32), want.view(np.int32)))


EXACT_TORSO = _torso_agrees()
"""True where :func:`torso_half_widths` computes with the kernel (equal to numpy's here)."""


def torso_half_widths(body, cam: np.ndarray) -> np.ndarray:
    """``body.torso_half_widths(cam)`` (float32 (P, 15, 3) camera-frame cone points), bit for
    bit: by the kernel where :data:`EXACT_TORSO`, else by numpy."""
    if not EXACT_TORSO or cam.dtype != np.float32:
        return body.torso_half_widths(cam)
    out = np.empty((len(cam), 2), np.float32)
    torso_half_widths_kernel(np.ascontiguousarray(cam), body.radii[0].astype(np.float32),
                             body.torso_depth.astype(np.float32), out)
    return out

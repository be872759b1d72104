"""The kernels' compiled passes over a covariance's triangle: building it, and contracting
dL/dK against it for every gradient.

Both GPDM kernels are ``E + linear * X X^T + noise`` with ``E = scale * exp(-gamma/2 R(X))``,
symmetric, so only one triangle is ever computed. The RBF part E is kept **packed**: the upper
triangle row by row, row i's entries j >= i at ``offset(i) + j - i`` with
``offset(i) = i n - i (i - 1) / 2`` (half the memory of the square, every row contiguous).
:func:`packed_exponent` writes the exponents there (numpy's vectorised ``exp`` then runs over
half the entries of a square), :func:`fill_upper` the covariance's upper triangle from it: the
one triangle LAPACK reads (Fortran's lower), so nothing is mirrored.

Given dL/dK as the objective keeps it, one triangle ``H`` (``H_ij = 2 G_ij`` above the diagonal,
``H_ii = G_ii``), every gradient is a sum over that triangle: dL/dX and the four sums of
:func:`triangle_gradients`. The numpy version needed ``M = H * E`` and four (N, N) x (N, d)
products (about 0.35 ms of a 4 ms evaluation at N = 323, mostly passes over memory). This one
reads each pair i < j once, from row i of ``H``'s upper triangle and of packed ``E``
(contiguous), and adds its share to both points: into the sums of row i and into the running
dL/dx_j of every later j, so every inner loop runs over contiguous vectors, which LLVM
vectorises (``fastmath`` lets it reorder the sums: results agree with the numpy version to
~1e-14 relative). Below the diagonal ``H`` is not read. (An earlier version gathered each
row's left part from H's column, a strided read of half the matrix: measured 0.11 against
0.066 ms at N = 323 on its own.)

Each function is compiled eagerly for its one signature, from numba's on-disk cache after the
first run, when this module is imported (``gp.kernels`` imports it on first use): a call with
any other types raises rather than compiling, so no compile can happen inside an optimiser
loop or a timing.
"""

from __future__ import annotations

import numba
import numpy as np

SIGNATURE = "UniTuple(f8, 4)(f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8, f8, f8[:, ::1])"
EXPONENT_SIGNATURE = "void(f8[:, ::1], f8[::1], f8, f8, f8, f8[::1])"
FILL_SIGNATURE = "void(f8[::1], f8[:, ::1], f8, f8, f8[:, ::1])"


def packed_size(n: int) -> int:
    """Entries of an n x n triangle, packed."""
    return n * (n + 1) // 2


@numba.njit(EXPONENT_SIGNATURE, cache=True, nogil=True, fastmath=True)
def packed_exponent(XT, x2, gamma, log_scale, floor, P):
    """Write ``max(log_scale - gamma/2 |x_i - x_j|^2, floor)`` for j >= i into packed ``P``.

    ``XT`` (d, N) the points as columns, ``x2`` (N,) their squared norms: the distance is
    ``x2_i + x2_j - 2 x_i.x_j``. The diagonal is exactly ``log_scale`` (rounding could leave it
    a hair above). ``floor`` keeps ``exp`` out of the subnormal range, where it runs 15-100x
    slower (exp(-700) = 1e-304 is zero for every use). For d = 3 (the latent dimension
    throughout) each row is one fused pass (16.7 against 34.7 us at N = 323); other d take
    one pass per dimension.
    """
    d, n = XT.shape
    half = 0.5 * gamma
    start = 0
    for i in range(n):
        count = n - i
        row = P[start:start + count]
        x2_right = x2[i:]
        base = log_scale - half * x2[i]
        if d == 3:
            g0, g1, g2 = gamma * XT[0, i], gamma * XT[1, i], gamma * XT[2, i]
            x0, x1, x2_ = XT[0, i:], XT[1, i:], XT[2, i:]
            for j in range(count):
                row[j] = max(base - half * x2_right[j] + g0 * x0[j] + g1 * x1[j]
                             + g2 * x2_[j], floor)
        else:
            for j in range(count):
                row[j] = base - half * x2_right[j]
            for k in range(d):
                g = gamma * XT[k, i]
                x_right = XT[k, i:]
                for j in range(count):
                    row[j] += g * x_right[j]
            for j in range(count):
                row[j] = max(row[j], floor)
        row[0] = log_scale
        start += count


@numba.njit(FILL_SIGNATURE, cache=True, nogil=True, fastmath=True)
def fill_upper(E, XT, linear, noise, K):
    """K's upper triangle (C order) <- packed ``E`` + ``linear`` x_i.x_j, ``noise`` added to
    the diagonal; below the diagonal K is not written (d = 3 in one fused pass per row)."""
    d, n = XT.shape
    start = 0
    for i in range(n):
        count = n - i
        row = K[i, i:]
        e_row = E[start:start + count]
        if linear == 0.0:
            for j in range(count):
                row[j] = e_row[j]
        elif d == 3:
            w0, w1, w2 = linear * XT[0, i], linear * XT[1, i], linear * XT[2, i]
            x0, x1, x2 = XT[0, i:], XT[1, i:], XT[2, i:]
            for j in range(count):
                row[j] = e_row[j] + w0 * x0[j] + w1 * x1[j] + w2 * x2[j]
        else:
            for j in range(count):
                row[j] = e_row[j]
            for k in range(d):
                w = linear * XT[k, i]
                x_right = XT[k, i:]
                for j in range(count):
                    row[j] += w * x_right[j]
        row[0] += noise
        start += count


@numba.njit(SIGNATURE, cache=True, nogil=True, fastmath=True)
def triangle_gradients(H, E, XT, x2, gamma, linear, dXT):
    """dL/dX and the hyperparameter sums of ``L = sum over i <= j of H_ij K_ij``.

    ``H`` (N, N): its upper triangle is read (the lower one is ignored); ``E`` the RBF part,
    packed (see the module's docstring); ``XT`` (d, N) the points as columns; ``x2`` (N,)
    their squared norms; ``K = E + linear X X^T`` (+ noise, which only the trace sees).
    Writes dL/dX transposed into ``dXT`` (d, N) and returns ``(sum H*E, sum H*E*R,
    sum H_ij x_i.x_j, trace H)``, each over i <= j, with ``R_ij = |x_i - x_j|^2``;
    dL/dlog(gamma) is ``-gamma/2`` times the second.
    """
    d, n = XT.shape
    sum_m = 0.0
    sum_mr = 0.0
    sum_hxx = 0.0
    trace = 0.0
    m_row = np.empty(n)
    dXT[:, :] = 0.0
    e_start = 0
    for i in range(n):
        # The diagonal: no X dependence through R; its linear part is 2 linear H_ii x_i.
        h_ii = H[i, i]
        trace += h_ii
        sum_m += h_ii * E[e_start]
        sum_hxx += h_ii * x2[i]
        # The pairs (i, j > i), each once: m = H_ij E_ij, and dK_ij/dx_i = gamma E_ij
        # (x_j - x_i) + linear x_j, dK_ij/dx_j = gamma E_ij (x_i - x_j) + linear x_i. The
        # loops run over zero-based slices of the rows: LLVM vectorises those (indexing the
        # rows from i + 1 directly measured 3x slower).
        start = i + 1
        count = n - start
        m_right = m_row[start:]
        h_right = H[i, start:]
        e_right = E[e_start + 1:e_start + 1 + count]
        e_start += count + 1
        x2_right = x2[start:]
        row_m = 0.0
        row_mx2 = 0.0
        if d == 3:
            # The same sums in one pass over the row (d = 3, the latent dimension throughout:
            # 3 passes fewer over H, E and m).
            xi0, xi1, xi2 = XT[0, i], XT[1, i], XT[2, i]
            x0, x1, x2_ = XT[0, start:], XT[1, start:], XT[2, start:]
            d0, d1, d2 = dXT[0, start:], dXT[1, start:], dXT[2, start:]
            g0, g1, g2 = gamma * xi0, gamma * xi1, gamma * xi2
            l0, l1, l2 = linear * xi0, linear * xi1, linear * xi2
            mx0 = mx1 = mx2 = hx0 = hx1 = hx2 = 0.0
            for j in range(count):
                h = h_right[j]
                m = h * e_right[j]
                row_m += m
                row_mx2 += m * x2_right[j]
                a0, a1, a2 = x0[j], x1[j], x2_[j]
                mx0 += m * a0
                mx1 += m * a1
                mx2 += m * a2
                hx0 += h * a0
                hx1 += h * a1
                hx2 += h * a2
                d0[j] += m * (g0 - gamma * a0) + h * l0
                d1[j] += m * (g1 - gamma * a1) + h * l1
                d2[j] += m * (g2 - gamma * a2) + h * l2
            dXT[0, i] += gamma * (mx0 - row_m * xi0) + linear * (hx0 + 2.0 * h_ii * xi0)
            dXT[1, i] += gamma * (mx1 - row_m * xi1) + linear * (hx1 + 2.0 * h_ii * xi1)
            dXT[2, i] += gamma * (mx2 - row_m * xi2) + linear * (hx2 + 2.0 * h_ii * xi2)
            sum_m += row_m
            sum_mr += row_m * x2[i] + row_mx2 - 2.0 * (xi0 * mx0 + xi1 * mx1 + xi2 * mx2)
            sum_hxx += xi0 * hx0 + xi1 * hx1 + xi2 * hx2
            continue
        for j in range(count):
            m = h_right[j] * e_right[j]
            m_right[j] = m
            row_m += m
            row_mx2 += m * x2_right[j]
        x_dot_mx = 0.0
        x_dot_hx = 0.0
        for k in range(d):
            xi = XT[k, i]
            x_right = XT[k, start:]
            d_right = dXT[k, start:]
            gxi = gamma * xi
            lxi = linear * xi
            mx = 0.0
            hx = 0.0
            for j in range(count):
                xj = x_right[j]
                mx += m_right[j] * xj
                hx += h_right[j] * xj
                d_right[j] += m_right[j] * (gxi - gamma * xj) + h_right[j] * lxi
            dXT[k, i] += gamma * (mx - row_m * xi) + linear * (hx + 2.0 * h_ii * xi)
            x_dot_mx += xi * mx
            x_dot_hx += xi * hx
        sum_m += row_m
        sum_mr += row_m * x2[i] + row_mx2 - 2.0 * x_dot_mx
        sum_hxx += x_dot_hx
    return sum_m, sum_mr, sum_hxx, trace


CROSS_SIGNATURE = "void(f8[:, ::1], f8[::1], f8[::1], f8, f8[:, ::1])"
FINISH_SIGNATURE = "void(f8[:, ::1], f8[:, ::1], f8, f8)"


@numba.njit(CROSS_SIGNATURE, cache=True, nogil=True)
def cross_exponent(G, z_term, x_term, gamma, K):
    """K <- min(G gamma + x_term_j + z_term_i, 0) for the cross-covariance's products
    G = Z X^T (P, N): one pass for numpy's four (``G * gamma``, two broadcast ``+=`` and
    ``np.minimum(K, 0)``), the same operations in the same order, so the same bits (no
    fastmath; NaN propagates as ``np.minimum``'s does; -0.0 becomes 0.0, which exp maps to
    1 alike)."""
    p, n = G.shape
    for i in range(p):
        zi = z_term[i]
        g_row = G[i]
        k_row = K[i]
        for j in range(n):
            k = g_row[j] * gamma
            k = k + x_term[j]
            k = k + zi
            k_row[j] = k if (k < 0.0 or k != k) else 0.0


@numba.njit(FINISH_SIGNATURE, cache=True, nogil=True)
def cross_finish(K, G, scale, linear):
    """K <- K scale + G linear, element by element: numpy's ``K *= scale`` then ``G *=
    linear; K += G`` in one pass (for a nonzero ``linear``; with scale 1 the product is exact,
    so it is numpy's ``K += G * linear`` alone)."""
    p, n = K.shape
    for i in range(p):
        g_row = G[i]
        k_row = K[i]
        for j in range(n):
            k_row[j] = k_row[j] * scale + g_row[j] * linear

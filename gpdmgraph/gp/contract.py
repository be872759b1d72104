"""The kernels' gradient contractions, compiled: one pass over dL/dK's triangle.

Both GPDM kernels are ``E + linear * X X^T + noise`` with ``E = scale * exp(-gamma/2 R(X))``.
Given dL/dK as the objective keeps it, one triangle ``H`` (``H_ij = 2 G_ij`` above the diagonal,
``H_ii = G_ii``), every gradient is a sum over that triangle: dL/dX and the four sums below.
The numpy version needed ``M = H * E`` and four (N, N) x (N, d) products (about 0.35 ms of a
4 ms evaluation at N = 323, mostly passes over memory). This one reads each pair i < j once,
from row i of the upper triangles of ``H`` and ``E`` (contiguous), and adds its share to both
points: into the sums of row i and into the running dL/dx_j of every later j, so every inner
loop runs over contiguous vectors, which LLVM vectorises (``fastmath`` lets it reorder the
sums: results agree with the numpy version to ~1e-14 relative). Below the diagonal neither
array is read. (An earlier version gathered each row's left part from H's column, a strided
read of half the matrix: measured 0.11 against 0.066 ms at N = 323 on its own.)

Compiled eagerly for its one signature, from numba's on-disk cache after the first run, when
this module is imported (``gp.kernels`` imports it on first use): a call with any other types
raises rather than compiling, so no compile can happen inside an optimiser loop or a timing.
"""

from __future__ import annotations

import numba
import numpy as np

SIGNATURE = "UniTuple(f8, 4)(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8, f8, f8[:, ::1])"


@numba.njit(SIGNATURE, cache=True, nogil=True, fastmath=True)
def triangle_gradients(H, E, XT, x2, gamma, linear, dXT):
    """dL/dX and the hyperparameter sums of ``L = sum over i <= j of H_ij K_ij``.

    ``H`` and ``E`` (N, N): their upper triangles are read (the lower ones are ignored), ``E``
    the RBF part; ``XT`` (d, N) the points as columns; ``x2`` (N,) their squared norms;
    ``K = E + linear X X^T`` (+ noise, which only the trace sees). Writes dL/dX transposed into
    ``dXT`` (d, N) and returns ``(sum H*E, sum H*E*R, sum H_ij x_i.x_j, trace H)``, each over
    i <= j, with ``R_ij = |x_i - x_j|^2``; dL/dlog(gamma) is ``-gamma/2`` times the second.
    """
    d, n = XT.shape
    sum_m = 0.0
    sum_mr = 0.0
    sum_hxx = 0.0
    trace = 0.0
    m_row = np.empty(n)
    dXT[:, :] = 0.0
    for i in range(n):
        # The diagonal: no X dependence through R; its linear part is 2 linear H_ii x_i.
        h_ii = H[i, i]
        trace += h_ii
        sum_m += h_ii * E[i, i]
        sum_hxx += h_ii * x2[i]
        # The pairs (i, j > i), each once: m = H_ij E_ij, and dK_ij/dx_i = gamma E_ij
        # (x_j - x_i) + linear x_j, dK_ij/dx_j = gamma E_ij (x_i - x_j) + linear x_i. The
        # loops run over zero-based slices of the rows: LLVM vectorises those (indexing the
        # rows from i + 1 directly measured 3x slower).
        start = i + 1
        count = n - start
        m_right = m_row[start:]
        h_right = H[i, start:]
        e_right = E[i, start:]
        x2_right = x2[start:]
        row_m = 0.0
        row_mx2 = 0.0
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

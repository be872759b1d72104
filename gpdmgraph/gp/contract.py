"""The kernels' gradient contractions, compiled: one pass over dL/dK's triangle.

Both GPDM kernels are ``E + linear * X X^T + noise`` with ``E = scale * exp(-gamma/2 R(X))``.
Given dL/dK as the objective keeps it, one triangle ``H`` (``H_ij = 2 G_ij`` above the diagonal,
``H_ii = G_ii``), every gradient is a sum over that triangle: dL/dX and the four sums below.
The numpy version needed ``M = H * E`` and four (N, N) x (N, d) products (about 0.35 ms of a
4 ms evaluation at N = 323, mostly passes over memory); this one reads each entry of ``H`` and
``E`` once per row. Rows are gathered from the triangle into one contiguous scratch row so the
inner loops are plain dot products of contiguous vectors, which LLVM vectorises (``fastmath``
lets it reorder the sums: results agree with the numpy version to ~1e-14 relative).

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

    ``H`` (N, N): the upper triangle is read (the lower is ignored); ``E`` (N, N) the RBF part;
    ``XT`` (d, N) the points as columns; ``x2`` (N,) their squared norms; ``K = E + linear X X^T``
    (+ noise, which only the trace sees). Writes dL/dX transposed into ``dXT`` (d, N) and
    returns ``(sum H*E, sum H*E*R, sum H_ij x_i.x_j, trace H)``, each over i <= j, with
    ``R_ij = |x_i - x_j|^2``; dL/dlog(gamma) is ``-gamma/2`` times the second.
    """
    d, n = XT.shape
    sum_m = 0.0
    sum_mr = 0.0
    sum_hxx = 0.0
    trace = 0.0
    h_row = np.empty(n)
    m_row = np.empty(n)
    for i in range(n):
        for j in range(i):
            h_row[j] = H[j, i]
        for j in range(i, n):
            h_row[j] = H[i, j]
        h_ii = h_row[i]
        h_row[i] = 0.0  # the diagonal: no X dependence through R; its linear part is below
        row_m = 0.0
        row_mx2 = 0.0
        for j in range(n):
            m = h_row[j] * E[i, j]
            m_row[j] = m
            row_m += m
            row_mx2 += m * x2[j]
        x_dot_mx = 0.0
        x_dot_hx = 0.0
        for k in range(d):
            mx = 0.0
            hx = 0.0
            for j in range(n):
                mx += m_row[j] * XT[k, j]
                hx += h_row[j] * XT[k, j]
            xi = XT[k, i]
            dXT[k, i] = gamma * (mx - row_m * xi) + linear * (hx + 2.0 * h_ii * xi)
            x_dot_mx += xi * mx
            x_dot_hx += xi * hx
        # Row i holds each off-diagonal pair once more than the triangle: halve its sums.
        trace += h_ii
        sum_m += h_ii * E[i, i] + 0.5 * row_m
        sum_mr += 0.5 * (row_m * x2[i] + row_mx2 - 2.0 * x_dot_mx)
        sum_hxx += h_ii * x2[i] + 0.5 * x_dot_hx
    return sum_m, sum_mr, sum_hxx, trace

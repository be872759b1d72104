"""Dense symmetric positive-definite linear algebra for the GP objective, as cheap as LAPACK allows.

A GP objective with gradients needs, per covariance K: its Cholesky factor (log-determinant and
solves) and K^-1 itself (the log-determinant's gradient touches every entry). LAPACK's ``potri``
gets K^-1 from the factor through ``trtri``, which on this machine's OpenBLAS runs far below the
speed of a matrix product (N = 323: 1.1 ms, against 0.5 ms for the recursive blocking below,
whose work is two triangular products per level). ``lauum`` then forms L^-T L^-1.

Results are Fortran-ordered lower triangles with zeros above the diagonal: their ``.T`` is a
C-ordered upper triangle holding the same numbers, which is how the objective reads them.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import blas, lapack


class Buffers:
    """Named scratch arrays kept between calls of the same size.

    An optimiser evaluates the objective hundreds of times at one N; allocating its N x N
    arrays afresh each time costs page faults (measured 1.9 ms of a 7 ms evaluation at
    N = 323), so the fit keeps one ``Buffers`` and every evaluation writes into it.
    """

    def __init__(self) -> None:
        self._arrays: dict[tuple, np.ndarray] = {}
        self._children: dict[str, Buffers] = {}

    def get(self, name: str, shape: tuple[int, ...], order: str = "C") -> np.ndarray:
        """The array called ``name`` of this shape and memory order (uninitialised contents),
        allocated on first use."""
        key = (name, shape, order)
        arr = self._arrays.get(key)
        if arr is None:
            arr = self._arrays[key] = np.empty(shape, order=order)
        return arr

    def child(self, name: str) -> Buffers:
        """A separate set of buffers under ``name`` (one per covariance of an objective)."""
        return self._children.setdefault(name, Buffers())


LEAF = 64
"""Blocks at most this big are inverted by LAPACK's ``trtri`` (measured fastest at 32-128)."""


def cholesky_inplace(K: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of the symmetric C-ordered K, written over K's memory.

    Returns L (Fortran-ordered, zeros above the diagonal); K itself then holds L^T. Raises
    ``np.linalg.LinAlgError`` if K is not positive definite.
    """
    L, info = lapack.dpotrf(K.T, lower=1, clean=1, overwrite_a=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"covariance is not positive definite (potrf info={info})")
    return L


def triangular_inverse(
    L: np.ndarray, out: np.ndarray | None = None, buffers: Buffers | None = None
) -> np.ndarray:
    """L^-1 for a lower-triangular L (zeros above the diagonal), Fortran-ordered, in ``out``.

    Blocked by halves: [[A, 0], [B, C]]^-1 = [[A^-1, 0], [-C^-1 B A^-1, C^-1]], the two
    triangular products done in place in ``buffers``.
    """
    n = L.shape[0]
    if out is None:
        out = np.empty((n, n), order="F")
    if n <= LEAF:
        inv, info = lapack.dtrtri(L, lower=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"singular triangular factor (trtri info={info})")
        out[...] = inv
        return out
    buffers = buffers if buffers is not None else Buffers()
    h = n // 2
    a_inv = triangular_inverse(L[:h, :h], buffers.get("a", (h, h), "F"), buffers.child("a"))
    c_inv = triangular_inverse(L[h:, h:], buffers.get("c", (n - h, n - h), "F"),
                               buffers.child("c"))
    b = buffers.get("b", (n - h, h), "F")
    np.copyto(b, L[h:, :h])
    b = blas.dtrmm(-1.0, c_inv, b, lower=1, overwrite_b=1)
    b = blas.dtrmm(1.0, a_inv, b, side=1, lower=1, overwrite_b=1)
    out[:h, :h] = a_inv
    out[h:, h:] = c_inv
    out[h:, :h] = b
    out[:h, h:] = 0.0
    return out


def inverse_from_triangular(Li: np.ndarray) -> np.ndarray:
    """K^-1 = L^-T L^-1's lower triangle (Fortran-ordered, zeros above) from L^-1 (Fortran-
    ordered lower triangle, as :func:`triangular_inverse` gives it), in L^-1's memory."""
    inv, info = lapack.dlauum(Li, lower=1, overwrite_c=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"lauum failed (info={info})")
    return inv


def inverse_from_cholesky(L: np.ndarray, buffers: Buffers | None = None) -> np.ndarray:
    """K^-1's lower triangle (Fortran-ordered, zeros above) from K's lower Cholesky factor L,
    in an array of ``buffers`` if given."""
    out = None if buffers is None else buffers.get("inverse", L.shape, "F")
    sub = None if buffers is None else buffers.child("inverse")
    return inverse_from_triangular(triangular_inverse(L, out, sub))


def symmetric_from_lower(T: np.ndarray) -> np.ndarray:
    """The full symmetric matrix (C-ordered) whose lower triangle is T's."""
    full = np.tril(T)
    full += np.tril(full, -1).T
    return full

"""Dense symmetric positive-definite linear algebra for the GP objective, as cheap as LAPACK allows.

A GP objective with gradients needs, per covariance K: its Cholesky factor (log-determinant and
solves) and K^-1 itself (the log-determinant's gradient touches every entry). LAPACK's ``potri``
gets K^-1 from the factor through ``trtri``, which on this machine's OpenBLAS runs far below the
speed of a matrix product (N = 323: 1.1 ms, against 0.5 ms for the recursive blocking below,
whose work is two triangular products per level). ``lauum`` then forms L^-T L^-1.

Everything runs in place in one Fortran-ordered array: K's lower triangle becomes L, then
L^-1, then K^-1, with no copies and no scratch arrays. scipy's f2py wrappers cannot do that for
a sub-block (they copy anything that is not contiguous, and a block of a matrix is not), so the
blocked inverse calls the same LAPACK/BLAS routines through the function pointers that
``scipy.linalg.cython_blas`` / ``cython_lapack`` publish, with the leading dimension of the
whole array; a call costs about a microsecond and releases the GIL. Only lower triangles are
read or written: what lies above the diagonal is left as it was.
"""

from __future__ import annotations

import ctypes

import numpy as np
from scipy.linalg import cython_blas, cython_lapack


def _cython_function(module, name: str, n_args: int):
    """A ctypes function for ``module``'s exported routine ``name`` (all arguments pointers)."""
    capsule = module.__pyx_capi__[name]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype = ctypes.c_void_p
    get_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    address = get_pointer(capsule, get_name(capsule))
    return ctypes.CFUNCTYPE(None, *[ctypes.c_void_p] * n_args)(address)


_dpotrf = _cython_function(cython_lapack, "dpotrf", 5)  # uplo, n, a, lda, info
_dtrtri = _cython_function(cython_lapack, "dtrtri", 6)  # uplo, diag, n, a, lda, info
_dlauum = _cython_function(cython_lapack, "dlauum", 5)  # uplo, n, a, lda, info
_dtrmm = _cython_function(cython_blas, "dtrmm", 11)
"""side, uplo, transa, diag, m, n, alpha, a, lda, b, ldb"""
_dsyrk = _cython_function(cython_blas, "dsyrk", 10)
"""uplo, trans, n, k, alpha, a, lda, beta, c, ldc"""

_CHARS = ctypes.create_string_buffer(b"LNRT")
_L, _N, _R, _T = (ctypes.addressof(_CHARS) + i for i in range(4))
_DOUBLES = (ctypes.c_double * 2)(1.0, -1.0)
_ONE, _MINUS_ONE = ctypes.addressof(_DOUBLES), ctypes.addressof(_DOUBLES) + 8


class _Ints:
    """A few int arguments and an info word, passed by address (a fresh set per call, so
    concurrent calls from threads cannot share one)."""

    def __init__(self, *values: int) -> None:
        self.array = (ctypes.c_int * (len(values) + 1))(*values)
        base = ctypes.addressof(self.array)
        self.addresses = [base + 4 * i for i in range(len(values) + 1)]

    @property
    def info(self) -> int:
        return self.array[-1]


def _address(F: np.ndarray) -> int:
    """Address of F's first element (``__array_interface__``: 4x cheaper than ``.ctypes``)."""
    return F.__array_interface__["data"][0]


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


def _check_square(F: np.ndarray) -> None:
    """The routines below take raw addresses: F must be a Fortran-ordered float64 square."""
    if not (F.ndim == 2 and F.flags.f_contiguous and F.shape[0] == F.shape[1]
            and F.dtype == np.float64):
        raise ValueError("expected a Fortran-ordered square float64 matrix")


def _lower_view(K: np.ndarray) -> np.ndarray:
    """K itself if Fortran-ordered, else K.T (a C-ordered K's transpose, the same memory):
    a square Fortran-ordered array over K's memory, whose lower triangle is C-ordered K's
    upper one."""
    F = K if K.flags.f_contiguous else K.T
    _check_square(F)
    return F


def cholesky_lower_inplace(F: np.ndarray) -> None:
    """Overwrite the lower triangle of Fortran-ordered F with its Cholesky factor L.

    Raises ``np.linalg.LinAlgError`` if F is not positive definite.
    """
    info = _lower_in_place(_dpotrf, F)
    if info != 0:
        raise np.linalg.LinAlgError(f"covariance is not positive definite (potrf info={info})")


def _lower_in_place(routine, F: np.ndarray) -> int:
    """Run a LAPACK routine of arguments (uplo, n, a, lda, info) on F's lower triangle, in
    place; its info word."""
    _check_square(F)
    n = F.shape[0]
    ints = _Ints(n)
    routine(_L, ints.addresses[0], _address(F), ints.addresses[0], ints.addresses[1])
    return ints.info


def _invert_lower(address: int, n: int, lda: int) -> None:
    """L^-1 over L for the n x n lower-triangular block at ``address`` (leading dimension lda).

    Blocked by halves: [[A, 0], [B, C]]^-1 = [[A^-1, 0], [-C^-1 B A^-1, C^-1]]: invert A and C
    in place, then two triangular products on B in place. The recursion's calls depend only on
    (address, n, lda), so they are planned once (:func:`_inversion_plan`) and replayed: a fit
    inverts the same buffers hundreds of times.
    """
    plan = _inversion_plan(address, n, lda)
    for routine, args in plan.calls:
        routine(*args)
    for ints in plan.leaves:
        if ints.info != 0:
            raise np.linalg.LinAlgError(f"singular triangular factor (trtri info={ints.info})")


class _Plan:
    """The LAPACK/BLAS calls of one blocked inverse, in order, with the argument sets they
    point into (held here so their addresses stay valid) and those of the ``trtri`` leaves,
    whose info words LAPACK writes. Two threads never invert the same block at once, so a plan
    serves one call at a time; plans of different blocks share nothing."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.held: list[_Ints] = []
        self.leaves: list[_Ints] = []


_PLANS: dict[tuple[int, int, int], _Plan] = {}
_PLANS_KEPT = 32
"""Plans kept (a fit uses two; the cache is emptied when it would grow past this)."""


def _inversion_plan(address: int, n: int, lda: int) -> _Plan:
    """The plan of the blocked inverse of the n x n lower block at ``address`` (cached)."""
    key = (address, n, lda)
    plan = _PLANS.get(key)
    if plan is None:
        plan = _Plan()
        _plan_inverse(address, n, lda, plan)
        if len(_PLANS) >= _PLANS_KEPT:
            _PLANS.clear()
        _PLANS[key] = plan
    return plan


def _plan_inverse(address: int, n: int, lda: int, plan: _Plan) -> None:
    """Append the calls inverting the n x n lower block at ``address`` (see _invert_lower)."""
    if n <= LEAF:
        ints = _Ints(n, lda)
        plan.held.append(ints)
        plan.leaves.append(ints)
        plan.calls.append((_dtrtri, (_L, _N, ints.addresses[0], address, ints.addresses[1],
                                     ints.addresses[2])))
        return
    h = n // 2
    a, b, c = address, address + 8 * h, address + 8 * (h + h * lda)
    _plan_inverse(a, h, lda, plan)
    _plan_inverse(c, n - h, lda, plan)
    ints = _Ints(n - h, h, lda)
    plan.held.append(ints)
    m, k, ld = ints.addresses[:3]
    plan.calls.append((_dtrmm, (_L, _L, _N, _N, m, k, _MINUS_ONE, c, ld, b, ld)))  # -C^-1 B
    plan.calls.append((_dtrmm, (_R, _L, _N, _N, m, k, _ONE, a, ld, b, ld)))  # B A^-1


def invert_lower_inplace(F: np.ndarray) -> None:
    """Overwrite the lower triangle L of Fortran-ordered F with L^-1."""
    _check_square(F)
    _invert_lower(_address(F), F.shape[0], F.shape[0])


def lower_product_inplace(F: np.ndarray) -> None:
    """Overwrite the lower triangle M of Fortran-ordered F with M^T M's (LAPACK ``lauum``):
    from L^-1, K^-1 = L^-T L^-1."""
    info = _lower_in_place(_dlauum, F)
    if info != 0:
        raise np.linalg.LinAlgError(f"lauum failed (info={info})")


def _check_panel(F: np.ndarray, B: np.ndarray) -> None:
    """B must be a Fortran-ordered float64 (n, k) panel for the n x n F."""
    _check_square(F)
    if not (B.flags.f_contiguous and B.dtype == np.float64 and B.ndim == 2
            and B.shape[0] == F.shape[0]):
        raise ValueError(f"expected a Fortran-ordered float64 ({F.shape[0]}, k) array")


def lower_times_inplace(F: np.ndarray, B: np.ndarray, transpose: bool = False) -> None:
    """B <- T B (or T^T B) for the lower triangle T of Fortran-ordered F, B (n, k) Fortran-
    ordered, in place."""
    _check_panel(F, B)
    n, k = B.shape
    ints = _Ints(n, k)
    _dtrmm(_L, _L, _T if transpose else _N, _N, ints.addresses[0], ints.addresses[1], _ONE,
           _address(F), ints.addresses[0], _address(B), ints.addresses[0])


def rank_update_lower_inplace(F: np.ndarray, A: np.ndarray, alpha: float, beta: float) -> None:
    """F's lower triangle <- alpha A A^T + beta F's, for A (n, k) Fortran-ordered (``syrk``)."""
    _check_panel(F, A)
    n, k = A.shape
    ints = _Ints(n, k)
    scalars = (ctypes.c_double * 2)(alpha, beta)
    base = ctypes.addressof(scalars)
    _dsyrk(_L, _N, ints.addresses[0], ints.addresses[1], base, _address(A), ints.addresses[0],
           base + 8, _address(F), ints.addresses[0])


def cholesky_inplace(K: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of the symmetric C-ordered K, written over K's memory.

    Returns L (Fortran-ordered, zeros above the diagonal); K itself then holds L^T. Raises
    ``np.linalg.LinAlgError`` if K is not positive definite.
    """
    F = _lower_view(K)
    cholesky_lower_inplace(F)
    F[np.triu_indices(len(F), 1)] = 0.0
    return F


def inverse_from_cholesky(L: np.ndarray, buffers: Buffers | None = None) -> np.ndarray:
    """K^-1's lower triangle (Fortran-ordered, zeros above) from K's lower Cholesky factor L,
    in an array of ``buffers`` if given."""
    out = np.empty(L.shape, order="F") if buffers is None else buffers.get("inverse", L.shape,
                                                                            "F")
    np.copyto(out, np.tril(L))
    invert_lower_inplace(out)
    lower_product_inplace(out)
    return out


def symmetric_from_lower(T: np.ndarray) -> np.ndarray:
    """The full symmetric matrix (C-ordered) whose lower triangle is T's."""
    full = np.tril(T)
    full += np.tril(full, -1).T
    return full

"""Dense symmetric positive-definite linear algebra for the GP objective, as cheap as LAPACK allows.

A GP objective with gradients needs, per covariance K: its log-determinant, solves, and K^-1
itself (the log-determinant's gradient touches every entry). All of them come from L^-1, the
inverse of K's Cholesky factor (K = L L^T): log|K| = -2 sum(log(diag(L^-1))), solves are two
triangular products with it, and ``lauum`` forms K^-1 = L^-T L^-1. L^-1 is built by halves
straight from K (:func:`inverse_factor_inplace`), so all but the small leaf blocks' work is
triangular products and rank updates, OpenBLAS's fastest routines here: Cholesky (``potrf``)
then triangular inversion cost 0.72 ms at N = 323, this 0.63 ms (``potrf`` spends its time in
triangular solves, which run at less than half the speed of a triangular product; LAPACK's
``trtri`` on a whole factor is slower still, 1.1 ms against 0.5 ms for the blocked inverse by
halves, :func:`invert_lower_inplace`, which prediction uses on a factor it has).

Everything runs in place in one Fortran-ordered array: K's lower triangle becomes L^-1, then
K^-1, with no copies and no scratch arrays. scipy's f2py wrappers cannot do that for
a sub-block (they copy anything that is not contiguous, and a block of a matrix is not), so the
blocked routines call the LAPACK/BLAS routines through the function pointers that
``scipy.linalg.cython_blas`` / ``cython_lapack`` publish, with the leading dimension of the
whole array. Their calls are planned once per (buffer, size) and the plan is replayed by a
compiled loop (``gp.calls``) that holds no GIL: through ctypes each call cost about a
microsecond and a GIL hand-over, which with the objective's two terms on two threads made the
threads wait for each other (one evaluation there 3.73 -> 2.49 ms, min of 600 interleaved, at
load ~6.5; one thread 3.47 -> 3.30 ms). Only lower triangles are read or written: what lies
above the diagonal is left as it was.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable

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


def _routine_address(routine) -> int:
    """The address of a ctypes function made by :func:`_cython_function`."""
    return ctypes.cast(routine, ctypes.c_void_p).value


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
"""Blocks at most this big are inverted by LAPACK's ``trtri`` in the blocked triangular
inverse (measured fastest at 32-128)."""
FACTOR_LEAF = 32
"""Blocks at most this big are left to LAPACK's ``potrf`` then ``trtri`` in the inverse
factor: with its calls made from compiled code (``gp.calls``), 16-32 are fastest (N = 323:
0.555 ms, against 0.59 at 48-64 and 0.66 at 96)."""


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


class _Plan:
    """The LAPACK/BLAS calls of one blocked routine on one block, in order, with the argument
    sets they point into (held here so their addresses stay valid) and the leaves' info words,
    which LAPACK writes, each with what a nonzero one means. Two threads never work on the same
    block at once, so a plan serves one call at a time; plans of different blocks share
    nothing."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.held: list = []
        self.checks: list[tuple[_Ints, str]] = []
        self.table: np.ndarray | None = None

    def ints(self, *values: int, failure: str | None = None) -> list[int]:
        """Addresses of a new held argument set (the info word last); with ``failure``, its
        info word is checked after the calls, and a nonzero one raises that message."""
        ints = _Ints(*values)
        self.held.append(ints)
        if failure is not None:
            self.checks.append((ints, failure))
        return ints.addresses

    def doubles(self, *values: float) -> list[int]:
        """Addresses of new held double arguments."""
        array = (ctypes.c_double * len(values))(*values)
        self.held.append(array)
        return [ctypes.addressof(array) + 8 * i for i in range(len(values))]

    def run(self) -> None:
        """Make the calls (in compiled code, one GIL release for all: ``gp.calls``); raise
        ``np.linalg.LinAlgError`` if a leaf reported failure."""
        from gpdmgraph.gp import calls  # numba loads on first use

        if self.table is None:
            self.table = calls.call_table([(_routine_address(routine), args)
                                           for routine, args in self.calls])
        calls.run_calls(self.table)
        for ints, message in self.checks:
            if ints.info != 0:
                raise np.linalg.LinAlgError(f"{message}, info={ints.info}")


_NOT_POSITIVE = "covariance is not positive definite (potrf on a leaf block)"
_SINGULAR = "singular triangular factor (trtri on a leaf block)"
_PLANS: dict[tuple, _Plan] = {}
_PLANS_KEPT = 32
"""Plans kept (a fit uses four; the cache is emptied when it would grow past this)."""


def _cached_plan(key: tuple, build: Callable[[_Plan], None]) -> _Plan:
    """The plan ``build`` fills, cached under ``key`` (what its calls depend on: the routine,
    the arrays' addresses, sizes and scalars). Planned once, replayed: a fit works on the same
    buffers hundreds of times, and building a call's ctypes arguments costs more than the
    call."""
    plan = _PLANS.get(key)
    if plan is None:
        plan = _Plan()
        build(plan)
        if len(_PLANS) >= _PLANS_KEPT:
            _PLANS.clear()
        _PLANS[key] = plan
    return plan


def _blocks(address: int, n: int, lda: int) -> tuple[int, int, int, int]:
    """The halves of the n x n block at ``address``: h and the addresses of the blocks
    [[A, .], [B, C]] (A h x h, B (n - h) x h, C (n - h) x (n - h))."""
    h = n // 2
    return h, address, address + 8 * h, address + 8 * (h + h * lda)


def _plan_inverse(address: int, n: int, lda: int, plan: _Plan) -> None:
    """Append the calls overwriting the n x n lower-triangular block at ``address`` with its
    inverse, by halves: [[A, 0], [B, C]]^-1 = [[A^-1, 0], [-C^-1 B A^-1, C^-1]]: invert A and
    C in place, then two triangular products on B in place."""
    if n <= LEAF:
        n_, lda_, info = plan.ints(n, lda, failure=_SINGULAR)
        plan.calls.append((_dtrtri, (_L, _N, n_, address, lda_, info)))
        return
    h, a, b, c = _blocks(address, n, lda)
    _plan_inverse(a, h, lda, plan)
    _plan_inverse(c, n - h, lda, plan)
    m, k, ld, _ = plan.ints(n - h, h, lda)
    plan.calls.append((_dtrmm, (_L, _L, _N, _N, m, k, _MINUS_ONE, c, ld, b, ld)))  # -C^-1 B
    plan.calls.append((_dtrmm, (_R, _L, _N, _N, m, k, _ONE, a, ld, b, ld)))  # B A^-1


def _plan_inverse_factor(address: int, n: int, lda: int, plan: _Plan) -> None:
    """Append the calls overwriting the lower triangle of the n x n symmetric block K at
    ``address`` with L^-1, K = L L^T, by halves: with K = [[P, .], [Q, S]] and
    L = [[A, 0], [B, C]], A^-1 comes from P by recursion, then B = Q A^-T, then C^-1 from
    S - B B^T by recursion, and last the lower-left block of L^-1, -C^-1 B A^-1. Every product
    is a triangular product or a rank update (no triangular solve: OpenBLAS's trsm runs at less
    than half their speed here); LAPACK's potrf and trtri do the leaves."""
    if n <= FACTOR_LEAF:
        n_, lda_, info = plan.ints(n, lda, failure=_NOT_POSITIVE)
        plan.calls.append((_dpotrf, (_L, n_, address, lda_, info)))
        n_, lda_, info = plan.ints(n, lda, failure=_SINGULAR)
        plan.calls.append((_dtrtri, (_L, _N, n_, address, lda_, info)))
        return
    h, a, b, c = _blocks(address, n, lda)
    _plan_inverse_factor(a, h, lda, plan)
    m, k, ld, _ = plan.ints(n - h, h, lda)
    plan.calls.append((_dtrmm, (_R, _L, _T, _N, m, k, _ONE, a, ld, b, ld)))  # B = Q A^-T
    plan.calls.append((_dsyrk, (_L, _N, m, k, _MINUS_ONE, b, ld, _ONE, c, ld)))  # S - B B^T
    _plan_inverse_factor(c, n - h, lda, plan)
    plan.calls.append((_dtrmm, (_L, _L, _N, _N, m, k, _MINUS_ONE, c, ld, b, ld)))  # -C^-1 B
    plan.calls.append((_dtrmm, (_R, _L, _N, _N, m, k, _ONE, a, ld, b, ld)))  # (...) A^-1


def inverse_factor_inplace(F: np.ndarray) -> None:
    """Overwrite the lower triangle of Fortran-ordered F, holding a symmetric positive-
    definite K's, with L^-1 for K's Cholesky factor L (K = L L^T), never forming L as a whole:
    what Cholesky then triangular inversion give, about 12 % faster at N = 323 (22 % at 720).
    log|K| is ``-2 sum(log(diag))`` of the result.

    Raises ``np.linalg.LinAlgError`` if K is not positive definite.
    """
    _check_square(F)
    n, address = F.shape[0], _address(F)
    _cached_plan(("inverse factor", address, n),
                 lambda plan: _plan_inverse_factor(address, n, n, plan)).run()


def inverse_factor_times_inplace(F: np.ndarray, B: np.ndarray) -> None:
    """:func:`inverse_factor_inplace` on F, then B <- L^-1 B for B (n, k) Fortran-ordered,
    in place (one cached plan for both: the first half of a Gaussian log-density)."""
    _check_panel(F, B)
    (n, k), a, b = B.shape, _address(F), _address(B)

    def build(plan: _Plan) -> None:
        _plan_inverse_factor(a, n, n, plan)
        n_, k_, _ = plan.ints(n, k)
        plan.calls.append((_dtrmm, (_L, _L, _N, _N, n_, k_, _ONE, a, n_, b, n_)))

    _cached_plan(("inverse factor times", a, n, b, k), build).run()


def inverse_and_update_inplace(F: np.ndarray, B: np.ndarray, alpha: float,
                               beta: float) -> None:
    """With L^-1 in the lower triangle of Fortran-ordered F: B <- L^-T B (so an L^-1 Y there
    becomes K^-1 Y), then F's lower triangle <- alpha B B^T + beta K^-1, K^-1 = L^-T L^-1 by
    ``lauum``, for B (n, k) Fortran-ordered (one cached plan: the second half of a Gaussian
    log-density, whose dL/dK this is for alpha = -1, beta = k)."""
    _check_panel(F, B)
    (n, k), a, b = B.shape, _address(F), _address(B)

    def build(plan: _Plan) -> None:
        n_, k_, _ = plan.ints(n, k)
        plan.calls.append((_dtrmm, (_L, _L, _T, _N, n_, k_, _ONE, a, n_, b, n_)))
        n_, _, info = plan.ints(n, n, failure="lauum failed")
        plan.calls.append((_dlauum, (_L, n_, a, n_, info)))
        n_, k_, _ = plan.ints(n, k)
        scale, weight = plan.doubles(alpha, beta)
        plan.calls.append((_dsyrk, (_L, _N, n_, k_, scale, b, n_, weight, a, n_)))

    _cached_plan(("inverse and update", a, n, b, k, float(alpha), float(beta)), build).run()


def invert_lower_inplace(F: np.ndarray) -> None:
    """Overwrite the lower triangle L of Fortran-ordered F with L^-1."""
    _check_square(F)
    n, address = F.shape[0], _address(F)
    _cached_plan(("inverse", address, n), lambda plan: _plan_inverse(address, n, n, plan)).run()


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

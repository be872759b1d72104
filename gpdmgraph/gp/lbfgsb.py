"""L-BFGS-B for the GPDM fit: scipy's algorithm, driven without ``scipy.optimize.minimize``.

The fit spends about 3.6 ms per iteration in the objective at N = 323, and
``minimize(method="L-BFGS-B")`` adds about 0.3 ms more of Python around scipy's compiled core
(``ScalarFunction``'s memoisation and copies, an ``OptimizeResult`` per iteration for the
callback). :func:`minimize_lbfgsb` runs the same loop as scipy 1.15-1.17's
``_minimize_lbfgsb`` over the same compiled ``setulb`` (the C port of Byrd, Lu, Nocedal and
Zhu's code), with the same arguments, workspace, stopping tests and memoisation, so it takes the
same steps to the bit (``tests/test_gp_lbfgsb.py`` checks every iterate against ``minimize``).
``setulb`` is private to scipy: the loop is used only where its interface is the one this was
written against (checked from its signature), and anywhere else :func:`minimize_lbfgsb` calls
``scipy.optimize.minimize`` instead, which gives the same result more slowly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

try:
    from scipy.optimize import _lbfgsb
except ImportError:  # pragma: no cover - a scipy without the private module
    _lbfgsb = None

SETULB_SIGNATURE = ("setulb(m,x,l,u,nbd,f,g,factr,pgtol,wa,iwa,task,lsave,isave,dsave,maxls,"
                    "ln_task)")
"""The interface of scipy 1.15-1.17's ``_lbfgsb.setulb`` (its docstring's first line)."""

_FG, _NEW_X, _CONVERGENCE, _STOP = 3, 1, 4, 5
"""``task[0]`` codes of ``setulb``: evaluate f and g, new iterate, converged, stop."""
_STOP_CALLBACK, _STOP_MAXITER, _STOP_MAXFUN = 505, 504, 502
"""``task[1]`` reasons given with ``_STOP`` (scipy's own codes)."""


class Result(NamedTuple):
    """Where L-BFGS-B ended."""

    x: np.ndarray
    fun: float
    nit: int
    """Iterations completed."""
    nfev: int
    """Objective evaluations."""
    status: int
    """0 converged (L-BFGS-B's own tests), 1 the iteration or evaluation budget, 2 otherwise
    (stopped by the callback, or a line search failure): scipy's ``OptimizeResult.status``."""


def lean_driver_available() -> bool:
    """Whether scipy's compiled ``setulb`` has the interface the lean loop was written for."""
    doc = getattr(getattr(_lbfgsb, "setulb", None), "__doc__", None) or ""
    return doc.strip().splitlines()[:1] == [SETULB_SIGNATURE]


def minimize_lbfgsb(
    fun: Callable[[np.ndarray], tuple[float, np.ndarray]],
    x0: np.ndarray,
    bounds: Sequence[tuple[float | None, float | None]],
    maxiter: int,
    ftol: float,
    gtol: float,
    maxcor: int,
    callback: Callable[[np.ndarray, float], bool] | None = None,
    maxls: int = 20,
    maxfun: int = 15000,
    lean: bool | None = None,
) -> Result:
    """Minimise ``fun`` (returning value and gradient) from ``x0`` within ``bounds`` (pairs,
    ``None`` for no bound) as ``scipy.optimize.minimize(fun, x0, jac=True,
    method="L-BFGS-B", ...)`` does with these options.

    ``callback(x, f)`` runs after every iteration; returning True stops the run (status 2),
    as raising StopIteration in scipy's callback does. ``fun`` receives a copy of the
    optimiser's array, which it may keep but must not change (it is the memoised point).
    ``lean`` forces the loop (True) or ``minimize`` (False);
    by default the loop runs where :func:`lean_driver_available`.
    """
    if lean is None:
        lean = lean_driver_available()
    if not lean:
        return _with_minimize(fun, x0, bounds, maxiter, ftol, gtol, maxcor, callback, maxls,
                              maxfun)
    if maxls <= 0:
        raise ValueError("maxls must be positive")
    x = np.array(np.asarray(x0, dtype=np.float64).ravel())
    n = x.size
    if len(bounds) != n:
        raise ValueError(f"{len(bounds)} bounds for {n} variables")
    lower = np.array([-np.inf if lo is None else lo for lo, _ in bounds], dtype=np.float64)
    upper = np.array([np.inf if hi is None else hi for _, hi in bounds], dtype=np.float64)
    if np.any(lower > upper):
        raise ValueError("a lower bound is greater than its upper bound")
    np.clip(x, lower, upper, out=x)
    # setulb's bound codes: 0 none, 1 lower only, 2 both, 3 upper only (0 where infinite).
    has_lower, has_upper = np.isfinite(lower), np.isfinite(upper)
    nbd = np.where(has_lower, np.where(has_upper, 2, 1), np.where(has_upper, 3, 0))
    nbd = nbd.astype(np.int32)
    low_bnd = np.where(has_lower, lower, 0.0)
    upper_bnd = np.where(has_upper, upper, 0.0)

    m = int(maxcor)
    factr = ftol / np.finfo(float).eps
    wa = np.zeros(2 * m * n + 5 * n + 11 * m * m + 8 * m, np.float64)
    iwa = np.zeros(3 * n, dtype=np.int32)
    task = np.zeros(2, dtype=np.int32)
    ln_task = np.zeros(2, dtype=np.int32)
    lsave = np.zeros(4, dtype=np.int32)
    isave = np.zeros(44, dtype=np.int32)
    dsave = np.zeros(29, dtype=np.float64)
    g = np.zeros(n, dtype=np.float64)

    # scipy's ScalarFunction evaluates at x0 on construction and memoises the last point.
    last_x = x.copy()
    f, g_last = _evaluate(fun, last_x)
    nfev = 1
    f_arg = 0.0  # scipy's first setulb call sees f = 0 and g = 0, then the evaluated ones
    n_iterations = 0
    while True:
        _lbfgsb.setulb(m, x, low_bnd, upper_bnd, nbd, f_arg, g, factr, gtol, wa, iwa, task,
                       lsave, isave, dsave, maxls, ln_task)
        if task[0] == _FG:
            if not np.array_equal(x, last_x):
                last_x = x.copy()
                f, g_last = _evaluate(fun, last_x)
                nfev += 1
            f_arg = f
            g = g_last.copy()  # setulb gets its own copy, as scipy's loop gives it
        elif task[0] == _NEW_X:
            n_iterations += 1
            if callback is not None and callback(x, f_arg):
                task[0], task[1] = _STOP, _STOP_CALLBACK
            if n_iterations >= maxiter:
                task[0], task[1] = _STOP, _STOP_MAXITER
            elif nfev > maxfun:
                task[0], task[1] = _STOP, _STOP_MAXFUN
        else:
            break
    if task[0] == _CONVERGENCE:
        status = 0
    elif nfev > maxfun or n_iterations >= maxiter:
        status = 1
    else:
        status = 2
    return Result(x, float(f_arg), n_iterations, nfev, status)


def _evaluate(fun, x: np.ndarray) -> tuple[float, np.ndarray]:
    """``fun(x)`` as float value and float64 gradient (what scipy's wrappers make of it)."""
    value, grad = fun(x)
    return float(value), np.asarray(grad, dtype=np.float64)


def _with_minimize(fun, x0, bounds, maxiter, ftol, gtol, maxcor, callback, maxls, maxfun):
    """The same run through ``scipy.optimize.minimize`` (any scipy)."""
    def on_iter(intermediate_result) -> None:
        if callback(intermediate_result.x, float(intermediate_result.fun)):
            raise StopIteration

    res = minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=bounds,
                   callback=None if callback is None else on_iter,
                   options={"maxiter": maxiter, "ftol": ftol, "gtol": gtol, "maxcor": maxcor,
                            "maxls": maxls, "maxfun": maxfun})
    status = 2 if res.status == 99 else int(res.status)  # 99: minimize's "callback stopped it"
    return Result(res.x, float(res.fun), int(res.nit), int(res.nfev), status)

"""The fit's L-BFGS-B loop takes scipy's steps to the bit, on the installed scipy."""

import numpy as np
import pytest
from scipy.optimize import minimize

from gpdmgraph.gp import GPDM, lbfgsb


def bounded_rosenbrock(x):
    """A 20-variable Rosenbrock with a quadratic pull, value and gradient."""
    a, b = x[:-1], x[1:]
    f = np.sum(100.0 * (b - a**2) ** 2 + (1.0 - a) ** 2) + 0.01 * np.sum(x**2)
    g = 0.02 * x
    g[:-1] += -400.0 * a * (b - a**2) - 2.0 * (1.0 - a)
    g[1:] += 200.0 * (b - a**2)
    return float(f), g


X0 = np.linspace(-1.5, 2.0, 20)
BOUNDS = [(None, None)] * 8 + [(-0.5, 0.8)] * 6 + [(0.1, None)] * 3 + [(None, 0.9)] * 3
"""Free, two-sided, lower-only and upper-only variables; the start lies outside some."""


def scipy_run(maxiter, stop_at=None):
    """scipy's own L-BFGS-B: result and the (x, f) it hands its callback each iteration."""
    seen = []

    def on_iter(intermediate_result):
        seen.append((intermediate_result.x.copy(), float(intermediate_result.fun)))
        if stop_at is not None and len(seen) >= stop_at:
            raise StopIteration

    res = minimize(bounded_rosenbrock, X0, jac=True, method="L-BFGS-B", bounds=BOUNDS,
                   callback=on_iter,
                   options={"maxiter": maxiter, "ftol": 1e-12, "gtol": 1e-6, "maxcor": 20})
    return res, seen


def lean_run(maxiter, stop_at=None, lean=True):
    seen = []

    def on_iter(x, f):
        seen.append((x.copy(), f))
        return stop_at is not None and len(seen) >= stop_at

    res = lbfgsb.minimize_lbfgsb(bounded_rosenbrock, X0, BOUNDS, maxiter=maxiter, ftol=1e-12,
                                 gtol=1e-6, maxcor=20, callback=on_iter, lean=lean)
    return res, seen


def test_the_installed_scipy_has_the_interface_the_loop_drives():
    # A scipy whose setulb changed would silently fall back to minimize (slower): fail here.
    assert lbfgsb.lean_driver_available()


@pytest.mark.parametrize("lean", [True, False])
@pytest.mark.parametrize("maxiter, stop_at, status", [(1000, None, 0), (25, None, 1),
                                                      (1000, 17, 2)])
def test_same_iterates_value_and_counts_as_scipy(lean, maxiter, stop_at, status):
    ref, ref_seen = scipy_run(maxiter, stop_at)
    res, seen = lean_run(maxiter, stop_at, lean)
    assert res.status == status
    assert ref.status == (99 if status == 2 else status)  # minimize's code for a callback stop
    assert (res.nit, res.nfev) == (ref.nit, ref.nfev)
    assert np.array_equal(res.x, ref.x) and res.fun == ref.fun
    assert len(seen) == len(ref_seen) == ref.nit
    for (x, f), (x_ref, f_ref) in zip(seen, ref_seen, strict=True):
        assert np.array_equal(x, x_ref) and f == f_ref
    if status == 0:  # it really converged: inside the bounds, near the optimum
        lower = np.array([-np.inf if lo is None else lo for lo, _ in BOUNDS])
        upper = np.array([np.inf if hi is None else hi for _, hi in BOUNDS])
        assert np.all(res.x >= lower) and np.all(res.x <= upper)
        assert res.fun < bounded_rosenbrock(np.clip(X0, lower, upper))[0] / 100


def test_gpdm_fit_is_the_same_through_either_loop(monkeypatch):
    rng = np.random.default_rng(3)
    t = np.linspace(0, 4 * np.pi, 60)
    Y = np.column_stack([np.sin(t), np.cos(t), np.sin(2 * t)]) @ rng.normal(size=(3, 6))
    Y += 0.05 * rng.normal(size=Y.shape)
    fits = []
    for lean in (True, False):
        monkeypatch.setattr(lbfgsb, "lean_driver_available", lambda lean=lean: lean)
        fits.append(GPDM(max_iter=30, n_rounds=2, seed=0).fit(Y))
    a, b = fits
    assert a.n_iter_ == b.n_iter_ and a.round_stops_ == b.round_stops_
    assert np.array_equal(a.Z_, b.Z_) and np.array_equal(a.log_alpha_, b.log_alpha_)
    assert a.objective_ == b.objective_


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError, match="bounds for"):
        lbfgsb.minimize_lbfgsb(bounded_rosenbrock, X0, BOUNDS[:-1], 10, 1e-12, 1e-6, 20)
    with pytest.raises(ValueError, match="greater than"):
        lbfgsb.minimize_lbfgsb(bounded_rosenbrock, X0, [(1.0, 0.0)] * 20, 10, 1e-12, 1e-6, 20)

"""GPDM learning speed: our GPDM against GPy's GPLVM on the same poses, interleaved in one run.

Both models get the same standardised poses (CMU 07_01 + 07_02 at 60 Hz, N = 323, D = 62), the
same latent dimension (d = 3), the same threads and the same optimiser, scipy's compiled
L-BFGS-B with the same options (GPy supplies its GPLVM's objective and gradient, with its own
kernel RBF + bias and PCA initialisation). Ours drives that compiled core through its own loop
(``gp.lbfgsb``: the steps of ``scipy.optimize.minimize`` to the bit, less Python per
iteration); GPy runs through ``scipy.optimize.minimize``, as GPy's own ``optimize`` does, and
once more through our loop, to show what the loop alone is worth to it. "Threads" means cores
either may use: with 1, both run every BLAS call on one thread; with 2, ours evaluates its
mapping and dynamics terms side by side (``n_threads=2``, each BLAS call still on one thread)
and GPy's BLAS gets 2 threads (GPy has nothing else to run in parallel). Printed:

* the library versions, and the load average before and after (other jobs share the cores);
  every timed fit starts after an untimed ``gc.collect()``, so no fit pays for the garbage of
  the one before it;
* **same budget**, for each ``--threads`` setting: both given the same L-BFGS iteration budget
  (ours 3 rounds of ``max_iter``, the W weights solved between rounds; GPy one run), ours once
  with its default stall rule (a round ends when the objective stops falling) and once with it
  off (the whole budget spent), GPy through ``minimize`` and through our loop; repeated
  ``--repeats`` times, the fits alternating, wall-clock (min / median) and CPU time
  (``time.process_time``, all threads, min) for each, per iteration, and the ratios;
* **own convergence**: ours with its default stall rule and a large budget; GPy with GPy's own
  L-BFGS-B defaults (paramz: ``fmin_l_bfgs_b`` factr 1e7, pgtol 1e-5, m = 10) and a large budget;
* for every fit of ours, the iterations, whether the stall rule stopped it, the objective and
  the reconstruction error: mean 15-marker error (mm) of the mean prediction from each sequence's
  first latent point against the training poses (``SingleGPDM.reconstruction_error_mm``), also
  for 07_01 alone (the README's latent-space picture), with its spread over ``--seeds`` fits
  on the same poses plus 1e-6 standard deviations of seeded noise;
* one objective-plus-gradient evaluation at N = 60 / 120 / 240 / 323 / 480 (min of 300, one
  thread), and at N = 323 the same with the two terms side by side;
* the gesture v2 protocol's single GPDM (CMU 135_06 frames 1-720 at 60 Hz, the default fit of
  ``gpdmgraph train 135_06 --frames 1:720 --fps 60 --method gpdm``), unless ``--no-gesture``.

    python benchmarks/bench_gpdm.py [--repeats 3] [--seeds 12] [--threads 1 [2]] [--no-gesture]
                                    [--plot docs/gpdm_walk_latent.png]

The objective's compiled parts (``gp.contract``, ``gp.calls``, numba) are loaded before anything
is timed.
GPy is imported here only (``pip install -e .[bench]``).
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy
from scipy.optimize import minimize
from threadpoolctl import threadpool_info, threadpool_limits

from gpdmgraph import datasets
from gpdmgraph.gp import GPDM, objective
from gpdmgraph.gp.gpdm import LOG_ALPHA_INIT, LOG_BETA_INIT, _dynamics_indices, _whitened_pca
from gpdmgraph.gp.lbfgsb import minimize_lbfgsb
from gpdmgraph.gp.linalg import Buffers
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.motion.skeleton import marker_error

BUDGET_ROUNDS = 3
"""Our fit's rounds; the same budget is ``BUDGET_ROUNDS * max_iter`` iterations for GPy."""


def walking_poses(names: tuple[str, ...]) -> tuple[FeatureSpec, list[np.ndarray]]:
    """The feature spec and pose sequences of bundled motions at 60 Hz."""
    motions = [datasets.load(name, fps=60) for name in names]
    spec = FeatureSpec.fit(motions)
    return spec, [spec.encode(m) for m in motions]


def reconstruction_mm(spec: FeatureSpec, model: GPDM) -> float:
    """Mean 15-marker error (mm) of the mean-prediction reconstruction, both at one root."""
    Y, R = model.Y_, model.reconstruct()
    ground, heading = np.zeros((len(Y), 2)), np.zeros(len(Y))
    return float(np.mean(marker_error(spec.markers(R, ground, heading),
                                      spec.markers(Y, ground, heading))))


def timed(run: Callable[[], object], collect: bool = True) -> tuple[object, float, float]:
    """``run()``'s result, wall-clock seconds and CPU seconds of this process.

    Python's garbage is collected first, untimed: a GPy model leaves tens of thousands of
    objects behind, and the full collection they trigger (65-80 ms, measured) would otherwise
    land in whichever fit runs next. ``collect=False`` for short runs timed many times: a
    collection walks every object and leaves the caches cold (one evaluation at N = 323 timed
    right after one: 3.5 against 2.7 ms)."""
    if collect:
        gc.collect()
    wall, cpu = time.perf_counter(), time.process_time()
    out = run()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def fit_ours(seqs: list[np.ndarray], max_iter: int, tol: float, threads: int = 1) -> GPDM:
    """Our GPDM from the plain whitened PCA start (no start jitter), the start GPy gets."""
    return GPDM(latent_dim=3, max_iter=max_iter, n_rounds=BUDGET_ROUNDS, tol=tol, seed=0,
                start_jitter=0.0, n_threads=threads).fit(seqs)


def fit_gpy(Ys: np.ndarray, options: dict, threads: int = 1, lean: bool = False) -> dict:
    """GPy's GPLVM (d = 3) on standardised poses Ys by scipy's L-BFGS-B, ``threads`` BLAS
    threads: through ``scipy.optimize.minimize``, or with ``lean`` through our fit's loop."""
    import GPy

    with threadpool_limits(limits=threads, user_api="blas"):
        model = GPy.models.GPLVM(Ys, 3)
        x0 = model.optimizer_array.copy()
        if lean:
            res = minimize_lbfgsb(model._objective_grads, x0, [(None, None)] * len(x0),
                                  maxiter=options["maxiter"], ftol=options["ftol"],
                                  gtol=options["gtol"], maxcor=options["maxcor"],
                                  maxfun=options["maxfun"])
        else:
            res = minimize(model._objective_grads, x0, jac=True, method="L-BFGS-B",
                           options=options)
        model.optimizer_array = res.x
    return {"nit": int(res.nit), "nfev": int(res.nfev), "objective": float(res.fun),
            "converged": res.status == 0}


def describe_ours(spec: FeatureSpec, model: GPDM) -> str:
    return (f"{model.n_iter_} iterations (rounds ended by: {', '.join(model.round_stops_)}), "
            f"objective {model.objective_:.1f}, "
            f"reconstruction {reconstruction_mm(spec, model):.2f} mm")


def summary(times: list[float]) -> str:
    return f"min {min(times):.2f} s, median {np.median(times):.2f} s"


def same_budget(spec, seqs, Ys, max_iter: int, repeats: int, threads: int) -> dict:
    """Print the same-budget comparison; return each fit's wall-clock times."""
    budget = BUDGET_ROUNDS * max_iter
    how = ("one thread each (every BLAS call on one thread)" if threads == 1 else
           f"{threads} threads each (ours: the two terms side by side, each BLAS call on one "
           f"thread; GPy: {threads} BLAS threads)")
    print(f"\nsame budget: at most {budget} L-BFGS iterations each, {how}, {repeats} repeats "
          f"alternating; load average {load()}")
    options = {"maxiter": budget, "maxfun": 10 * budget, "ftol": 1e-12, "gtol": 1e-6,
               "maxcor": 20}
    runs = {"ours": (lambda: fit_ours(seqs, max_iter, GPDM().tol, threads)),
            "ours, stall rule off": (lambda: fit_ours(seqs, max_iter, 0.0, threads)),
            "GPy GPLVM": (lambda: fit_gpy(Ys, options, threads)),
            "GPy GPLVM, our loop": (lambda: fit_gpy(Ys, options, threads, lean=True))}
    walls: dict[str, list[float]] = {name: [] for name in runs}
    cpus: dict[str, list[float]] = {name: [] for name in runs}
    results: dict[str, object] = {}
    for _ in range(repeats):
        for name, run in runs.items():
            results[name], wall, cpu = timed(run)
            walls[name].append(wall)
            cpus[name].append(cpu)
    for name, result in results.items():
        if isinstance(result, GPDM):
            iters, what = result.n_iter_, describe_ours(spec, result)
        else:
            iters = result["nit"]
            what = (f"{iters} iterations, {result['nfev']} evaluations, "
                    f"objective {result['objective']:.1f}")
        print(f"  {name:21s}: {summary(walls[name])} wall, {min(cpus[name]):.2f} s CPU "
              f"({min(cpus[name]) / iters * 1e3:.1f} ms CPU per iteration); {what}")
    for gpy in ("GPy GPLVM", "GPy GPLVM, our loop"):
        gpy_wall, gpy_cpu = walls[gpy], cpus[gpy]
        for name in ("ours", "ours, stall rule off"):
            print(f"  speed ratio {gpy} / {name}: {min(gpy_wall) / min(walls[name]):.2f}x "
                  f"(min wall), {np.median(gpy_wall) / np.median(walls[name]):.2f}x (median "
                  f"wall), {min(gpy_cpu) / min(cpus[name]):.2f}x (min CPU)")
    return walls


def spread_07_01(max_iter: int, seeds: int) -> None:
    """Our default fit on 07_01 alone (the README's latent picture), and again on the same
    poses plus 1e-6 standard deviations of seeded noise: the open-loop reconstruction error is
    chaotic in the optimiser's path, so one fit's millimetres are one draw of a spread."""
    spec, (X,) = walking_poses(("07_01",))
    errors = []
    for seed in range(seeds):
        noise = np.random.default_rng(seed).standard_normal(X.shape) * X.std(axis=0)
        model = fit_ours([X + 1e-6 * noise * (seed > 0)], max_iter, tol=GPDM().tol)
        errors.append(reconstruction_mm(spec, model))
        if seed == 0:
            print(f"  ours on 07_01 alone (N = {len(X)}, default settings): "
                  f"{model.fit_seconds_:.2f} s; {describe_ours(spec, model)}")
    if seeds > 1:
        print(f"  07_01 reconstruction over {seeds} fits (poses + 1e-6 std noise, seeds "
              f"0-{seeds - 1}; seed 0 unperturbed): median {np.median(errors):.2f} mm, "
              f"range {min(errors):.2f}-{max(errors):.2f} mm "
              f"({', '.join(f'{e:.2f}' for e in errors)})")


def own_convergence(spec, seqs, Ys) -> None:
    print("\nown convergence (large budgets)")
    model, wall, cpu = timed(lambda: fit_ours(seqs, 1000, tol=GPDM().tol))
    print(f"  ours GPDM : {wall:.2f} s wall, {cpu:.2f} s CPU; {describe_ours(spec, model)}")
    gpy, wall, cpu = timed(lambda: fit_gpy(Ys, {"maxiter": 10000, "maxfun": 100000,
                                                "ftol": 1e7 * np.finfo(float).eps,
                                                "gtol": 1e-5, "maxcor": 10}))
    state = "converged" if gpy["converged"] else "not converged"
    print(f"  GPy GPLVM : {wall:.2f} s wall, {cpu:.2f} s CPU; {gpy['nit']} iterations ({state}), "
          f"{gpy['nfev']} evaluations, objective {gpy['objective']:.1f}")


def evaluation_ms(
    seqs: list[np.ndarray], repeats: int = 300, executor: ThreadPoolExecutor | None = None
) -> tuple[float, float]:
    """Min wall-clock and CPU milliseconds of one objective value with every gradient, at the
    fit's initial point, with the fit's reused work arrays and one BLAS thread (with an
    ``executor``, the dynamics term on it beside the mapping term)."""
    Y = np.vstack(seqs)
    Ys = (Y - Y.mean(0)) / (Y.std(0) + 1e-12)
    X = _whitened_pca(Ys, 3)
    pairs = _dynamics_indices([len(s) for s in seqs])
    buffers = Buffers()
    walls, cpus = [], []
    gc.collect()
    with threadpool_limits(limits=1, user_api="blas"):
        for _ in range(repeats + 1):
            _, wall, cpu = timed(lambda: objective.negative_log_posterior(
                X, Ys, LOG_BETA_INIT, LOG_ALPHA_INIT, pairs, buffers=buffers,
                executor=executor), collect=False)
            walls.append(wall)
            cpus.append(cpu)
    return min(walls[1:]) * 1e3, min(cpus[1:]) * 1e3


def gesture_fit() -> None:
    motion = datasets.load("135_06", fps=60).select(1, 720)
    spec = FeatureSpec.fit([motion])
    X = spec.encode(motion)
    model, wall, cpu = timed(lambda: GPDM(latent_dim=3, max_iter=100, n_rounds=3).fit(X))
    print(f"\ngesture v2 single GPDM, CMU 135_06 frames 1-720 at 60 Hz (N = {len(X)}): "
          f"{wall:.2f} s wall, {cpu:.2f} s CPU; {describe_ours(spec, model)}")


def plot_latent(path: str) -> None:
    """The 07_01 latent trajectory (circles) and the mean prediction from z1 (crosses)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, (X,) = walking_poses(("07_01",))
    model = GPDM(seed=0, start_jitter=0.0).fit(X)  # the plain PCA start, as the spread's first fit
    Z, P = model.Z_, model.mean_prediction(model.Z_[0], len(model.Z_))
    fig = plt.figure(figsize=(11, 4.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*Z.T, "o-", ms=2.5, lw=0.8, label="learned latent points")
    ax.plot(*P.T, "x-", ms=3, lw=0.6, label="mean prediction from z1 (Eq. 10)")
    ax.set_title("GPDM latent space, CMU 07_01 at 60 Hz")
    ax.legend(loc="upper left", fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(np.arange(1, len(Z) + 1), Z)
    ax2.set_xlabel("frame (60 Hz)")
    ax2.set_ylabel("latent coordinate")
    ax2.set_title("each latent dimension over time: one loop per gait cycle")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")


def load() -> str:
    """The 1, 5 and 15 minute load averages (2 cores on the machine this was written on)."""
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


def versions() -> str:
    import GPy
    import paramz

    blas = ", ".join(f"{i.get('internal_api')} {i.get('version')}" for i in threadpool_info()
                     if i.get("user_api") == "blas")
    return (f"Python {platform.python_version()}, numpy {np.__version__}, scipy "
            f"{scipy.__version__}, GPy {GPy.__version__}, paramz {paramz.__version__}, "
            f"BLAS {blas}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3,
                        help="same-budget fits of each library, alternating (default 3)")
    parser.add_argument("--max-iter", type=int, default=100,
                        help="L-BFGS iterations per round of ours (budget: 3 rounds; default 100)")
    parser.add_argument("--seeds", type=int, default=12,
                        help="fits of 07_01 for the reconstruction error's spread (default 12)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1], choices=[1, 2],
                        help="same-budget comparisons to run: 1 (one thread each) and/or 2 "
                             "(two each: needs two free cores, else GPy's BLAS threads fight "
                             "other jobs and its fits take minutes); default 1")
    parser.add_argument("--no-gesture", action="store_true",
                        help="skip the 720-frame gesture v2 fit")
    parser.add_argument("--plot", help="also write the 07_01 latent trajectory picture here")
    args = parser.parse_args()
    if args.repeats < 1 or args.max_iter < 1 or args.seeds < 1:
        parser.error("--repeats, --max-iter and --seeds must be at least 1")
    try:
        import GPy  # noqa: F401
    except ImportError:
        parser.exit(2, "bench_gpdm.py compares against GPy, which is not installed: "
                       "pip install -e '.[bench]'\n")

    print(versions())
    print(f"{os.cpu_count()} cores; load average (1 / 5 / 15 min) {load()}")
    import gpdmgraph.gp.calls  # noqa: F401  (numba: compiled or loaded now, not while timed)
    import gpdmgraph.gp.contract  # noqa: F401
    import gpdmgraph.gp.fastexp  # noqa: F401

    spec, seqs = walking_poses(("07_01", "07_02"))
    Y = np.vstack(seqs)
    mean, scale = GPDM._standardisation(Y)  # exactly the poses our fit sees
    Ys = (Y - mean) / scale
    print(f"poses: CMU 07_01 + 07_02 at 60 Hz, N = {len(Y)}, D = {Y.shape[1]}, d = 3")
    walls = {t: same_budget(spec, seqs, Ys, args.max_iter, args.repeats, t) for t in args.threads}
    if len(walls) == 2:  # GPy's faster setting on two cores, whichever it is
        gpy = min(min(walls[1]["GPy GPLVM"]), min(walls[2]["GPy GPLVM"]))
        print(f"  ours with 2 threads against GPy's faster setting ({gpy:.2f} s min wall): "
              f"{gpy / min(walls[2]['ours']):.2f}x (stall rule on), "
              f"{gpy / min(walls[2]['ours, stall rule off']):.2f}x (off)")
    spread_07_01(args.max_iter, args.seeds)
    own_convergence(spec, seqs, Ys)

    print("\nobjective + gradients, one evaluation (min of 300, one BLAS thread)")
    _, more = walking_poses(("07_01", "07_02", "07_05"))
    pool = np.vstack(more)
    for n in (60, 120, 240, 323, 480):
        part = seqs if n == len(Y) else [pool[:n]]
        wall, cpu = evaluation_ms(part)
        print(f"  N = {n}: {wall:.2f} ms wall, {cpu:.2f} ms CPU")
    with ThreadPoolExecutor(max_workers=1) as executor:
        wall, cpu = evaluation_ms(seqs, executor=executor)
    print(f"  N = {len(Y)}, the two terms side by side (two threads): {wall:.2f} ms wall, "
          f"{cpu:.2f} ms CPU (both threads)")

    if not args.no_gesture:
        gesture_fit()
    if args.plot:
        plot_latent(args.plot)
    print(f"\nload average at the end (1 / 5 / 15 min): {load()}")


if __name__ == "__main__":
    main()

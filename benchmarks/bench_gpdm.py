"""GPDM speed: one fit on CMU 07_01 + 07_02 at 60 Hz against GPy's GPLVM, in one run.

Prints: our fit time and iterations, GPy's GPLVM fit time on the same poses with the same latent
dimension and iteration budget, their ratio; the time of one objective evaluation (value and all
gradients) for N = 60, 120, 240, 480; prediction time for 1000 latent points. ``--plot PNG``
also draws the learned 07_01 latent trajectory (docs/gpdm_walk_latent.png).

    python benchmarks/bench_gpdm.py [--plot docs/gpdm_walk_latent.png]

GPy is imported here only (``pip install GPy``, the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.gp import GPDM, objective
from gpdmgraph.gp.gpdm import LOG_ALPHA_INIT, LOG_BETA_INIT, _dynamics_indices, _whitened_pca
from gpdmgraph.motion.features import FeatureSpec


def walking_poses(names: tuple[str, ...]) -> tuple[FeatureSpec, list, list[np.ndarray]]:
    motions = [datasets.load(name, fps=60) for name in names]
    spec = FeatureSpec.fit(motions)
    return spec, motions, [spec.encode(m) for m in motions]


def per_evaluation_ms(Y: np.ndarray, repeats: int = 20) -> float:
    """Milliseconds for one objective value with every gradient, at N = len(Y)."""
    Ys = (Y - Y.mean(0)) / (Y.std(0) + 1e-12)
    X = _whitened_pca(Ys, 3)
    pairs = _dynamics_indices([len(Y)])
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        objective.negative_log_posterior(X, Ys, LOG_BETA_INIT, LOG_ALPHA_INIT, pairs)
        start = time.perf_counter()
        for _ in range(repeats):
            objective.negative_log_posterior(X, Ys, LOG_BETA_INIT, LOG_ALPHA_INIT, pairs)
    return (time.perf_counter() - start) / repeats * 1e3


def plot_latent(path: str) -> None:
    """The 07_01 latent trajectory (circles) and the mean prediction from z1 (crosses)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, _, (X,) = walking_poses(("07_01",))
    model = GPDM(seed=0).fit(X)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", help="also write the 07_01 latent trajectory picture here")
    args = parser.parse_args()

    _, _, seqs = walking_poses(("07_01", "07_02"))
    Y = np.vstack(seqs)
    model = GPDM(seed=0).fit(seqs)
    ours = model.fit_seconds_
    print(f"GPDM fit, 07_01 + 07_02 at 60 Hz: N = {len(Y)}, D = {Y.shape[1]}, "
          f"{model.n_iter_} iterations, {ours:.2f} s, objective {model.objective_:.1f}")

    import GPy

    Ys = (Y - Y.mean(0)) / (Y.std(0) + 1e-12)
    gplvm = GPy.models.GPLVM(Ys, 3)
    start = time.perf_counter()
    gplvm.optimize(max_iters=model.n_iter_)
    theirs = time.perf_counter() - start
    print(f"GPy {GPy.__version__} GPLVM fit, same poses (standardised), d = 3, "
          f"max_iters = {model.n_iter_}: {theirs:.2f} s")
    print(f"speed ratio GPy GPLVM / our GPDM: {theirs / ours:.2f}x")

    _, _, more = walking_poses(("07_01", "07_02", "07_05"))
    pool = np.vstack(more)
    for n in (60, 120, 240, 480):
        print(f"objective + gradients, N = {n}: {per_evaluation_ms(pool[:n]):.2f} ms")

    rng = np.random.default_rng(0)
    Z = model.Z_[rng.integers(0, len(model.Z_), 1000)] + 0.01 * rng.standard_normal((1000, 3))
    for name in ("predict_next", "predict_pose"):
        f = getattr(model, name)
        f(Z)
        start = time.perf_counter()
        for _ in range(50):
            f(Z)
        print(f"{name}, P = 1000, N = {len(Y)}: {(time.perf_counter() - start) / 50 * 1e3:.2f} ms")
    if args.plot:
        plot_latent(args.plot)


if __name__ == "__main__":
    main()

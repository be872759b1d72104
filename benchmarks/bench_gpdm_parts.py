"""One GPDM objective + gradients evaluation split by part, and the exp it uses against numpy's.

At bench_gpdm.py's point (CMU 07_01 + 07_02 at 60 Hz, N = 323, the fit's initial latent points
and hyperparameters, one BLAS thread), each term's steps are timed one by one, as the
objective makes them (``gp.objective.gaussian_term`` and the kernels' compiled passes):
setup, the RBF exponents, their exp, the covariance's triangle, the inverse factor and
L^-1 Y, log-determinant and quadratic form, L^-T / lauum / syrk (dL/dK), the triangle's
gradients. Printed: min, 10th percentile and median over the evaluations, each part's share
of the sum of minima, the whole evaluation timed alone, the rate of the LAPACK/BLAS parts in
GFLOP/s, and one evaluation with numpy's exp against ``gp.fastexp`` (taking turns, the same
result to the bit asserted).

    python benchmarks/bench_gpdm_parts.py [--repeats 500]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
from threadpoolctl import threadpool_limits

from gpdmgraph import datasets
from gpdmgraph.gp import GPDM, contract, fastexp, kernels, linalg, objective
from gpdmgraph.gp.gpdm import LOG_ALPHA_INIT, LOG_BETA_INIT, _dynamics_indices, _whitened_pca
from gpdmgraph.motion.features import FeatureSpec


def _poses() -> tuple[np.ndarray, np.ndarray, tuple]:
    """Standardised poses, the whitened PCA start and the dynamics pairs of 07_01 + 07_02."""
    motions = [datasets.load(name, fps=60) for name in ("07_01", "07_02")]
    spec = FeatureSpec.fit(motions)
    seqs = [spec.encode(m) for m in motions]
    Y = np.vstack(seqs)
    mean, scale = GPDM._standardisation(Y)
    Ys = (Y - mean) / scale
    return Ys, _whitened_pca(Ys, 3), _dynamics_indices([len(s) for s in seqs])


def _term(name: str, X, Y, gamma, scale, linear, noise, buffers, times: dict) -> None:
    """One Gaussian term (a kernel covariance against Y), its parts timed into ``times``."""
    def mark(part: str, since: float) -> float:
        now = time.perf_counter()
        times.setdefault(f"{name}: {part}", []).append(now - since)
        return now

    t = time.perf_counter()
    n, dim = Y.shape
    XT = np.ascontiguousarray(X.T)
    x2 = np.einsum("ij,ij->i", X, X)
    E = buffers.get("E", (contract.packed_size(n),))
    t = mark("setup", t)
    contract.packed_exponent(XT, x2, float(gamma), float(np.log(scale)), kernels.EXP_FLOOR, E)
    t = mark("exponents", t)
    fastexp.exp_inplace(E)
    t = mark("exp", t)
    K = buffers.get("K", (n, n))
    contract.fill_upper(E, XT, float(linear), float(noise + kernels.JITTER), K)
    t = mark("covariance triangle", t)
    F, A = K.T, buffers.get("A", (n, dim), order="F")
    np.copyto(A, Y)
    linalg.inverse_factor_times_inplace(F, A)
    t = mark("inverse factor + L^-1 Y (LAPACK/BLAS)", t)
    float(-2.0 * np.sum(np.log(np.diagonal(F))))
    float(np.vdot(A.T, A.T))
    t = mark("log-determinant, quadratic form", t)
    linalg.inverse_and_update_inplace(F, A, -1.0, float(dim))
    t = mark("L^-T, lauum, syrk (LAPACK/BLAS)", t)
    K.reshape(-1)[::n + 1] *= 0.5
    contract.triangle_gradients(K, E, XT, x2, float(gamma), float(linear), np.empty_like(XT))
    mark("triangle gradients", t)


def _flops(n: int, k: int) -> float:
    """Multiply-adds x 2 of the LAPACK/BLAS parts of one term: inverse factor (n^3 / 3 for
    the factor and as much for its inverse), L^-1 Y and L^-T B (n^2 k each), lauum (n^3 / 3),
    syrk (n^2 k)."""
    return 2.0 * (2 * n ** 3 / 6 + n ** 3 / 6) + 3.0 * n * n * k


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=500, help="evaluations (default 500)")
    args = parser.parse_args()
    Ys, X, pairs = _poses()
    a1, a2, a3, a4 = np.exp(LOG_ALPHA_INIT)
    b1, b2 = np.exp(LOG_BETA_INIT)
    buffers = linalg.Buffers()
    times: dict[str, list[float]] = {}
    print(f"N = {len(Ys)}, D = {Ys.shape[1]}, d = 3; fastexp exact here: {fastexp.EXACT}")
    gc.collect()
    with threadpool_limits(limits=1, user_api="blas"):
        for _ in range(args.repeats + 1):
            _term("mapping", X, Ys, b1, 1.0, 0.0, 1.0 / b2, buffers.child("m"), times)
            _term("dynamics", X[pairs[0]], X[pairs[1]], a2, a1, a3, 1.0 / a4,
                  buffers.child("d"), times)
            start = time.perf_counter()
            objective.negative_log_posterior(X, Ys, LOG_BETA_INIT, LOG_ALPHA_INIT, pairs,
                                             buffers=buffers.child("whole"))
            times.setdefault("whole evaluation", []).append(time.perf_counter() - start)
    mins = {k: min(v[1:]) * 1e3 for k, v in times.items()}
    total = sum(v for k, v in mins.items() if k != "whole evaluation")
    print(f"{'part':52s} {'min ms':>8s} {'p10':>8s} {'median':>8s} {'share':>6s}")
    for key, values in times.items():
        ms = np.array(values[1:]) * 1e3
        share = "" if key == "whole evaluation" else f"{100 * mins[key] / total:5.1f}%"
        print(f"{key:52s} {ms.min():8.3f} {np.percentile(ms, 10):8.3f} {np.median(ms):8.3f} "
              f"{share:>6s}")
    print(f"{'sum of the parts':52s} {total:8.3f}")
    lapack = sum(v for k, v in mins.items() if "LAPACK" in k)
    flops = _flops(len(Ys), Ys.shape[1]) + _flops(len(pairs[0]), 3)
    print(f"LAPACK/BLAS parts: {lapack:.3f} ms, {100 * lapack / total:.0f} % of the sum, "
          f"{flops / lapack / 1e6:.1f} GFLOP/s")

    fast = kernels._exp_inplace
    variants = {"numpy's exp": lambda x: np.exp(x, out=x), "gp.fastexp": fast}
    walls: dict[str, list[float]] = {name: [] for name in variants}
    results = {}
    each = {name: linalg.Buffers() for name in variants}
    with threadpool_limits(limits=1, user_api="blas"):
        for r in range(args.repeats):
            order = list(variants.items())
            for name, exp in order if r % 2 else order[::-1]:
                kernels._exp_inplace = exp
                start = time.perf_counter()
                results[name] = objective.negative_log_posterior(
                    X, Ys, LOG_BETA_INIT, LOG_ALPHA_INIT, pairs, buffers=each[name])
                walls[name].append(time.perf_counter() - start)
    kernels._exp_inplace = fast
    (f1, *g1), (f2, *g2) = results.values()
    assert f1 == f2 and all(np.array_equal(a, b) for a, b in zip(g1, g2, strict=True))
    for name, w in walls.items():
        w = np.array(w[1:]) * 1e3
        print(f"one evaluation, {name:12s}: min {w.min():.3f} ms, median {np.median(w):.3f} ms")
    print("(the same value and gradients to the bit)")


if __name__ == "__main__":
    main()

"""Could a small pose residual off the learned manifold fit gesture v2's spin? A cheap check.

On an experiment's saved cells (``gpdmgraph experiment tracking --out RESULTS``), per test frame:

1. **reach**: the decodable pose nearest the truth (15 pelvis-relative markers, mm; the decoded
   poses are each space's mean pose at its training latent points), then that pose plus the best
   residual in the first K principal directions of the training poses (joint angles, root tilt
   and pelvis height, in the Eq. 8 metric; the coefficients fitted to the true markers by
   Gauss-Newton): how near the truth can near + residual come, for K = ``--ks``.
2. **heading**: at the true ground position and headings on a grid around the true one, the
   likelihood (the filter's own, on that frame) of the nearest decodable pose alone, of it plus
   the oracle residual of (1), and of the best of ``--draws`` residuals drawn from the residual's
   prior (what a filter's particles would try, scored by the likelihood, not by the truth). Per
   frame: the heading offset (rad) the best-scoring pose sits at, and the log-likelihood at the
   true heading minus the best at least ``--far`` rad away (> 0: the likelihood prefers the true
   heading), and how far (mm, pelvis-relative) the pose scoring best at the true root is from
   the truth, against the nearest of the candidates: whether the likelihood picks the right
   residual among those drawn. The truth is the reference.

    python benchmarks/gesture_residual.py RESULTS [--protocol gesture] [--cells 0 1 2]
        [--ks 0 2 4 8 16] [--frames 20 50] [--every 2] [--draws 300] [--prior-std 1.0]

A few seconds per cell and K.

Measured on the Table 3 run of cea79db (gesture cells 0-3; the reach came out the same to 0.1 mm
in each: the decoded poses at the training points are the training poses, alike in every cell).
Spin frames 20-50, median mm: K = 0 85, 2 70, 4 58, 8 45, 16 14 (whole test 40, 35, 30, 23, 8).
At the true root the nearest decodable pose alone already scores best within 0.5 rad of the true
heading in 75 % of the spin's frames; with the oracle residual 56-69 % (K = 2, 4), 94 % (8),
every frame (16). But among 300 drawn residuals (std 1 training deviation) the one the
likelihood picks is 78-97 mm from the truth (median; K = 2-16), no nearer than the nearest
decodable pose alone (80 mm), while the nearest draw is 58-70 mm: the silhouette does not tell
the right residual from the wrong ones, and the true heading wins in 62-81 % of frames. A filter
with such a residual per particle (AR(1), branch ``pose-residual-tries``, ``--filter
residual_dims=8``, not on main) did not keep the heading through the spin (largest heading error
in frames 20-50 still 2.7-3.1 rad). Paired (``benchmarks/retrack.py RESULTS PROTOCOL graph
--seeds 0 ... 9 --repeats 2 --filter residual_dims=8`` against the same without; on, minus off):
gesture 201.2 -> 184.9 mm, -16.3 [-48.0, +14.7], 11/20 better, failed 20 -> 20; walking 28.1 ->
36.6, +8.5 [+7.0, +9.9], 0/20 (the root's error 18.5 -> 27.1, the pose's 21.9 -> 21.7; likely
the pelvis height in the basis, freedom in height becoming freedom in depth, not tested);
jogging 56.2 -> 61.8, +5.6 [-0.1, +11.4], 7/20, failed 2 -> 9.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from gesture_diagnostics import open_cell, true_root_path

from gpdmgraph.motion.distance import joint_weights
from gpdmgraph.motion.features import ROOT_TERMS
from gpdmgraph.track.filter import ParticleFilter, true_poses
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.likelihood import log_likelihood

HEADINGS = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
HEADINGS = (HEADINGS + np.pi) % (2 * np.pi) - np.pi
"""Heading offsets (rad) of the grid around the true heading (the first is 0)."""


HEIGHT_MM_PER_RAD = 100.0
"""mm of pelvis height that weigh as much as one radian of root tilt in the basis's metric."""


def column_weights(spec) -> np.ndarray:
    """(D,) the metric of the principal directions: sqrt of each rotation's Eq. 8 weight per
    rotation-vector component and tilt angle, 1 / ``HEIGHT_MM_PER_RAD`` for the pelvis height,
    0 for the velocity terms (a residual never changes how the root moves)."""
    w_joint = np.sqrt(joint_weights(spec))
    position = {int(j): i + 1 for i, j in enumerate(spec.moving_joints)}
    root = spec.dim - len(ROOT_TERMS)
    w = np.zeros(spec.dim)
    w[:root] = w_joint[[position[int(j)] for j in np.nonzero(spec.keep)[0] + 1]]
    w[root] = w_joint[0] / HEIGHT_MM_PER_RAD
    w[root + 1:root + 3] = w_joint[0]
    return w


def residual_basis(model, k: int) -> np.ndarray:
    """(k, D) the first k principal directions of the model's training poses in the metric of
    :func:`column_weights`, each as a pose-vector step of one training standard deviation."""
    poses = np.asarray(model.training_poses(), dtype=float)
    w = column_weights(model.spec)
    used = w > 0
    x = (poses[:, used] - poses[:, used].mean(axis=0)) * w[used]
    _, sv, vt = np.linalg.svd(x, full_matrices=False)
    basis = np.zeros((min(k, len(sv)), poses.shape[1]))
    basis[:, used] = vt[:k] * (sv[:k, None] / np.sqrt(len(poses))) / w[used]
    return basis


def relative(spec, poses: np.ndarray) -> np.ndarray:
    """(P, 15, 3) markers of poses at the origin, heading 0, minus the pelvis."""
    m = spec.markers(poses, np.zeros((len(poses), 2)), np.zeros(len(poses)))
    return m - m[:, :1]


def marker_mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a - b, axis=-1).mean(axis=-1)


def decodable(dynamics) -> np.ndarray:
    """(N, D) each space's mean pose at its training latent points."""
    space = np.concatenate([np.full(len(g.Z_), k) for k, g in enumerate(dynamics.gpdms)])
    return dynamics.decode(space, np.vstack([g.Z_ for g in dynamics.gpdms]))


def fit_residual(spec, start: np.ndarray, target: np.ndarray, basis: np.ndarray,
                 steps: int = 8, damping: float = 1e-3) -> np.ndarray:
    """(T, K) coefficients c such that start + c @ basis has pelvis-relative markers nearest
    ``target`` (T, 15, 3): damped Gauss-Newton with a finite-difference Jacobian, all frames
    at once."""
    T, K = len(start), len(basis)
    c = np.zeros((T, K))
    if K == 0:
        return c
    eps = 1e-3
    for _ in range(steps):
        base = start + c @ basis
        probes = np.concatenate([base[:, None], base[:, None] + eps * basis[None]], axis=1)
        m = relative(spec, probes.reshape(T * (K + 1), -1)).reshape(T, K + 1, -1)
        r = (m[:, 0] - target.reshape(T, -1))
        J = (m[:, 1:] - m[:, :1]) / eps                                  # (T, K, 45)
        A = J @ J.transpose(0, 2, 1) + damping * np.eye(K)
        c = c - np.linalg.solve(A, (J @ r[..., None]))[..., 0]
    return c


def reach(spec, truth: np.ndarray, near: np.ndarray, basis: np.ndarray, ks: list[int]):
    """{K: (T,) mm of near + best residual in the first K directions}."""
    target = relative(spec, truth)
    out = {}
    for k in ks:
        c = fit_residual(spec, near, target, basis[:k])
        out[k] = marker_mm(relative(spec, near + c @ basis[:k]), target)
    return out


def heading_scores(pf: ParticleFilter, bundle: CaptureBundle, t: int, poses: np.ndarray,
                   ground: np.ndarray, heading: float) -> np.ndarray:
    """(len(poses), len(HEADINGS)) log-likelihoods of poses at the true ground, turned."""
    n, h = len(poses), len(HEADINGS)
    m = pf.spec.markers(np.repeat(poses, h, 0), np.repeat(ground[None], n * h, 0),
                        np.tile(heading + HEADINGS, n))
    return log_likelihood(m, bundle.observation(t), bundle.camera, pf.body,
                          pf.settings.likelihood).reshape(n, h)


def summarise(ll: np.ndarray, far: float) -> tuple[float, float]:
    """Offset (rad) of the best heading, and ll at the true heading minus the best far one, for
    scores (n, H) maximised over the n poses first."""
    best = ll.max(axis=0)
    far_mask = np.abs(HEADINGS) >= far
    return float(HEADINGS[int(np.argmax(best))]), float(best[0] - best[far_mask].max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--protocol", default="gesture")
    parser.add_argument("--method", default="graph", choices=("graph", "gpdm"))
    parser.add_argument("--cells", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--ks", type=int, nargs="+", default=[0, 2, 4, 8, 16])
    parser.add_argument("--frames", type=int, nargs=2, default=(20, 50))
    parser.add_argument("--every", type=int, default=2)
    parser.add_argument("--draws", type=int, default=300)
    parser.add_argument("--prior-std", type=float, default=1.0,
                        help="std of the drawn coefficients, in training standard deviations")
    parser.add_argument("--far", type=float, default=0.5)
    parser.add_argument("--heading-ks", type=int, nargs="+", default=[4, 8])
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    for cell in args.cells:
        dynamics, path = open_cell(args.results, args.protocol, args.method, cell)
        spec = dynamics.spec
        basis = residual_basis(dynamics, max(args.ks + args.heading_ks))
        dec = decodable(dynamics)
        with CaptureBundle.open(path) as bundle:
            truth = true_poses(bundle.truth, spec)
            mm = np.stack([marker_mm(relative(spec, dec), m) for m in relative(spec, truth)])
            near = dec[mm.argmin(axis=1)]
            r = reach(spec, truth, near, basis, args.ks)
            lo, hi = args.frames
            spin = slice(lo, hi + 1)
            print(f"{args.protocol} cell {cell}: pelvis-relative mm of the nearest decodable "
                  "pose plus the best residual in K directions, mean / median / max over "
                  f"frames {lo}-{hi} | over the whole test")
            for k in args.ks:
                e = r[k]
                print(f"  K={k:2d}  {e[spin].mean():6.1f} {np.median(e[spin]):6.1f} "
                      f"{e[spin].max():6.1f} | {e.mean():6.1f} {np.median(e):6.1f} "
                      f"{e.max():6.1f}")
            with ParticleFilter(dynamics, bundle, bundle.camera,
                                settings=FilterSettings(particles=1000),
                                rng=np.random.default_rng(cell)) as pf:
                pf.init()
                ground, head = true_root_path(pf)
                height = spec.dim - 6
                lift = np.zeros(spec.dim)
                lift[height] = pf.height_offset
                cols = ["truth", "near"] + [f"oracle{k}" for k in args.heading_ks] \
                    + [f"draw{k}" for k in args.heading_ks]
                print(f"  frames {lo}-{hi}: best heading offset (rad) / ll at true heading "
                      f"minus best >= {args.far} rad away / mm (pelvis-relative) of the pose "
                      "scoring best at the true root, for " + ", ".join(cols))
                rows = []
                for t in range(lo, hi + 1, args.every):
                    target = relative(spec, truth[t:t + 1])
                    cand = [truth[t:t + 1] + lift, near[t:t + 1] + lift]
                    for k in args.heading_ks:
                        c = fit_residual(spec, near[t:t + 1], target, basis[:k])
                        cand.append(near[t:t + 1] + c @ basis[:k] + lift)
                    for k in args.heading_ks:
                        c = rng.normal(0.0, args.prior_std, (args.draws, k))
                        cand.append(near[t:t + 1] + c @ basis[:k] + lift)
                    row = []
                    for p in cand:
                        ll = heading_scores(pf, bundle, t, p, ground[t], head[t])
                        errs = marker_mm(relative(spec, p - lift), target)
                        err, nearest = float(errs[int(np.argmax(ll[:, 0]))]), float(errs.min())
                        row.append((*summarise(ll, args.far), err, nearest))
                    rows.append(row)
                    print(f"  {t:3d} " + "  ".join(f"{o:+5.2f} {g:+6.2f} {e:3.0f}"
                                                   for o, g, e, _ in row))
                rows = np.array(rows)
                ok = (np.abs(rows[:, :, 0]) < args.far).mean(axis=0)
                margin, err, near_mm = np.median(rows[:, :, 1:], axis=0).T
                print(f"  share of frames whose best heading is within {args.far} rad / "
                      "median margin / median mm of the pose the likelihood picks / of the "
                      "nearest candidate: " + ", ".join(
                          f"{c} {v:.2f} / {g:+.2f} / {e:.0f} / {n:.0f}"
                          for c, v, g, e, n in zip(cols, ok, margin, err, near_mm, strict=True)))


if __name__ == "__main__":
    main()

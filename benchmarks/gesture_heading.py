"""Does the model under-predict gesture v2's spin? Heading rates and heading errors per frame.

On an experiment's saved cells (``gpdmgraph experiment tracking --out RESULTS``; same models,
renders and filter seeds as ``benchmarks/retrack.py``), per test frame:

* the truth's heading rate (rad/s, the pose vector's last velocity term);
* the decoded heading rate of the ``--nearest`` training poses nearest the true pose (15
  pelvis-relative markers, mm): what the model would say at the right pose;
* the particles' decoded heading rate after the likelihood: weighted mean and the largest
  |rate| of any particle; and the share of particles whose rate is at least half the truth's
  (same sign);
* the heading error (rad, wrapped) of the weighted circular mean heading and of the best particle;
* the share of particles within ``--near-rad`` of the true heading, and the log weight of the best
  of them minus the best particle's (0: the likelihood prefers a particle at the right heading;
  well below 0: it prefers a wrong heading for the poses the model decodes).

Then a summary over the frames where |true rate| > ``--fast`` rad/s (gesture v2: the spin at
frames 20-50 and the turn at 125-150): how much of the turn's rate the model decodes near the
truth and how much the particles have, and the heading error at the end of ``--spin``.

    python benchmarks/gesture_heading.py RESULTS [--protocol gesture] [--method graph]
        [--cells 0 1 2] [--every 2] [--spin 20 50] [--filter KEY=VALUE ...]

Each cell takes a few seconds (one filter run).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from gesture_diagnostics import open_cell, true_root_path, wrap
from retrack import overrides

from gpdmgraph.track.filter import ParticleFilter, true_poses
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.bundle import CaptureBundle


class RateFilter(ParticleFilter):
    """The filter, recording per frame the particles' decoded heading rates and headings."""

    def _likelihood(self) -> None:
        super()._likelihood()
        st, w = self._state, self._pending["weights"]
        self.rates = getattr(self, "rates", [])
        rate, head = st["poses"][:, -1], st["heading"]
        self.rates.append((rate.copy(), head.copy(), w.copy()))


def relative_markers(spec, poses: np.ndarray) -> np.ndarray:
    m = spec.markers(poses, np.zeros((len(poses), 2)), np.zeros(len(poses)))
    return m - m[:, :1]


def cell_rows(results: Path, protocol: str, method: str, cell: int, settings: FilterSettings,
              nearest: int, near_rad: float) -> dict[str, np.ndarray]:
    dynamics, path = open_cell(results, protocol, method, cell)
    with CaptureBundle.open(path) as bundle:
        truth = true_poses(bundle.truth, dynamics.spec)
        with RateFilter(dynamics, bundle, bundle.camera, settings=settings,
                        rng=np.random.default_rng(cell)) as pf:
            pf.run()
            _, true_heading = true_root_path(pf)
            recorded = pf.rates
    spec, train = dynamics.spec, dynamics.training_poses()
    mm = np.linalg.norm(relative_markers(spec, truth)[:, None]
                        - relative_markers(spec, train)[None], axis=-1).mean(-1)
    near = np.argsort(mm, axis=1)[:, :nearest]
    out = {"true": truth[:, -1], "near": train[near, -1].mean(axis=1),
           "near_max": np.abs(train[near, -1]).max(axis=1),
           "train_max": np.full(len(truth), np.abs(train[:, -1]).max())}
    mean, top, share, err_mean, err_best, close, gap = [], [], [], [], [], [], []
    for t, (rate, head, w) in enumerate(recorded):
        mean.append(float(w @ rate))
        top.append(float(rate[np.argmax(np.abs(rate))]))
        r = truth[t, -1]
        share.append(float(np.mean(rate * np.sign(r) >= 0.5 * abs(r))) if abs(r) > 0.5 else np.nan)
        circ = np.angle(w @ np.exp(1j * head))
        err_mean.append(float(wrap(circ - true_heading[t])))
        err_best.append(float(wrap(head[np.argmax(w)] - true_heading[t])))
        near_true = np.abs(wrap(head - true_heading[t])) < near_rad
        close.append(float(near_true.mean()))
        gap.append(float(np.log(w[near_true].max() / w.max())) if near_true.any() else -np.inf)
    out.update(particles=np.array(mean), particles_top=np.array(top), share=np.array(share),
               err_mean=np.array(err_mean), err_best=np.array(err_best), close=np.array(close),
               gap=np.array(gap))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("results", type=Path, help="a `gpdmgraph experiment tracking` folder")
    parser.add_argument("--protocol", default="gesture")
    parser.add_argument("--method", default="graph", choices=("graph", "gpdm", "switching"))
    parser.add_argument("--cells", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--every", type=int, default=2, help="print every N-th frame")
    parser.add_argument("--nearest", type=int, default=5, help="training poses per frame")
    parser.add_argument("--near-rad", type=float, default=0.2,
                        help="rad: a particle this close to the true heading counts as right")
    parser.add_argument("--fast", type=float, default=4.0, help="rad/s: a frame of the spin")
    parser.add_argument("--frames", type=int, nargs=2, default=(0, 80), metavar=("FROM", "TO"),
                        help="frames to print")
    parser.add_argument("--spin", type=int, nargs=2, default=(20, 50), metavar=("FROM", "TO"),
                        help="frames of the spin whose heading error is summed up")
    parser.add_argument("--filter", dest="changes", nargs="*", default=[], metavar="KEY=VALUE",
                        help="numeric FilterSettings fields to replace")
    args = parser.parse_args()
    settings = replace(FilterSettings(particles=1000),
                       **overrides(args.changes, FilterSettings, "--filter"))
    summary = []
    for cell in args.cells:
        r = cell_rows(args.results, args.protocol, args.method, cell, settings, args.nearest,
                      args.near_rad)
        print(f"{args.protocol} {args.method} cell {cell}: heading rate (rad/s) true / nearest "
              f"{args.nearest} training poses (mean, largest |.|) / particles (weighted mean, "
              "largest |.|) / share of particles with >= half the true rate; heading error "
              "(rad) of the circular mean and of the best particle; share of particles within "
              f"{args.near_rad} rad of the true heading, best log weight among them minus the "
              "best's")
        lo, hi = args.frames
        for t in range(lo, min(hi, len(r["true"])), args.every):
            print(f"  {t:3d}  {r['true'][t]:+6.2f}  {r['near'][t]:+6.2f} {r['near_max'][t]:5.2f}"
                  f"  {r['particles'][t]:+6.2f} {r['particles_top'][t]:+6.2f}  "
                  f"{r['share'][t]:5.2f}   {r['err_mean'][t]:+5.2f} {r['err_best'][t]:+5.2f}   "
                  f"{r['close'][t]:5.3f} {r['gap'][t]:+7.2f}")
        fast = np.abs(r["true"]) > args.fast
        sign = np.sign(r["true"][fast])
        spin = slice(args.spin[0], args.spin[1] + 1)
        summary.append(
            f"  cell {cell}: {int(fast.sum())} frames; |true rate| median "
            f"{np.median(np.abs(r['true'][fast])):.2f}, largest training |rate| "
            f"{r['train_max'][0]:.2f}; nearest training poses' rate along the truth's sign "
            f"median {np.median(sign * r['near'][fast]):+.2f}; particles' weighted mean "
            f"{np.median(sign * r['particles'][fast]):+.2f}; share >= half "
            f"{np.nanmedian(r['share'][fast]):.3f}; |heading error| of the mean at frame "
            f"{args.spin[1]} {abs(r['err_mean'][args.spin[1]]):.2f} rad, largest in frames "
            f"{args.spin[0]}-{args.spin[1]} {np.abs(r['err_mean'][spin]).max():.2f}; share near "
            "the true heading "
            f"median {np.median(r['close'][fast]):.3f}, their best log weight minus the best's "
            f"median {np.median(r['gap'][fast]):+.2f}")
    print(f"frames with |true heading rate| > {args.fast} rad/s:")
    print("\n".join(summary))


if __name__ == "__main__":
    main()

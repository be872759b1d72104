"""Where the filter's weight sits, space by space, with and without mixture resampling (#12).

    python benchmarks/mixture_shares.py RESULTS [--protocol jogging] [--method graph]
        [--cells 0 1 ...] [--frames 55 69] [--step 1] [--filter KEY=VALUE ...] [--saved]

``RESULTS`` is a ``gpdmgraph experiment tracking --out RESULTS`` folder. Each cell's render is
tracked with its saved model and filter seed (the experiment's own run; ``--saved`` reads the
saved run instead of tracking), the filter settings changed by ``--filter`` (e.g.
``mixture_resampling=1 mixture_floor=0.05``). Printed, as the mean over cells, for the frames
of ``--frames`` (inclusive, 0-based; a row is the mean of ``--step`` frames): the weight share
(after the likelihood) of each training take's spaces (when the protocol trains on more than
one), the particles' head share of them, the weight and head share in the space of the
truth's nearest training pose (Eq. 8; Fig. 7's dots), the effective number of spaces by
weight and by head count (1 / sum of squared shares), and the error; when tracking, also each
take's evidence: the log of its particles' mean likelihood (as if its particles were weighted
alike), less the best take's (0 = the best). Then per cell: the take shares and the truth's
space's weight over those frames and the whole run, the errors, the effective spaces.

Measured on 2026-12-21 (/work/t2/results, jogging graph, 10 cells, frames 55-69, the first
flight): at the defaults (``--saved``) 99.3-99.7 % of the weight is in jog_014 at frames 55-59
and none in jog_015 in any frame; 67.1 mm (one GPDM 51.8, switching 62.2). With the counts kept
(``--filter mixture_resampling=1``) the heads stay 38 / 30 / 32 % over the takes but the
weight does not move (015 0.000-0.003), 65.1 mm: each take's evidence puts 015 best or within
0.2 log units at frames 58-63 and 014 1-2 units behind, too little a frame to undo the product
of the frames before. So the collapse is the likelihood's, not resampling's variance. With
``mixture_switch=0.05`` too, 015 takes 0.25-0.55 of the weight at frames 60-64 and frames
55-69 cost 57.9 mm, better than the defaults in 10 of 10 cells (whole runs 53.0 against 56.4).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from retrack import overrides  # noqa: E402

from gpdmgraph.datasets import protocol as get_protocol  # noqa: E402
from gpdmgraph.experiments.tracking import nearest_training_spaces  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.track.evaluate import marker_errors  # noqa: E402
from gpdmgraph.track.filter import ParticleFilter, true_poses  # noqa: E402
from gpdmgraph.track.settings import FilterSettings  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402


class LoggingFilter(ParticleFilter):
    """The filter, keeping each frame's log-likelihoods (P,) of its particles."""

    def _likelihood(self) -> None:
        super()._likelihood()
        self.log_l = getattr(self, "log_l", [])[: self.frame] + [self._frame_ll.copy()]


def take_evidence(d: dict, t: int, names: list[str]) -> np.ndarray:
    """Each take's log mean likelihood at frame t, less the best take's (nan without particles)."""
    out = np.full(len(names), np.nan)
    for i, n in enumerate(names):
        ll = d["log_l"][t][d["takes"][d["space"][t]] == n]
        if len(ll):
            out[i] = ll.max() + np.log(np.mean(np.exp(ll - ll.max())))
    return out - np.nanmax(out)


def effective(shares: np.ndarray) -> np.ndarray:
    """1 / sum of squared shares over the last axis (shares summing to 1)."""
    return 1.0 / np.sum(shares * shares, axis=-1)


def cell_arrays(cells: Path, protocol: str, method: str, seed: int,
                settings: FilterSettings | None) -> dict[str, np.ndarray]:
    """Per frame: weight and head shares (T, K) per space, error (T,), and each space's take."""
    kind = "gpdm" if method == "gpdm" else "graph"
    dynamics = dynamics_for(load_model(cells / f"{protocol}-{kind}-s{seed}.gpdmgraph.npz"),
                            method)
    if settings is None:
        run, log_l = np.load(cells / f"{protocol}-{method}-s{seed}.run.npz"), None
        space, weight = run["particles_space"], run["particles_weight"]
        estimate, truth = run["estimate_markers"], run["truth_markers"]
    else:
        with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
                LoggingFilter(dynamics, bundle, bundle.camera, settings=settings,
                              rng=np.random.default_rng(seed)) as pf:
            run = pf.run()
            log_l = np.stack(pf.log_l)
        space, weight = run["particles_space"], run["particles_weight"]
        estimate, truth = run["estimate_markers"], run["truth_markers"]
    k = dynamics.n_spaces
    space = space.astype(np.int64)
    rows = np.repeat(np.arange(len(space)), space.shape[1])
    w = np.zeros((len(space), k))
    np.add.at(w, (rows, space.ravel()), weight.astype(float).ravel())
    w /= w.sum(axis=1, keepdims=True)
    heads = np.zeros((len(space), k))
    np.add.at(heads, (rows, space.ravel()), 1.0)
    heads /= heads.sum(axis=1, keepdims=True)
    segments = getattr(dynamics, "segments", None)
    clips = get_protocol(protocol).train
    takes = ([clips[s.sequence].name for s in segments]
             if segments is not None and len(segments) == k else ["all"] * k)
    with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle:
        poses = true_poses(bundle.truth, dynamics.spec)
    return {"weight": w, "heads": heads, "space": space, "log_l": log_l,
            "error": marker_errors(estimate, truth), "takes": np.array(takes),
            "near": nearest_training_spaces(dynamics, poses)}


def by_take(shares: np.ndarray, takes: np.ndarray, names: list[str]) -> np.ndarray:
    """(T, K) space shares summed into (T, len(names)) take shares."""
    return np.stack([shares[:, takes == n].sum(axis=1) for n in names]
                    + [np.zeros(len(shares))], axis=1)[:, :len(names)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--protocol", default="jogging")
    parser.add_argument("--method", default="graph", choices=("graph", "switching", "gpdm"))
    parser.add_argument("--cells", type=int, nargs="*", default=list(range(10)))
    parser.add_argument("--frames", type=int, nargs=2, default=(55, 69), metavar=("A", "B"))
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="numeric FilterSettings fields to replace")
    parser.add_argument("--saved", action="store_true", help="read the experiment's runs")
    parser.add_argument("--step", type=int, default=1, help="frames per printed row (means)")

    args = parser.parse_args()
    cells = args.results / "cells"
    settings = (None if args.saved else FilterSettings(
        particles=1000, **overrides(args.filter_settings, FilterSettings, "--filter")))
    a, b = args.frames
    data = {s: cell_arrays(cells, args.protocol, args.method, s, settings) for s in args.cells}
    names = sorted({t for d in data.values() for t in d["takes"]})
    if len(names) == 1:
        names = []
    print(f"{args.protocol} {args.method} {args.filter_settings or 'saved settings'}: "
          f"weight share per take (heads share), frames {a}-{b}, mean over cells {args.cells}")
    print("frame  " + "".join(f"{n:>15s}  " for n in names)
          + "   truth's space  eff.spaces w / heads  error mm")
    if names and all(d["log_l"] is not None for d in data.values()):
        print("evidence per take (log mean likelihood less the best take's), mean over cells")
        for t in range(a, b + 1, args.step):
            ev = np.nanmean([take_evidence(d, u, names) for d in data.values()
                             for u in range(t, min(t + args.step, b + 1))], axis=0)
            print(f"{t:5d}  " + "".join(f"{x:15.1f}  " for x in ev))
    take_w = {s: by_take(d["weight"], d["takes"], names) for s, d in data.items()}
    take_h = {s: by_take(d["heads"], d["takes"], names) for s, d in data.items()}
    for t in range(a, b + 1, args.step):
        u = np.arange(t, min(t + args.step, b + 1))
        w = np.mean([take_w[s][u].mean(axis=0) for s in data], axis=0)
        h = np.mean([take_h[s][u].mean(axis=0) for s in data], axis=0)
        ew = np.mean([effective(d["weight"][u]).mean() for d in data.values()])
        eh = np.mean([effective(d["heads"][u]).mean() for d in data.values()])
        err = np.mean([d["error"][u].mean() for d in data.values()])
        tw = np.mean([d["weight"][u, d["near"][u]].mean() for d in data.values()])
        th = np.mean([d["heads"][u, d["near"][u]].mean() for d in data.values()])
        print(f"{t:5d}  " + "".join(f"{x:6.3f} ({y:5.3f})  " for x, y in zip(w, h, strict=True))
              + f"{tw:6.3f} ({th:5.3f})  {ew:6.2f} / {eh:5.2f}  {err:8.1f}")
    print("cell  " + "".join(f"{n:>8s}" for n in names) + f"  (weight share {a}-{b})"
          + f"  truth's space w {a}-{b} / whole  error {a}-{b}  whole run  eff.spaces w / heads")
    for s, d in data.items():
        w = take_w[s][a:b + 1].mean(axis=0)
        truth_w = d["weight"][np.arange(len(d["near"])), d["near"]]
        print(f"{s:4d}  " + "".join(f"{x:8.3f}" for x in w) + " " * 20
              + f"  {truth_w[a:b + 1].mean():9.3f} / {truth_w.mean():5.3f}"
              + f"  {d['error'][a:b + 1].mean():11.1f}  {d['error'].mean():9.1f}  "
              f"{effective(d['weight']).mean():6.2f} / {effective(d['heads']).mean():5.2f}")
    window = np.array([d["error"][a:b + 1].mean() for d in data.values()])
    whole = np.array([d["error"].mean() for d in data.values()])
    print(f"mean over cells: frames {a}-{b} {window.mean():.1f} mm, whole run {whole.mean():.1f}")


if __name__ == "__main__":
    main()

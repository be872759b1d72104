"""Re-track an experiment's cells with changed transition settings, paired with the same cells.

Run: ``python benchmarks/retrack.py RESULTS PROTOCOL METHOD --seeds 0 1 2 ... [--repeats R]
[--set KEY=VALUE ...] [--filter KEY=VALUE ...] [--out FILE.json] [--against OTHER.json]``, with
``RESULTS`` the folder of a ``gpdmgraph experiment tracking --out RESULTS`` run. Each cell's render
is tracked with that cell's saved model (its ``TransitionSettings`` fields replaced by ``--set``,
e.g. ``--set jump_rate=0``), the filter the experiment recorded for the cell (particles,
mixture and likelihood temperature; a results folder written before 5e6cc62 records the
untempered filter, so its cells re-track to the bit without ``--filter``; numeric fields
replaced by ``--filter``, e.g. ``--filter heading_noise_rad=0.03``) and R filter seeds (the
cell's seed, then seed + 1000, + 2000, ...), so that runs pair up across settings and across
code versions. Training is not repeated: a run takes a few seconds, and the filter's seeds, not
only the renders, spread the results (the filter is chaotic). ``--against`` prints the paired
difference (this minus that, same cell and filter seed) with a 95 % bootstrap interval and how
many runs got better.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from gpdmgraph.experiments.statistics import bootstrap_interval
from gpdmgraph.experiments.tracking import FAILURE_MM, recorded_filter
from gpdmgraph.graph import dynamics_for
from gpdmgraph.graph.io import load_model
from gpdmgraph.graph.spaces import TransitionSettings
from gpdmgraph.track.evaluate import evaluate_run
from gpdmgraph.track.filter import ParticleFilter
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.bundle import CaptureBundle


def overrides(pairs: list[str], settings: type, flag: str) -> dict[str, float]:
    """``KEY=VALUE`` strings -> numeric fields of the dataclass ``settings`` (typed as the
    field's default)."""
    known = {f.name: type(f.default) for f in fields(settings)
             if type(f.default) in (int, float, bool)}
    out = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        if key not in known or not value:
            raise SystemExit(f"{flag} {pair!r}: expected KEY=VALUE with KEY one of "
                             f"{', '.join(sorted(known))}")
        try:
            out[key] = (value.lower() in ("1", "true") if known[key] is bool
                        else known[key](value))
        except ValueError:
            raise SystemExit(f"{flag} {pair!r}: {value!r} is not a {known[key].__name__}") \
                from None
    return out


def paired(rows: list[dict], other: list[dict]) -> str:
    theirs = {(r["cell"], r["filter_seed"]): r["mean_error_mm"] for r in other}
    d = np.array([r["mean_error_mm"] - theirs[(r["cell"], r["filter_seed"])] for r in rows
                  if (r["cell"], r["filter_seed"]) in theirs])
    if len(d) == 0:
        return "no runs pair up"
    low, high = bootstrap_interval(d)
    return (f"this - that {d.mean():+.1f} mm [{low:+.1f}, {high:+.1f}], "
            f"better in {int((d < 0).sum())}/{len(d)}")


def track_cell(cells: Path, protocol: str, seed: int, repeat: int, dynamics,
               filter_settings: FilterSettings) -> dict:
    """Track cell ``seed``'s saved render once with ``dynamics``, filter seed seed + 1000 x
    ``repeat`` (the experiment's own for repeat 0); its errors as a JSON row."""
    filter_seed = seed + 1000 * repeat
    with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
            ParticleFilter(dynamics, bundle, bundle.camera, settings=filter_settings,
                           rng=np.random.default_rng(filter_seed)) as pf:
        errors = evaluate_run(pf.run())
    return {"cell": seed, "filter_seed": filter_seed,
            **{k: errors[k] for k in ("mean_error_mm", "root_error_mm", "pose_error_mm")},
            "max_error_mm": max(errors["per_frame_mm"])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("method", choices=("graph", "gpdm", "switching"))
    parser.add_argument("--seeds", type=int, nargs="+", required=True, help="cells to re-track")
    parser.add_argument("--repeats", type=int, default=1, help="filter seeds per cell")
    parser.add_argument("--set", dest="settings", nargs="*", default=[], metavar="KEY=VALUE",
                        help="TransitionSettings fields to replace")
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="numeric FilterSettings fields to replace")
    parser.add_argument("--out", type=Path, help="write the runs here (JSON)")
    parser.add_argument("--against", type=Path, help="a JSON of an earlier --out to pair with")
    args = parser.parse_args()
    changes = overrides(args.settings, TransitionSettings, "--set")
    filter_changes = overrides(args.filter_settings, FilterSettings, "--filter")
    cells = args.results / "cells"
    recorded = recorded_filter(json.loads(
        (cells / f"{args.protocol}-{args.method}-s{args.seeds[0]}.json").read_text()))
    filter_settings = replace(FilterSettings(**recorded), **filter_changes)
    kind = "gpdm" if args.method == "gpdm" else "graph"
    rows = []
    for seed in args.seeds:
        model = load_model(cells / f"{args.protocol}-{kind}-s{seed}.gpdmgraph.npz")
        model.settings = replace(model.settings, **changes)
        dynamics = dynamics_for(model, args.method)
        for repeat in range(args.repeats):
            row = track_cell(cells, args.protocol, seed, repeat, dynamics, filter_settings)
            filter_seed = row["filter_seed"]
            rows.append(row)
            print(f"{args.protocol} {args.method} cell {seed} filter seed {filter_seed}: "
                  f"{row['mean_error_mm']:.1f} mm (root {row['root_error_mm']:.1f}, pose "
                  f"{row['pose_error_mm']:.1f}, largest frame {row['max_error_mm']:.0f})",
                  flush=True)
    means = np.array([r["mean_error_mm"] for r in rows])
    failed = sum(r["max_error_mm"] > FAILURE_MM for r in rows)
    what = {**changes, **filter_changes} or "saved settings"
    print(f"{args.protocol} {args.method} {what}: mean {means.mean():.1f} "
          f"mm, median {np.median(means):.1f}, failed {failed}/{len(rows)}")
    if args.against is not None:
        print(paired(rows, json.loads(args.against.read_text())["runs"]))
    if args.out is not None:
        args.out.write_text(json.dumps({"protocol": args.protocol, "method": args.method,
                                        "set": changes, "filter": filter_changes,
                                        "runs": rows}))


if __name__ == "__main__":
    main()

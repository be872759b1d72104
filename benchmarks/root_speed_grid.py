"""Paired re-tracks of an experiment's cells over protocols x methods, for a FilterSettings change.

    python benchmarks/root_speed_grid.py RESULTS --out NEW.json [--filter KEY=VALUE ...]
        [--protocols walking jogging gesture walking_across_takes] [--methods graph gpdm
        switching] [--cells 0 1 ... 9] [--repeats 2] [--against OLD.json]

As ``benchmarks/retrack.py`` (each cell's saved model and render, filter seeds cell, cell + 1000,
...; 1000 particles), for every protocol and method in one process, one run after another.
Every run is written to ``--out`` as soon as it ends, and runs already there are not repeated, so
an interrupted grid resumes. Without ``--filter`` (today's defaults) the first filter seed's run
is read from the experiment's saved run instead of tracked again, when the saved run's settings
are those defaults (the filter reproduces it to the bit, ``benchmarks/root_graph_vs_gpdm.py
--tag`` checks that). ``--against`` prints per protocol and method: mean before -> after, the
paired difference (this minus that, same cell and filter seed) with its 95 % bootstrap
interval, runs better, and failed runs (some frame > 150 mm) before -> after.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from retrack import overrides  # noqa: E402

from gpdmgraph.experiments.statistics import bootstrap_interval  # noqa: E402
from gpdmgraph.experiments.tracking import FAILURE_MM  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.track.evaluate import error_split, marker_errors  # noqa: E402
from gpdmgraph.track.filter import ParticleFilter  # noqa: E402
from gpdmgraph.track.settings import FilterSettings  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402

PROTOCOLS = ("walking", "jogging", "gesture", "walking_across_takes")
METHODS = ("graph", "gpdm", "switching")


def row(protocol: str, method: str, cell: int, filter_seed: int, estimate: np.ndarray,
        truth: np.ndarray) -> dict:
    e = marker_errors(estimate, truth)
    root, pose = error_split(estimate, truth)
    return {"protocol": protocol, "method": method, "cell": cell, "filter_seed": filter_seed,
            "mean_error_mm": float(e.mean()), "root_error_mm": root, "pose_error_mm": pose,
            "max_error_mm": float(e.max())}


def saved_row(cells: Path, protocol: str, method: str, cell: int,
              settings: FilterSettings) -> dict | None:
    """The experiment's own run of this cell, if it was tracked with ``settings``."""
    path = cells / f"{protocol}-{method}-s{cell}.run.npz"
    if not path.is_file():
        return None
    run = np.load(path)
    header = json.loads(str(run["header"]))
    if FilterSettings.from_dict(header["settings"]) != settings:
        return None
    return row(protocol, method, cell, cell, run["estimate_markers"], run["truth_markers"])


def track(cells: Path, protocol: str, method: str, cell: int, filter_seed: int,
          settings: FilterSettings) -> dict:
    kind = "gpdm" if method == "gpdm" else "graph"
    model = load_model(cells / f"{protocol}-{kind}-s{cell}.gpdmgraph.npz")
    with CaptureBundle.open(cells / f"{protocol}-s{cell}-bundle") as bundle, \
            ParticleFilter(dynamics_for(model, method), bundle, bundle.camera, settings=settings,
                           rng=np.random.default_rng(filter_seed)) as pf:
        run = pf.run()
    return row(protocol, method, cell, filter_seed, run["estimate_markers"],
               run["truth_markers"])


def compare(rows: list[dict], other: list[dict]) -> list[str]:
    key = ("protocol", "method", "cell", "filter_seed")
    theirs = {tuple(r[k] for k in key): r for r in other}
    lines = []
    for protocol in dict.fromkeys(r["protocol"] for r in rows):
        for method in dict.fromkeys(r["method"] for r in rows if r["protocol"] == protocol):
            pairs = [(r, theirs[tuple(r[k] for k in key)]) for r in rows
                     if r["protocol"] == protocol and r["method"] == method
                     and tuple(r[k] for k in key) in theirs]
            if not pairs:
                continue
            new = np.array([a["mean_error_mm"] for a, _ in pairs])
            old = np.array([b["mean_error_mm"] for _, b in pairs])
            d = new - old
            low, high = bootstrap_interval(d) if len(d) > 1 else (d[0], d[0])
            fail_new = sum(a["max_error_mm"] > FAILURE_MM for a, _ in pairs)
            fail_old = sum(b["max_error_mm"] > FAILURE_MM for _, b in pairs)
            root = np.mean([a["root_error_mm"] - b["root_error_mm"] for a, b in pairs])
            lines.append(f"  {protocol:20s} {method:9s} {old.mean():6.1f} -> {new.mean():6.1f} mm"
                         f", {d.mean():+6.1f} [{low:+6.1f}, {high:+6.1f}], better "
                         f"{int((d < 0).sum())}/{len(d)}, failed {fail_old} -> {fail_new}, "
                         f"root {root:+5.1f}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="numeric FilterSettings fields to replace")
    parser.add_argument("--protocols", nargs="+", default=list(PROTOCOLS))
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--cells", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--against", type=Path)
    args = parser.parse_args()
    cells = args.results / "cells"
    changes = overrides(args.filter_settings, FilterSettings, "--filter")
    settings = FilterSettings(particles=1000, **changes)
    done = json.loads(args.out.read_text())["runs"] if args.out.is_file() else []
    have = {(r["protocol"], r["method"], r["cell"], r["filter_seed"]) for r in done}
    rows = list(done)
    for protocol in args.protocols:
        for method in args.methods:
            for cell in args.cells:
                for repeat in range(args.repeats):
                    seed = cell + 1000 * repeat
                    if (protocol, method, cell, seed) in have:
                        continue
                    r = saved_row(cells, protocol, method, cell, settings) if repeat == 0 \
                        else None
                    source = "saved"
                    if r is None:
                        r, source = track(cells, protocol, method, cell, seed, settings), \
                            "tracked"
                    rows.append(r)
                    args.out.write_text(json.dumps({"filter": changes, "runs": rows}))
                    print(f"{protocol} {method} cell {cell} seed {seed} ({source}): "
                          f"{r['mean_error_mm']:.1f} mm (root {r['root_error_mm']:.1f}, pose "
                          f"{r['pose_error_mm']:.1f}, largest {r['max_error_mm']:.0f})",
                          flush=True)
    if args.against is not None:
        print(f"{changes or 'defaults'} - {args.against.name} (mean before -> after, paired "
              "difference [95 % interval], runs better, failed runs, root error change):")
        print("\n".join(compare(rows, json.loads(args.against.read_text())["runs"])))


if __name__ == "__main__":
    main()

"""Likelihood tempering and annealing against the defaults, paired, per protocol and method (#12).

    python benchmarks/temper_compare.py RUNS [--base base] [--tags s05 s075 ...]
        [--protocols walking jogging gesture]

``RUNS`` holds ``benchmarks/retrack.py --out`` files named ``PROTOCOL-METHOD-TAG.json``, e.g.
``retrack.py /work/t2/results walking graph --seeds 0 1 2 3 4 5 6 7 8 9 --repeats 2 --filter
likelihood_scale=0.5 --out RUNS/walking-graph-s05.json`` (the base without ``--filter``).
Printed for each tag: per protocol and method the mean before -> after, after - before paired
(same cell and filter seed) with a 95 % bootstrap interval, runs better, failed runs (some frame
> 150 mm) before -> after; then, with the tag on for all three methods, graph - switching and
graph - GPDM paired, and #12's targets.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gpdmgraph.experiments.statistics import bootstrap_interval
from gpdmgraph.experiments.tracking import FAILURE_MM

PROTOCOLS = ("walking", "jogging", "gesture")
METHODS = ("graph", "switching", "gpdm")
TARGET_MM = {"walking": 38.0, "jogging": 50.0, "gesture": 70.0}


def load(runs: Path, protocol: str, method: str, tag: str) -> dict[tuple[int, int], dict] | None:
    path = runs / f"{protocol}-{method}-{tag}.json"
    if not path.exists():
        return None
    return {(r["cell"], r["filter_seed"]): r for r in json.loads(path.read_text())["runs"]}


def paired(a: dict, b: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Errors and failure flags of the runs in both, in the same order."""
    keys = sorted(set(a) & set(b))
    ea = np.array([a[k]["mean_error_mm"] for k in keys])
    eb = np.array([b[k]["mean_error_mm"] for k in keys])
    fa = np.array([a[k]["max_error_mm"] > FAILURE_MM for k in keys])
    fb = np.array([b[k]["max_error_mm"] > FAILURE_MM for k in keys])
    return ea, eb, fa, fb


def difference(d: np.ndarray) -> str:
    low, high = bootstrap_interval(d)
    return f"{d.mean():+6.1f} [{low:+6.1f}, {high:+6.1f}] {int((d < 0).sum()):2d}/{len(d)}"


def against_base(runs: Path, base: str, tag: str, protocols: list[str]) -> list[str]:
    lines = [f"{tag} - {base}: protocol method, mean before -> after, after - before "
             "[95 %], better, failed before -> after"]
    for p in protocols:
        for m in METHODS:
            a, b = load(runs, p, m, tag), load(runs, p, m, base)
            if a is None or b is None:
                continue
            ea, eb, fa, fb = paired(a, b)
            lines.append(f"  {p:8s} {m:9s} {eb.mean():6.1f} -> {ea.mean():6.1f}  "
                         f"{difference(ea - eb)}  failed {int(fb.sum())} -> {int(fa.sum())}"
                         f" of {len(ea)}")
    return lines


def across_methods(runs: Path, tag: str, protocols: list[str]) -> list[str]:
    lines = [f"{tag}, all three methods: graph / switching / GPDM mean (failed), "
             "graph - switching, graph - GPDM [95 %], better; targets"]
    for p in protocols:
        got = {m: load(runs, p, m, tag) for m in METHODS}
        if any(v is None for v in got.values()):
            continue
        g, s, o = got["graph"], got["switching"], got["gpdm"]
        eg, es, fg, fs = paired(g, s)
        _, eo, _, fo = paired(g, o)
        lowest = eg.mean() < min(es.mean(), eo.mean())
        target = TARGET_MM.get(p, np.nan)
        below = [bootstrap_interval(eg - e)[1] < 0 for e in (es, eo)]
        lines.append(f"  {p:8s} {eg.mean():6.1f} ({int(fg.sum())}) / {es.mean():6.1f} "
                     f"({int(fs.sum())}) / {eo.mean():6.1f} ({int(fo.sum())})  "
                     f"{difference(eg - es)}  {difference(eg - eo)}  lowest {lowest}, "
                     f"intervals below 0 {sum(below)}/2, <= {target:.0f} mm "
                     f"{eg.mean() <= target}, failed {fg.mean():.0%}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", type=Path)
    parser.add_argument("--base", default="base")
    parser.add_argument("--tags", nargs="*", default=[])
    parser.add_argument("--protocols", nargs="+", default=list(PROTOCOLS))
    args = parser.parse_args()
    for line in across_methods(args.runs, args.base, args.protocols):
        print(line)
    for tag in args.tags:
        print()
        for line in (against_base(args.runs, args.base, tag, args.protocols)
                     + across_methods(args.runs, tag, args.protocols)):
            print(line)


if __name__ == "__main__":
    main()

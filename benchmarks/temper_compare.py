"""Likelihood tempering and annealing against the defaults, paired, per protocol and method (#12).

    python benchmarks/temper_compare.py RUNS [--base base] [--tags s05 s075 ...]
        [--protocols walking jogging gesture]

``RUNS`` holds ``benchmarks/retrack.py --out`` files named ``PROTOCOL-METHOD-TAG.json``, e.g.
``retrack.py /work/t2/results walking graph --seeds 0 1 2 3 4 5 6 7 8 9 --repeats 2 --filter
likelihood_scale=0.5 lost_likelihood_scale=0.5 --out RUNS/walking-graph-s05.json`` (the base
with ``--filter likelihood_scale=1``: since 5e6cc62 the default tempers by 0.5 while the body
looks tracked and not while it looks lost, ``lost_likelihood_scale=1``).
Printed for each tag: per protocol and method the mean before -> after, after - before paired
(same cell and filter seed) with a 95 % bootstrap interval, runs better, failed runs (some frame
> 150 mm) before -> after; then, with the tag on for all three methods, graph - switching and
graph - GPDM paired, and #12's targets.

Measured on 2026-12-21 on /work/t2/results (Table 3 of 58247b3; the base, untempered, re-tracks
its 90 saved cells to the bit) with the code before 5e6cc62, 10 cells x 2 filter seeds; tempered
in every frame, ``--filter likelihood_scale=S lost_likelihood_scale=S`` on today's code (tags
s075, s05, s025; checked to the bit on gesture graph cells 0-1), or untempered with
``annealing_layers=3 likelihood_scale=1`` (ann3); mm, after - before [95 %], failed runs of 20
before -> after where they change (every gesture run fails in every row):

  protocol method     base  s075                s05                 s025
  walking  graph      28.3  -1.4 [-2.1, -0.6]   -2.2 [-3.0, -1.5]   -2.7 [-3.6, -1.9]
  walking  switching  26.6  -0.9 [-1.6, -0.4]   -2.3 [-2.9, -1.7]   -3.6 [-4.3, -3.0]
  walking  gpdm       32.5  -0.0 [-1.4, +1.3]   -0.8 [-2.1, +0.6]   -1.3 [-3.7, +0.9]
  jogging  graph      56.4  -2.2 [-6.2, +2.0]   -6.0 [-9.5, -2.5]   -4.8 [-7.7, -2.2]
                            (3 -> 3)            (3 -> 0)            (3 -> 0)
  jogging  switching  53.4  +1.1 [-3.4, +6.2]   -2.9 [-6.0, +0.7]   -0.2 [-2.9, +2.1]
                            (1 -> 2)            (1 -> 1)            (1 -> 0)
  jogging  gpdm       54.5  -0.5 [-5.6, +4.4]   -4.9 [-10.7, +1.3]  -6.5 [-10.7, -3.1]
                            (5 -> 4)            (5 -> 1)            (5 -> 0)
  gesture  graph     205.7  +58.7 [+25, +93]    +72.0 [+22, +125]   +89.8 [+50, +132]
  gesture  switching 182.6  +26.6 [-18, +68]    +60.2 [+3, +119]    +113 [+61, +165]
  gesture  gpdm      142.6  +30.3 [+8, +52]     +50.8 [+29, +76]    +133 [+95, +169]

  ann3     walking graph +3.0 [+1.3, +4.6], switching +3.0 [+1.8, +4.1]; jogging graph +2.6
           [-1.1, +6.3] (3 -> 5), switching +7.8 [+2.6, +13.6] (1 -> 9), GPDM +5.2 [-1.2,
           +11.2] (5 -> 8); gesture graph +10.4 [-22.6, +45.3], switching -25.9 [-51.6,
           -5.1], GPDM +23.6 [-2.6, +57.1].

Flatter weights help the root on walking and jogging (jogging graph root 39.4 -> 29.1 mm at
0.5, pose 38.5 -> 39.0) and cost gesture at every scale below 1 (scale 1.5 on gesture: graph
-7.0 [-36.6, +20.2], switching -16.0 [-47.8, +15.4], GPDM +15.3 [-0.2, +31.0]). Across takes
(walking_across_takes) 0.5 costs the switching GPDM +4.6 [+1.0, +8.6], failed 1 -> 10.
Annealing (3 layers, rate 0.5) is worse everywhere but gesture's switching GPDM. Tempered by 0.5
with mixture resampling (``mixture_resampling=1 mixture_floor=0.02 mixture_switch=0.05``, tag
mixs05; the one GPDM as s05): graph / switching / GPDM walking 24.5 / 23.6 / 31.8, jogging 49.1
/ 49.7 / 49.6 (failed 0 / 0 / 1), gesture 207.9 / 207.8 / 193.4; graph - switching +0.9 [+0.5,
+1.3], -0.6 [-2.8, +1.4], +0.0 [-41.8, +42.1]: no interval below 0.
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

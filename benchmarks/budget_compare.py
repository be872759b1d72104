"""The three methods against each other across particle counts, from retrack JSONs (#12).

    python benchmarks/budget_compare.py RUNS [--counts 100 250 500 1000]
        [--protocols walking jogging gesture] [--markdown]

``RUNS`` holds ``PROTOCOL-METHOD-pN.json`` files, each a ``benchmarks/retrack.py --out`` of the
same cells and filter seeds (``--seeds 0 1 2 3 4 5 6 7 8 9 --repeats 2``) with ``--filter
particles=N`` (N = 1000: no ``--filter``, the filter each cell recorded). A missing file is a
dash. Printed per protocol and count: each method's mean error and failed runs (some frame >
150 mm), the paired graph - switching and graph - one GPDM differences (mean [95 % bootstrap
interval], runs the graph is better in), each method's growth against its own 1000-particle
runs (paired, the same cells and seeds), and how the graph's two differences move from 1000
particles to N (the difference of the paired differences, run by run: below 0, the graph gains
on that baseline as the budget falls, which is what the paper's "efficiency of using
particles" predicts).

Measured on 2026-12-22 on /work/t3/results (the README's Table 3 run, tempered filter; 10
cells x 2 filter seeds = 20 runs a row), main at a4c5a41; every run on one core:

    for N in 50 100 250 500; do for P in walking jogging gesture; do
      for M in graph switching gpdm; do
        python benchmarks/retrack.py /work/t3/results $P $M --seeds 0 1 2 3 4 5 6 7 8 9 \
          --repeats 2 --filter particles=$N --out runs/$P-$M-p$N.json
    done; done; done        # and N = 1000 without --filter (the cells' own filter)
    python benchmarks/budget_compare.py runs --counts 50 100 250 500 1000

(no gesture at 50). The 1000-particle runs equal /work/lead-runs/*-s05lost1.json to the bit and
their repeat 0 the saved cells; a 250-particle run takes about 1.6 s against 3 s at 1000, so the
count reaches the filter.

    Mean error, mm (failed runs); paired, mm [95 %], runs the graph is better in; runs per row: [20]
    motion  P    graph      switching  one GPDM   graph - switching       graph - one GPDM
    walking 50   29.9 (0)   28.7 (0)   37.7 (1)   +1.1 [-1.2, +3.2], 6    -7.9 [-10.6, -5.3], 19
    walking 100  28.3 (0)   27.4 (0)   34.6 (1)   +0.9 [-0.6, +2.3], 8    -6.3 [-8.5, -4.3], 18
    walking 250  27.2 (0)   25.4 (0)   32.9 (0)   +1.9 [+0.6, +3.0], 5    -5.7 [-6.6, -4.8], 20
    walking 500  26.3 (0)   24.7 (0)   32.3 (0)   +1.6 [+1.1, +2.2], 1    -6.0 [-7.6, -4.5], 20
    walking 1000 26.1 (0)   24.3 (0)   31.8 (0)   +1.8 [+1.4, +2.1], 1    -5.7 [-6.7, -4.6], 19
    jogging 50   89.2 (8)   90.4 (10)  74.3 (8)   -1.2 [-19.9, +22.1], 11 +14.8 [-19.7, +66.3], 11
    jogging 100  59.1 (2)   68.7 (7)   66.5 (5)   -9.6 [-22.8, +0.9], 10  -7.4 [-18.8, +2.2], 8
    jogging 250  54.2 (2)   52.7 (0)   51.3 (3)   +1.5 [-2.2, +5.6], 10   +2.9 [-2.6, +8.4], 7
    jogging 500  53.7 (2)   55.3 (2)   52.2 (3)   -1.6 [-7.9, +4.2], 9    +1.5 [-3.9, +6.6], 7
    jogging 1000 50.4 (0)   50.5 (1)   49.6 (1)   -0.1 [-3.3, +3.1], 10   +0.8 [-3.9, +4.3], 5
    gesture 100  283.4 (20) 257.2 (20) 247.1 (20) +26.2 [-43.9, +99.9], 8 +36.3 [-27.4, +105.3], 9
    gesture 250  251.3 (20) 197.0 (20) 223.0 (20) +54.4 [+0.7, +110.2], 5 +28.3 [-26.1, +82.7], 5
    gesture 500  213.2 (20) 163.4 (20) 178.8 (20) +49.8 [+22.1, +80.4], 3 +34.4 [-14.4, +81.5], 5
    gesture 1000 192.8 (20) 165.9 (20) 137.2 (20) +26.9 [+7.4, +48.7], 6  +55.7 [+38.2, +75.1], 2

    Each method's growth against 1000 particles (P - 1000), paired, mm [95 %]:
    motion  P   graph                 switching             one GPDM
    walking 50  +3.8 [+2.4, +5.1]     +4.4 [+2.9, +6.1]     +6.0 [+3.1, +9.3]
    walking 100 +2.1 [+1.5, +2.9]     +3.0 [+1.7, +4.6]     +2.8 [+0.4, +5.3]
    walking 250 +1.1 [+0.5, +1.8]     +1.0 [+0.2, +2.0]     +1.1 [-0.3, +2.5]
    walking 500 +0.2 [-0.2, +0.6]     +0.4 [-0.1, +0.8]     +0.5 [-0.7, +1.8]
    jogging 50  +38.7 [+14.3, +82.5]  +39.9 [+21.3, +66.2]  +24.7 [+10.6, +41.8]
    jogging 100 +8.7 [+5.6, +11.6]    +18.2 [+8.5, +31.1]   +16.9 [+9.5, +25.6]
    jogging 250 +3.8 [+0.3, +7.9]     +2.2 [-1.1, +5.3]     +1.7 [-3.3, +6.3]
    jogging 500 +3.3 [-0.2, +7.2]     +4.8 [+1.6, +8.7]     +2.6 [-2.7, +7.5]
    gesture 100 +90.6 [+44.7, +141.4] +91.3 [+50.6, +136.7] +109.9 [+61.7, +159.8]
    gesture 250 +58.5 [+18.6, +107.9] +31.0 [-1.7, +69.1]   +85.9 [+50.1, +128.8]
    gesture 500 +20.4 [-9.5, +54.7]   -2.5 [-17.6, +12.7]   +41.6 [+11.3, +84.6]

    The graph's differences at P less at 1000 (below 0: it gains as the budget falls):
    motion  P   graph - switching    graph - one GPDM
    walking 50  -0.7 [-3.0, +1.4]    -2.2 [-5.5, +1.1]
    walking 100 -0.9 [-2.5, +0.5]    -0.7 [-3.0, +1.6]
    walking 250 +0.1 [-1.2, +1.2]    +0.0 [-1.4, +1.4]
    walking 500 -0.2 [-0.8, +0.4]    -0.3 [-1.6, +1.0]
    jogging 50  -1.1 [-21.5, +24.5]  +14.0 [-22.0, +68.9]
    jogging 100 -9.6 [-23.2, +1.2]   -8.2 [-17.3, -0.2]
    jogging 250 +1.5 [-3.3, +6.9]    +2.0 [-4.1, +8.6]
    jogging 500 -1.5 [-7.6, +4.6]    +0.7 [-5.9, +7.5]
    gesture 100 -0.7 [-75.3, +74.4]  -19.4 [-88.3, +55.7]
    gesture 250 +27.5 [-30.5, +88.8] -27.4 [-76.6, +24.0]
    gesture 500 +22.9 [-14.1, +61.0] -21.2 [-70.4, +27.4]

The graph is below the switching GPDM with an interval below 0 at no count on any protocol.
Walking: the switching GPDM's lead shrinks from +1.8 at 1000 to +0.9 / +1.1 at 100 / 50
(intervals reaching 0; 40 runs at 100: +0.9 [-0.2, +1.9]), so at most the budget takes the
baseline's edge away, and the change of the lead itself (-0.9 [-2.5, +0.5] at 100) is inside the
spread. Jogging at 100 comes closest: -9.6 [-22.8, +0.9] (40 runs, ``--repeats 4``, filter seeds
+ 2000 and + 3000 too: -7.8 [-17.5, +1.5], failed 7 / 14 / 12 of 40 for graph / switching / one
GPDM), and all of it is failed runs: over the runs where neither failed the graph is +1.9 [-3.6,
+6.6] (40 runs: +0.4 [-3.5, +4.0]); the discordant failures, 5 graph-only against 12
switching-only of 40, give an exact McNemar p of 0.14. At 50 particles jogging fails in 8 / 10 /
8 of 20 and the difference is gone (-1.2 [-19.9, +22.1]). Controls on jogging at 100 particles,
the same 40 runs: the switching GPDM at the graph's own leaving rate (``--set
switch_probability=0.043``) 66.6 mm, failed 10; the graph with the switching GPDM's uniform
jumps added (``--set jump_floor=0.1``) 64.0, failed 12 (graph 63.6, failed 7; graph - graph with
floor -0.4 [-8.1, +6.8], McNemar p 0.30): every failure count from 7 to 14 of 40 is within
chance of the others, so the graph's fewer jogging failures at 100 particles are not shown to be
its adaptive jumps. The floor at other counts, graph with floor - switching (20 runs): walking
+0.3 [-1.0, +1.6] (100), +0.4 [-0.7, +1.4] (250); jogging -7.8 [-21.4, +2.6] (100, failed 7 /
7), +6.7 [+0.9, +13.6] (250, failed 4 / 0); gesture -19.3 [-67.0, +31.3] (100), -2.3 [-44.3,
+34.7] (250), the floor taking the graph's gesture 251.3 to 194.6 at 250 (-56.7 [-101.4,
-13.2]): with it the graph comes level with the switching GPDM at small counts too, not below.
Gesture fails every run at every count, and the graph is the worst of the three at every count
(graph - switching above 0 with its interval at 250, 500 and 1000). What the filter does inside
at these counts is measured by ``benchmarks/budget_inside.py`` (its docstring).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gpdmgraph.experiments.statistics import bootstrap_interval
from gpdmgraph.experiments.tracking import FAILURE_MM

METHODS = ("graph", "switching", "gpdm")
NAMES = {"graph": "graph", "switching": "switching", "gpdm": "one GPDM"}


def load(runs: Path, protocol: str, method: str, count: int) -> dict[tuple[int, int], dict]:
    """(cell, filter seed) -> run row of one retrack JSON, {} when the file is missing."""
    path = runs / f"{protocol}-{method}-p{count}.json"
    if not path.exists():
        return {}
    return {(r["cell"], r["filter_seed"]): r for r in json.loads(path.read_text())["runs"]}


def paired(a: dict, b: dict, better: bool = True) -> str:
    """a - b over the runs both have: mean [95 % interval], and the runs a is better in."""
    keys = sorted(set(a) & set(b))
    if len(keys) < 2:
        return "-"
    d = np.array([a[k]["mean_error_mm"] - b[k]["mean_error_mm"] for k in keys])
    low, high = bootstrap_interval(d)
    tail = f", {int((d < 0).sum())}" if better else ""
    return f"{d.mean():+.1f} [{low:+.1f}, {high:+.1f}]{tail}"


def paired_change(a: dict, b: dict, a0: dict, b0: dict) -> str:
    """(a - b) - (a0 - b0) over the runs all four have: how a's lead over b moves from the
    base count to this one (below 0: a gains on b as the particles fall)."""
    keys = sorted(set(a) & set(b) & set(a0) & set(b0))
    if len(keys) < 2:
        return "-"
    d = np.array([(a[k]["mean_error_mm"] - b[k]["mean_error_mm"])
                  - (a0[k]["mean_error_mm"] - b0[k]["mean_error_mm"]) for k in keys])
    low, high = bootstrap_interval(d)
    return f"{d.mean():+.1f} [{low:+.1f}, {high:+.1f}]"


def summary(rows: dict) -> str:
    """Mean error and failed runs of one method's runs."""
    if not rows:
        return "-"
    errors = np.array([r["mean_error_mm"] for r in rows.values()])
    failed = sum(r["max_error_mm"] > FAILURE_MM for r in rows.values())
    return f"{errors.mean():.1f} ({failed})"


def table(runs: Path, protocols: list[str], counts: list[int]) -> list[list[str]]:
    """Rows: protocol, particles, the three means, graph - switching, graph - GPDM, the three
    methods' growth against 1000 particles, and how the graph's two differences move from
    1000 particles."""
    out = []
    for protocol in protocols:
        base = {m: load(runs, protocol, m, 1000) for m in METHODS}
        for count in counts:
            now = {m: load(runs, protocol, m, count) for m in METHODS}
            if not any(now.values()):
                continue
            growth = ["" if count == 1000 else paired(now[m], base[m], better=False)
                      for m in METHODS]
            moved = ["" if count == 1000 else paired_change(now["graph"], now[m], base["graph"],
                                                             base[m])
                     for m in ("switching", "gpdm")]
            out.append([protocol, str(count), *(summary(now[m]) for m in METHODS),
                        paired(now["graph"], now["switching"]),
                        paired(now["graph"], now["gpdm"]), *growth, *moved])
    return out


HEADER = ["motion", "P", "graph", "switching", "one GPDM", "graph - switching",
          "graph - one GPDM", "graph", "switching", "one GPDM", "graph - switching",
          "graph - one GPDM"]
MARKDOWN = ["motion", "P", "graph (failed)", "switching (failed)", "one GPDM (failed)",
            "graph - switching", "graph - one GPDM", "graph: P - 1000", "switching: P - 1000",
            "one GPDM: P - 1000", "graph - switching: P less 1000",
            "graph - one GPDM: P less 1000"]
SPLIT = 7
"""The text output's first table is columns :SPLIT; the others the first two and the rest."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", type=Path)
    parser.add_argument("--counts", type=int, nargs="+", default=[100, 250, 500, 1000])
    parser.add_argument("--protocols", nargs="+", default=["walking", "jogging", "gesture"])
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args()
    rows = table(args.runs, args.protocols, args.counts)
    if args.markdown:
        print("| " + " | ".join(MARKDOWN) + " |")
        print("|" + "---|" * len(MARKDOWN))
        for row in rows:
            print("| " + " | ".join(row) + " |")
        return
    runs = {len(load(args.runs, p, m, c)) for p in args.protocols for m in METHODS
            for c in args.counts} - {0}
    print(f"Mean error, mm (failed runs); paired, mm [95 %], runs the graph is better in; runs "
          f"per row: {sorted(runs)}")
    text([r[:SPLIT] for r in [HEADER, *rows]])
    grown = [r for r in rows if r[SPLIT]]
    print("\nEach method's growth against 1000 particles (P - 1000), paired, mm [95 %]:")
    text([r[:2] + r[SPLIT:SPLIT + 3] for r in [HEADER, *grown]])
    print("\nThe graph's differences at P less at 1000 (below 0: it gains as the budget falls):")
    text([r[:2] + r[SPLIT + 3:] for r in [HEADER, *grown]])


def text(rows: list[list[str]]) -> None:
    """Print rows as aligned columns."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  " + " ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())


if __name__ == "__main__":
    main()

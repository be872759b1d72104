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

TABLE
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


def paired(a: dict, b: dict) -> str:
    """a - b over the runs both have: mean [95 % interval], runs a is better in."""
    keys = sorted(set(a) & set(b))
    if len(keys) < 2:
        return "-"
    d = np.array([a[k]["mean_error_mm"] - b[k]["mean_error_mm"] for k in keys])
    low, high = bootstrap_interval(d)
    return f"{d.mean():+.1f} [{low:+.1f}, {high:+.1f}], {int((d < 0).sum())}/{len(d)}"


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
    return f"{errors.mean():.1f} ({failed}/{len(errors)})"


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
            growth = ["" if count == 1000 else paired(now[m], base[m]) for m in METHODS]
            moved = ["" if count == 1000 else paired_change(now["graph"], now[m], base["graph"],
                                                             base[m])
                     for m in ("switching", "gpdm")]
            out.append([protocol, str(count), *(summary(now[m]) for m in METHODS),
                        paired(now["graph"], now["switching"]),
                        paired(now["graph"], now["gpdm"]), *growth, *moved])
    return out


HEADER = ["motion", "P", "graph (failed)", "switching (failed)", "one GPDM (failed)",
          "graph - switching", "graph - one GPDM", "graph: P - 1000", "switching: P - 1000",
          "one GPDM: P - 1000", "graph - switching: P - 1000", "graph - one GPDM: P - 1000"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", type=Path)
    parser.add_argument("--counts", type=int, nargs="+", default=[100, 250, 500, 1000])
    parser.add_argument("--protocols", nargs="+", default=["walking", "jogging", "gesture"])
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args()
    rows = table(args.runs, args.protocols, args.counts)
    if args.markdown:
        print("| " + " | ".join(HEADER) + " |")
        print("|" + "---|" * len(HEADER))
        for row in rows:
            print("| " + " | ".join(row) + " |")
        return
    widths = [max(len(r[i]) for r in [HEADER, *rows]) for i in range(len(HEADER))]
    for row in [HEADER, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())


if __name__ == "__main__":
    main()

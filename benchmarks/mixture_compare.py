"""Paired differences between ``benchmarks/retrack.py --out`` files (issue #12, mixture runs).

    python benchmarks/mixture_compare.py A.json B.json [C.json D.json ...]

For each pair (A, B): the runs that pair up (same cell and filter seed), A's and B's means and
failed runs (some frame > 150 mm), and A - B: the mean with a 95 % bootstrap interval, how many
runs A is better in, and the same over the runs that failed in neither.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gpdmgraph.experiments.statistics import bootstrap_interval
from gpdmgraph.experiments.tracking import FAILURE_MM


def runs(path: Path) -> dict[tuple[int, int], dict]:
    return {(r["cell"], r["filter_seed"]): r for r in json.loads(path.read_text())["runs"]}


def interval(d: np.ndarray) -> str:
    if len(d) < 2:
        return f"{d.mean():+.1f}" if len(d) else "-"
    low, high = bootstrap_interval(d)
    return f"{d.mean():+.1f} [{low:+.1f}, {high:+.1f}], better in {int((d < 0).sum())}/{len(d)}"


def compare(a: Path, b: Path) -> str:
    ra, rb = runs(a), runs(b)
    keys = sorted(set(ra) & set(rb))
    if not keys:
        return f"{a.stem} - {b.stem}: no runs pair up"
    ea = np.array([ra[k]["mean_error_mm"] for k in keys])
    eb = np.array([rb[k]["mean_error_mm"] for k in keys])
    fa = np.array([ra[k]["max_error_mm"] > FAILURE_MM for k in keys])
    fb = np.array([rb[k]["max_error_mm"] > FAILURE_MM for k in keys])
    ok = ~fa & ~fb
    return (f"{a.stem} - {b.stem} ({len(keys)} runs): {ea.mean():.1f} - {eb.mean():.1f} = "
            f"{interval(ea - eb)}; failed {int(fa.sum())} / {int(fb.sum())}; "
            f"failed in neither ({int(ok.sum())}): {interval(ea[ok] - eb[ok])}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", type=Path, nargs="+", help="pairs A B")
    args = parser.parse_args()
    if len(args.files) % 2:
        raise SystemExit("give the files in pairs A B")
    for a, b in zip(args.files[::2], args.files[1::2], strict=True):
        print(compare(a, b))


if __name__ == "__main__":
    main()

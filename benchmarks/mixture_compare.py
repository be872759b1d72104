"""Paired differences between ``benchmarks/retrack.py --out`` files (issue #12, mixture runs).

    python benchmarks/mixture_compare.py A.json B.json [C.json D.json ...]

For each pair (A, B): the runs that pair up (same cell and filter seed), A's and B's means and
failed runs (some frame > 150 mm), and A - B: the mean with a 95 % bootstrap interval, how many
runs A is better in, and the same over the runs that failed in neither.

Measured on 2026-12-21 on /work/t2/results (Table 3 of 58247b3), ``benchmarks/retrack.py
RESULTS PROTOCOL METHOD --seeds 0 1 2 3 4 5 6 7 8 9 --repeats 2 [--filter ...]`` (base: the
defaults; the saved cells re-track to the bit), paired over the 20 runs, mean [95 % interval],
mm; failed = runs with a frame > 150 mm, of 20. ``keep``: ``mixture_resampling=1`` (each space
keeps its count); ``f05``: and ``mixture_floor=0.05``; ``keepsw05``: keep and
``mixture_switch=0.05``; ``f02sw05``: ``mixture_floor=0.02 mixture_switch=0.05``; ``f02sw02``:
``mixture_floor=0.02 mixture_switch=0.02``.

  protocol graph - base          switching - base       graph - switching    graph - GPDM
  base:
  walking                                                +1.7 [+0.8, +2.7] -4.2 [-5.7, -2.7]
  jogging  (failed 3)             (failed 1)             +3.0 [-0.1, +6.1] +1.9 [-2.6, +6.2]
  gesture                                                +23.1 [-13.3, +58.0] +63.1 [+43.6, +87.6]
  keep:
  walking  -1.1 [-2.0, -0.2]      +0.4 [-0.4, +1.1]      +0.3 [-0.4, +0.9] -5.3 [-6.8, -3.7]
  jogging  -2.9 [-6.1, +0.2] (2) +6.9 [+0.4, +14.9] (7) -6.8 [-15.9, +0.2] -1.1 [-6.0, +3.5]
  gesture  -3.8 [-19.6, +11.2]    +29.6 [-0.8, +61.2]    -10.3 [-45.0, +20.3] +59.2 [+46.4, +73.3]
  f05:
  walking  -1.0 [-1.9, -0.2]      -0.1 [-0.7, +0.5]      +0.7 [+0.2, +1.2] -5.3 [-6.8, -3.7]
  jogging  +0.1 [-3.7, +4.7] (3) +0.9 [-2.9, +4.6] (2) +2.2 [-1.2, +6.5] +2.0 [-4.1, +8.4]
  gesture  +5.0 [-15.9, +26.4]    -1.2 [-41.4, +38.9]    +29.3 [-10.7, +61.6] +68.1 [+46.8, +89.0]
  keepsw05:
  walking  -1.3 [-2.3, -0.4]      -0.0 [-0.8, +0.7]      +0.4 [-0.3, +1.1] -5.5 [-7.0, -4.2]
  jogging  -2.7 [-5.5, +0.2] (1) +5.2 [+0.6, +10.1] (8) -4.8 [-10.2, +0.5] -0.8 [-5.6, +3.4]
  gesture  -23.6 [-55.0, +7.5]    -34.5 [-68.0, -6.6]    +34.0 [+10.8, +57.3] +39.5 [+21.6, +58.8]
  f02sw05:
  walking  -1.9 [-2.9, -0.8]      -0.9 [-1.6, -0.1]      +0.7 [+0.1, +1.3] -6.1 [-7.7, -4.5]
  jogging  -2.4 [-5.9, +0.8] (2) +5.3 [+0.1, +11.1] (5) -4.6 [-9.7, +0.4] -0.5 [-5.9, +4.9]
  gesture  -55.0 [-83.8, -28.1]   -36.5 [-61.9, -16.8]   +4.7 [-13.1, +22.4] +8.1 [-6.2, +22.8]
  f02sw02:
  walking  -0.8 [-1.7, +0.1]      -0.2 [-0.9, +0.4]      +1.1 [+0.5, +1.8] -5.0 [-6.6, -3.5]
  jogging  +1.5 [-3.1, +6.5] (7) +2.4 [-1.7, +6.5] (3) +2.0 [-2.9, +7.7] +3.3 [-2.6, +9.8]
  gesture  -49.1 [-70.6, -29.4]   -18.1 [-52.1, +14.6]   -7.9 [-34.4, +10.8] +14.0 [-2.0, +28.9]

(graph - GPDM against the one GPDM at the defaults, which mixture resampling leaves to the bit;
every gesture run failed, in every row.) A floor and a weight switch together help the graph on
gesture in both (-55.0 and -49.1 mm) and on walking; on jogging the graph's gain does not hold
(-2.4 with a switch of 0.05, +1.5 and failed 3 -> 7 with 0.02: jogging's failures, the depth
drift of the speed scale, come and go with any change). Kept counts cost the switching GPDM on
jogging, whose uniform jumps then spread its particles over all spaces, and the weight switch
costs it there too (failed 1 -> 5-8 at 0.05).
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

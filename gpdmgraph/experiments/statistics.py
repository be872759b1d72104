"""Statistics that can tell tracking methods apart: bootstrap intervals and paired differences.

Every interval is a 95 % percentile bootstrap of the mean over seeds (10 000 resamples, a fixed
generator, so a report is reproducible). Paired differences compare two methods run on the same
render with the same filter seed: the spread between seeds (renders and filter draws) cancels,
and what is left is the methods' difference.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

RESAMPLES = 10_000
LEVEL = 0.95


def bootstrap_interval(values: Sequence[float], resamples: int = RESAMPLES,
                       level: float = LEVEL, seed: int = 0) -> tuple[float, float]:
    """The percentile bootstrap interval of the mean of ``values`` (NaNs with no values)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, (resamples, x.size))].mean(axis=1)
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(means, [tail, 100 - tail])
    return float(lo), float(hi)


def summarise(results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Mean, median, bootstrap interval, spread and failure rate of one method's runs."""
    errors = [r["mean_error_mm"] for r in results]
    lo, hi = bootstrap_interval(errors)
    failures = sum(bool(r.get("failed", False)) for r in results)
    return {"seeds": len(errors), "mean_error_mm": round(float(np.mean(errors)), 2),
            "median_error_mm": round(float(np.median(errors)), 2),
            "ci_low_mm": round(lo, 2), "ci_high_mm": round(hi, 2),
            "std_error_mm": round(float(np.std(errors)), 2),
            "min_error_mm": round(float(np.min(errors)), 2),
            "max_error_mm": round(float(np.max(errors)), 2),
            "failures": failures, "failure_rate": round(failures / len(errors), 3)}


def paired_difference(first: Sequence[dict[str, Any]], second: Sequence[dict[str, Any]]
                      ) -> dict[str, Any] | None:
    """``first - second`` of mean errors over the seeds both have, with its bootstrap interval
    (None when they share no seed)."""
    a = {r["seed"]: r["mean_error_mm"] for r in first}
    b = {r["seed"]: r["mean_error_mm"] for r in second}
    seeds = sorted(set(a) & set(b))
    if not seeds:
        return None
    diff = np.array([a[s] - b[s] for s in seeds])
    lo, hi = bootstrap_interval(diff)
    return {"pairs": len(seeds), "mean_difference_mm": round(float(diff.mean()), 2),
            "ci_low_mm": round(lo, 2), "ci_high_mm": round(hi, 2),
            "first_better": int(np.sum(diff < 0))}

"""Bootstrap intervals, paired differences and the experiment's tables built from them."""

from __future__ import annotations

import numpy as np
import pytest

from gpdmgraph.experiments import statistics
from gpdmgraph.experiments.tracking import table


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_more_seeds():
    rng = np.random.default_rng(0)
    few, many = rng.normal(50, 10, 10), rng.normal(50, 10, 200)
    lo, hi = statistics.bootstrap_interval(few)
    assert lo < few.mean() < hi
    lo2, hi2 = statistics.bootstrap_interval(many)
    assert hi2 - lo2 < 0.5 * (hi - lo)
    # 95 % of a normal mean's spread: about +-1.96 sigma / sqrt(n).
    assert hi2 - lo2 == pytest.approx(2 * 1.96 * many.std() / np.sqrt(200), rel=0.15)
    assert statistics.bootstrap_interval(few) == (lo, hi)   # seeded: reproducible


def _results(method, errors, failed=()):
    return [{"protocol": "walking", "method": method, "seed": s, "mean_error_mm": e,
             "failed": s in failed} for s, e in enumerate(errors)]


def test_paired_difference_sees_what_the_spread_between_seeds_hides():
    rng = np.random.default_rng(1)
    base = rng.uniform(40, 120, 10)            # seeds differ a lot...
    graph = _results("graph", base - 3 + rng.normal(0, 0.5, 10))
    gpdm = _results("gpdm", base)              # ...but the graph is 3 mm better on each
    d = statistics.paired_difference(graph, gpdm)
    assert d["pairs"] == 10 and d["first_better"] == 10
    assert d["ci_high_mm"] < 0 and d["ci_low_mm"] > -4
    unpaired = statistics.summarise(graph)
    assert unpaired["ci_high_mm"] - unpaired["ci_low_mm"] > 20
    assert statistics.paired_difference(graph, _results("gpdm", [])) is None


def test_table_reports_intervals_failures_and_paired_differences():
    errors = [50.0, 60.0, 70.0, 200.0]
    results = (_results("graph", [e - 5 for e in errors], failed={3})
               + _results("gpdm", errors, failed={3}) + _results("switching", errors))
    rows, markdown = table(results)
    graph = next(r for r in rows if r["method"] == "graph")
    assert graph["failures"] == 1 and graph["failure_rate"] == 0.25
    assert graph["mean_error_mm"] == pytest.approx(90.0) and graph["median_error_mm"] == 60.0
    gpdm = next(r for r in rows if r["method"] == "gpdm")
    assert gpdm["graph_minus_this"]["mean_difference_mm"] == -5.0
    assert "failed 1/4" in markdown and "-5.0 mm [-5.0, -5.0], 4/4" in markdown
    assert "44.16 / 56.09 / 40.88" in markdown

"""Counts of the suite's own fuzzing, printed at the end of a pytest run (see conftest.py).

Each fuzz test records every case it tried under its category ("parsers", "cli", "api") and
outcome ("motion", "input_error", "exit_2", "4xx", "2xx", ...; "traceback", "silent", "hang" and
"5xx" are the failures, which also fail the test). The README quotes these counts.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

COUNTS: dict[str, Counter] = defaultdict(Counter)
FAILURES = {"parsers": ("traceback",), "cli": ("traceback", "silent", "hang"),
            "api": ("traceback", "5xx")}


def record(category: str, outcome: str) -> None:
    """Count one fuzz case."""
    COUNTS[category][outcome] += 1


def summary_lines() -> list[str]:
    """One line per category: cases tried, then each outcome, failures always shown."""
    lines = []
    for category in sorted(COUNTS):
        counts = COUNTS[category]
        total = sum(counts.values())
        shown = {**{f: 0 for f in FAILURES.get(category, ())}, **counts}
        parts = ", ".join(f"{k} {v}" for k, v in sorted(shown.items()))
        lines.append(f"fuzz {category}: {total} cases tried ({parts})")
    return lines


@contextmanager
def fixed_constants(*module_names: str) -> Iterator[None]:
    """Make hypothesis draw the same examples whatever else the process imported.

    Hypothesis (6.13x and later) mixes into generated values the literal constants of every
    local module loaded in ``sys.modules``, so the same seeded test drew other files after
    another test had imported more of gpdmgraph or the app (the parser counts moved from
    614/386 to 583/417, and a case that fails might be drawn in one order of tests and not in
    another). Inside this block the pool is the constants of ``module_names`` only (the code
    under test), fixed. It reaches into hypothesis's internals: if they moved, fail loudly.
    """
    import importlib

    try:
        from hypothesis.internal.conjecture import providers
        from hypothesis.internal.constants_ast import Constants, constants_from_module
        from hypothesis.internal.floats import float_to_int
        from sortedcontainers import SortedSet
        pool, cache = providers._get_local_constants, providers.CONSTANTS_CACHE.cache
    except (ImportError, AttributeError) as exc:
        raise AssertionError("hypothesis's local-constants pool moved (tests/fuzzcount.py "
                             f"fixed_constants needs updating): {exc}") from None
    found = Constants()
    for name in module_names:
        found |= constants_from_module(importlib.import_module(name))
    # sorted, as hypothesis keeps its own pools: a set's order changes with PYTHONHASHSEED
    fixed = Constants(integers=SortedSet(found.integers),
                      floats=SortedSet(found.floats, key=float_to_int),
                      bytes=SortedSet(found.bytes), strings=SortedSet(found.strings))
    cache.clear()
    providers._get_local_constants = lambda: fixed
    try:
        yield
    finally:
        providers._get_local_constants = pool
        cache.clear()

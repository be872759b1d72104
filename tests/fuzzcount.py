"""Counts of the suite's own fuzzing, printed at the end of a pytest run (see conftest.py).

Each fuzz test records every case it tried under its category ("parsers", "cli", "api") and
outcome ("motion", "input_error", "exit_2", "4xx", "2xx", ...; "traceback", "silent", "hang" and
"5xx" are the failures, which also fail the test). The README quotes these counts.
"""

from __future__ import annotations

from collections import Counter, defaultdict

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

"""Experiments say where they were made: the fits depend on the machine's floating point."""

from __future__ import annotations

import numpy as np

from gpdmgraph.experiments.environment import describe, environment
from gpdmgraph.experiments.tracking import _environment_lines


def test_the_environment_names_the_cpu_the_kernels_and_the_packages():
    env = environment()
    assert env["packages"]["numpy"] == np.__version__
    assert env["packages"]["gpdmgraph"] != "not installed"
    assert env["cpu"] and isinstance(env["avx512"], bool)
    assert all(isinstance(name, str) for name in env["numpy_simd"])
    line = describe(env)
    assert line.startswith("Made on ") and f"numpy {np.__version__}" in line
    assert ("AVX-512 yes" in line) == env["avx512"]


def test_a_table_counts_its_runs_by_machine():
    """Runs from two machines get a line each; runs from before the record say so."""
    env = environment()
    other = {**env, "cpu": "Another CPU", "avx512": not env["avx512"]}
    lines = _environment_lines([{"environment": env}, {"environment": env},
                                {"environment": other}, {}])
    assert len(lines) == 3
    assert f"{describe(env)} (2 runs)" in lines and f"{describe(other)} (1 run)" in lines
    assert "Made before runs recorded their machine and packages. (1 run)" in lines

"""What machine and packages an experiment ran on, written beside its tables.

The learned models depend on the floating point of the machine they are fitted on: on an AVX-512
CPU numpy's own SIMD kernels round otherwise, and the walking graph of the demo split into 7
segments where a CPU without AVX-512 made 8 (README, Tracking). A table's numbers can only be
compared with another's when both say where they were made, so each experiment records it.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "opencv-python-headless", "gpdmgraph")
"""The packages whose versions change the numbers (fits, renders, likelihood)."""


def _cpu_model() -> str:
    """The CPU's model name with its family and model numbers (Linux: /proc/cpuinfo; "AMD
    EPYC" alone does not tell a Zen 3 from a Zen 5), else what the platform says."""
    fields: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "cpu family", "model") and key.strip() not in fields:
                fields[key.strip()] = value.strip()
            if not line.strip() and fields:
                break
    except OSError:
        pass
    if "model name" not in fields:
        return platform.processor() or platform.machine()
    numbers = ", ".join(f"{k} {fields[k]}" for k in ("cpu family", "model") if k in fields)
    return f"{fields['model name']} ({numbers})" if numbers else fields["model name"]


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def environment() -> dict[str, Any]:
    """Python, the packages of :data:`PACKAGES`, the CPU and numpy's SIMD kernels in use."""
    import numpy as np

    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return {"python": platform.python_version(), "platform": sys.platform,
            "cpu": _cpu_model(), "machine": platform.machine(),
            "avx512": bool(__cpu_features__.get("AVX512F", False)),
            "numpy_simd": [name for name in __cpu_dispatch__
                           if __cpu_features__.get(name, False)],
            "blas": np.show_config(mode="dicts").get("Build Dependencies", {})
                      .get("blas", {}).get("name", "unknown"),
            "packages": {p: _version(p) for p in PACKAGES}}


def describe(env: dict[str, Any]) -> str:
    """One Markdown line for a table's foot."""
    packages = ", ".join(f"{k} {v}" for k, v in env["packages"].items())
    simd = " ".join(env["numpy_simd"]) or "none"
    return (f"Made on {env['cpu']}, {env['machine']}, AVX-512 "
            f"{'yes' if env['avx512'] else 'no'} (numpy's SIMD kernels {simd}), Python "
            f"{env['python']}, {packages}.")

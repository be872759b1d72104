"""Shared fixtures: the bundled motions at 60 Hz, loaded once per test session."""

from __future__ import annotations

import numpy as np
import pytest

from gpdmgraph import datasets
from gpdmgraph.motion import Motion


@pytest.fixture(scope="session")
def walk60() -> Motion:
    """CMU 07_01 at 60 Hz (158 frames)."""
    return datasets.load("07_01", fps=60)


@pytest.fixture(scope="session")
def walk60_b() -> Motion:
    """CMU 07_02 at 60 Hz."""
    return datasets.load("07_02", fps=60)


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)

"""Shared fixtures: the bundled motions at 60 Hz and a small demo, made once per test session."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from gpdmgraph import datasets
from gpdmgraph.motion import Motion

if TYPE_CHECKING:
    from gpdmgraph.demo import DemoResult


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


@dataclass(frozen=True)
class DemoData:
    """What ``gpdmgraph demo`` made, in a data folder of its own (see :func:`demo_data`)."""

    data_dir: Path
    """The app's data folder (``serve --data``); the demo is in its ``demo/`` folder."""
    result: DemoResult
    """What :func:`gpdmgraph.demo.make_demo` returned (its paths are relative to its cwd)."""
    run_id: str = "demo--walking-graph"
    """The demo run's id in the app (``/api/runs/demo--walking-graph``)."""

    @property
    def run_file(self) -> Path:
        return self.data_dir / "demo" / "walking-graph.run.npz"


DEMO_FRAMES, DEMO_PARTICLES = 30, 200


@pytest.fixture(scope="session")
def demo_data(tmp_path_factory) -> DemoData:
    """The README's demo, made as ``./scripts/demo`` makes it, only smaller and once a session.

    :func:`gpdmgraph.demo.make_demo` runs from a working folder with the CLI's default relative
    data folder (``gpdmgraph-data/demo``), so its run file stores paths the way a user's does;
    only the learning (20 iterations, 1 round), the test capture (30 frames) and the particles
    (200) are reduced. The app and browser tests open ``data_dir`` like ``gpdmgraph serve``.
    """
    from gpdmgraph.demo import make_demo
    from gpdmgraph.graph.segment import SegmentSettings

    workdir = tmp_path_factory.mktemp("demo-cwd")
    before = Path.cwd()
    os.chdir(workdir)
    try:
        result = make_demo(Path("gpdmgraph-data") / "demo", particles=DEMO_PARTICLES,
                           test_frames=DEMO_FRAMES,
                           segment_settings=SegmentSettings(max_iter=20, n_rounds=1))
    finally:
        os.chdir(before)
    return DemoData((workdir / "gpdmgraph-data").resolve(), result)


def pytest_terminal_summary(terminalreporter) -> None:
    """The counts of the suite's own fuzzing (tests/fuzzcount.py), when fuzz tests ran."""
    from fuzzcount import summary_lines

    lines = summary_lines()
    if lines:
        terminalreporter.section("fuzz counts")
        for line in lines:
            terminalreporter.write_line(line)

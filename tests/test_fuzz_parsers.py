"""Property-based tests of the three mocap parsers (AMC, ASF, BVH).

Seeded mutations of the bundled files (lines dropped, doubled, swapped or cut; tokens replaced
by hostile values; the file truncated; bytes inserted) and generated BVH files must give either
a valid motion (frames >= 1, finite positions, unit quaternions, a sane frame rate) or a
MocapFormatError that names the file and a line in it: nothing else, never a traceback.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fuzzcount import fixed_constants, record
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gpdmgraph import datasets
from gpdmgraph.errors import MocapFormatError
from gpdmgraph.motion import load_motion
from gpdmgraph.motion.motion import Motion

CMU = datasets.DATA_DIR / "cmu"
EXAMPLES = int(os.environ.get("GPDMGRAPH_FUZZ_EXAMPLES", 250))
"""Examples per property (the default keeps the suite fast; raise it for a deeper search)."""
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))

HOSTILE = ["nan", "NaN", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-1", "-0", "1.5",
           "abc", "true", "", "{", "}", "\x00", "\ud800", "²", "٣", "ROOT", "JOINT", "End",
           "Site", "OFFSET", "CHANNELS", "MOTION", "Frames:", "Frame", "Time:", ":root",
           ":bonedata", ":hierarchy", "begin", "end", "name", "length", "direction", "dof",
           "axis", "order", "rx", "tx", "XYZ", "root", "99999999999", "1" * 400]


def _head(path: Path, lines: int) -> list[str]:
    return path.read_text().splitlines()[:lines]


def _short_amc() -> list[str]:
    """07_01.amc cut to its first 12 frames (each frame is 30 lines after a 3-line header)."""
    return _head(CMU / "07_01.amc", 3 + 12 * 30)


def _short_bvh() -> list[str]:
    lines = (CMU / "131_01.bvh").read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("Frames:"))
    return lines[:at] + ["Frames: 12"] + lines[at + 1: at + 2 + 12]


SOURCES = {"amc": _short_amc(), "asf": (CMU / "07.asf").read_text().splitlines(),
           "bvh": _short_bvh()}


@st.composite
def mutated(draw, lines: list[str]) -> bytes:
    """A file made from ``lines`` by one to four random edits."""
    lines = list(lines)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["drop", "double", "swap", "token", "tokens", "truncate",
                                   "bytes", "cut_line"]))
        i = draw(st.integers(0, max(0, len(lines) - 1)))
        if not lines:
            break
        if op == "drop":
            del lines[i]
        elif op == "double":
            lines.insert(i, lines[i])
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op in ("token", "tokens"):
            tokens = lines[i].split() or [""]
            for _ in range(1 if op == "token" else draw(st.integers(1, 3))):
                k = draw(st.integers(0, len(tokens) - 1))
                tokens[k] = draw(st.sampled_from(HOSTILE) | st.text(max_size=6))
            lines[i] = " ".join(tokens)
        elif op == "truncate":
            lines = lines[:i]
        elif op == "cut_line":
            lines[i] = lines[i][: draw(st.integers(0, len(lines[i])))]
        else:
            lines.insert(i, draw(st.binary(min_size=1, max_size=12)).decode("latin-1"))
    return "\n".join(lines).encode("utf-8", "surrogatepass")


def _check(path: Path, n_lines: int, category: str) -> None:
    """Parse ``path``: a valid motion or a MocapFormatError naming a file and a line in it."""
    try:
        motion = load_motion(path)
    except MocapFormatError as exc:
        record("parsers", "input_error")
        assert exc.path is not None and Path(exc.path).parent == path.parent, str(exc)
        assert exc.line is not None and 1 <= exc.line <= n_lines + 1, str(exc)
        assert str(exc).startswith(f"{exc.path}:{exc.line}: ")
        return
    except Exception:
        record("parsers", "traceback")
        raise
    record("parsers", "motion")
    _assert_valid(motion)


def _assert_valid(motion: Motion) -> None:
    assert motion.n_frames >= 1 and 0.1 <= motion.fps <= 10000
    assert np.all(np.isfinite(motion.root_positions))
    assert np.allclose(np.linalg.norm(motion.rotations, axis=-1), 1.0, atol=1e-6)
    assert np.all(np.isfinite(motion.skeleton.offsets))
    assert len(motion.frame_numbers) == motion.n_frames


@pytest.fixture(scope="module", autouse=True)
def same_examples_in_any_process():
    """The same examples whichever tests ran before (see fuzzcount.fixed_constants)."""
    with fixed_constants("gpdmgraph.motion.bvh", "gpdmgraph.motion.asf_amc",
                         "gpdmgraph.motion.text", "gpdmgraph.motion.io"):
        yield


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        (folder / "07.asf").write_bytes((CMU / "07.asf").read_bytes())
        yield folder


@FUZZ
@given(data=mutated(SOURCES["amc"]))
def test_mutated_amc(folder, data):
    path = folder / "07_01.amc"
    path.write_bytes(data)
    _check(path, data.count(b"\n") + 1, "amc")


@FUZZ
@given(data=mutated(SOURCES["asf"]))
def test_mutated_asf(folder, data):
    sub = folder / "asf"
    sub.mkdir(exist_ok=True)
    (sub / "07_01.amc").write_text("\n".join(SOURCES["amc"]) + "\n")
    (sub / "07.asf").write_bytes(data)
    try:
        _check(sub / "07_01.amc", max(data.count(b"\n") + 1, len(SOURCES["amc"])), "asf")
    finally:
        (sub / "07.asf").unlink()


@FUZZ
@given(data=mutated(SOURCES["bvh"]))
def test_mutated_bvh(folder, data):
    path = folder / "m.bvh"
    path.write_bytes(data)
    _check(path, data.count(b"\n") + 1, "bvh")


ROT = ["Xrotation", "Yrotation", "Zrotation"]
POS = ["Xposition", "Yposition", "Zposition"]


@st.composite
def bvh_files(draw) -> tuple[str, int, int]:
    """A generated, well-formed BVH file: (text, joints, frames)."""
    n_joints = draw(st.integers(1, 6))
    parents = [-1] + [draw(st.integers(0, j - 1)) for j in range(1, n_joints)]
    number = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
    channels = []
    for j in range(n_joints):
        rot = draw(st.permutations(ROT))[: draw(st.integers(1 if j == 0 else 0, 3))]
        pos = draw(st.permutations(POS))[: draw(st.integers(0, 3))] if j == 0 else []
        channels.append(pos + rot)
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if j == 0 else 'JOINT'} J{j}")
        lines.append(pad + "{")
        offset = [draw(number) for _ in range(3)]
        if j == 1:
            offset[1] = -10.0  # some height so the unit guess has something to measure
        lines.append(f"{pad}  OFFSET {offset[0]} {offset[1]} {offset[2]}")
        lines.append(f"{pad}  CHANNELS {len(channels[j])} {' '.join(channels[j])}".rstrip())
        children = [c for c in range(n_joints) if parents[c] == j]
        for c in children:
            emit(c, depth + 1)
        if not children:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 -1 0",
                          pad + "  }"])
        lines.append(pad + "}")

    emit(0, 0)
    frames = draw(st.integers(1, 5))
    width = sum(len(c) for c in channels)
    frame_time = draw(st.sampled_from([".0083333", "0.0333", "1"]))
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time}"]
    for _ in range(frames):
        lines.append(" ".join(str(draw(number)) for _ in range(width)))
    return "\n".join(lines) + "\n", n_joints, frames


@FUZZ
@given(case=bvh_files())
def test_generated_bvh(folder, case):
    text, n_joints, frames = case
    path = folder / "g.bvh"
    path.write_text(text)
    try:
        motion = load_motion(path)
    except MocapFormatError as exc:  # only a skeleton with no height may be refused
        record("parsers", "input_error")
        assert "no height" in str(exc) and exc.line is not None
        return
    except Exception:
        record("parsers", "traceback")
        raise
    record("parsers", "motion")
    _assert_valid(motion)
    assert motion.n_frames == frames
    assert sum(1 for n in motion.skeleton.names if not n.endswith("_end")) == n_joints

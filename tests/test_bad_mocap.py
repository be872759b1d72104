"""Bad mocap input raises MocapFormatError naming the file and line; the CLI exits 2 in one line."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from gpdmgraph import datasets
from gpdmgraph.cli import main
from gpdmgraph.errors import MocapFormatError
from gpdmgraph.motion import load_motion
from gpdmgraph.motion.asf_amc import parse_amc, parse_asf
from gpdmgraph.motion.bvh import parse_bvh

CMU = datasets.DATA_DIR / "cmu"


def _amc_with(tmp_path: Path, edit) -> Path:
    shutil.copy(CMU / "07.asf", tmp_path / "07.asf")
    lines = (CMU / "07_01.amc").read_text().splitlines()
    target = tmp_path / "07_01.amc"
    target.write_text("\n".join(edit(lines)) + "\n")
    return target


def _expect(path: Path, fragment: str, line: int | None = None) -> MocapFormatError:
    with pytest.raises(MocapFormatError) as info:
        load_motion(path)
    message = str(info.value)
    assert str(path) in message and fragment in message
    if line is not None:
        assert info.value.line == line and f":{line}:" in message
    return info.value


def test_truncated_amc(tmp_path):
    path = _amc_with(tmp_path, lambda lines: lines[:-10])
    _expect(path, "incomplete")


def test_wrong_number_of_values(tmp_path):
    # line 5 is "root ..." of frame 1; give upperback (line 7) a fourth value
    path = _amc_with(tmp_path, lambda lines: lines[:6] + [lines[6] + " 1.0"] + lines[7:])
    _expect(path, "has 4 values", line=7)


def test_unknown_bone(tmp_path):
    path = _amc_with(tmp_path, lambda lines: lines[:6] + ["tail 1 2 3"] + lines[7:])
    _expect(path, "'tail'", line=7)


def test_non_numeric_value(tmp_path):
    path = _amc_with(tmp_path, lambda lines: lines[:7] + ["upperback 1 x 3"] + lines[8:])
    _expect(path, "'x' is not a number", line=8)


def test_nan_value(tmp_path):
    path = _amc_with(tmp_path, lambda lines: lines[:7] + ["upperback 1 nan 3"] + lines[8:])
    _expect(path, "not finite", line=8)


def test_asf_without_the_bone_an_amc_names(tmp_path):
    asf = (CMU / "07.asf").read_text()
    # drop the lowerback bone from the skeleton (and from the hierarchy)
    start = asf.index("name lowerback")
    begin = asf.rindex("begin", 0, start)
    end = asf.index("end", start) + 3
    asf = asf[:begin] + asf[end:]
    asf = asf.replace("root lhipjoint rhipjoint lowerback", "root lhipjoint rhipjoint")
    asf = asf.replace("lowerback upperback", "root upperback")
    (tmp_path / "07.asf").write_text(asf)
    shutil.copy(CMU / "07_01.amc", tmp_path / "07_01.amc")
    _expect(tmp_path / "07_01.amc", "'lowerback'", line=6)


def test_bvh_without_motion(tmp_path):
    text = (CMU / "131_01.bvh").read_text()
    path = tmp_path / "cut.bvh"
    path.write_text(text[: text.index("MOTION")])
    _expect(path, "no MOTION")


def test_bvh_frame_with_missing_values(tmp_path):
    lines = (CMU / "131_01.bvh").read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 3
    lines[at] = " ".join(lines[at].split()[:-2])
    path = tmp_path / "short.bvh"
    path.write_text("\n".join(lines))
    _expect(path, "94 values", line=at + 1)


@pytest.mark.parametrize("suffix", [".amc", ".bvh"])
def test_empty_file(tmp_path, suffix):
    shutil.copy(CMU / "07.asf", tmp_path / "07.asf")
    path = tmp_path / f"07_09{suffix}"
    path.write_text("  \n")
    _expect(path, "empty")


def test_empty_skeleton_file(tmp_path):
    amc = _amc_with(tmp_path, lambda lines: lines)
    (tmp_path / "07.asf").write_text("")
    with pytest.raises(MocapFormatError, match="07.asf:1: file is empty"):
        load_motion(amc)


def test_cli_prints_one_line_and_exits_2(tmp_path, capsys):
    path = _amc_with(tmp_path, lambda lines: lines[:7] + ["upperback 1 x 3"] + lines[8:])
    status = main(["info", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert len(err) == 1 and "07_01.amc:8" in err[0] and "Traceback" not in err[0]


def test_cli_info_json(capsys):
    import json

    assert main(["info", str(CMU / "07_01.amc"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["frames"] == 316 and result["fps"] == 120
    assert result["duration_s"] == pytest.approx(316 / 120, abs=1e-3)
    assert result["bones"] == 30 and result["channels"] > 50
    assert 1.2 < result["mean_speed_m_s"] < 1.5


def test_a_head_is_parsed_alone_and_a_whole_file_as_before(tmp_path):
    """``head_bytes`` (the app's bounded check of an upload) parses a file's start: the frames
    whole in it, not whether the rest is there; a file shorter than it is read as a whole."""
    bvh, amc, asf = CMU / "131_01.bvh", CMU / "07_01.amc", parse_asf(CMU / "07.asf")
    whole = parse_bvh(bvh)
    assert parse_bvh(bvh, head_bytes=bvh.stat().st_size).n_frames == whole.n_frames
    head = 100_000
    first = bvh.read_bytes()[:head]
    rows = first[first.index(b"Frame Time:"):].count(b"\n") - 1  # the last one is cut
    motion = parse_bvh(bvh, head_bytes=head)
    assert 0 < motion.n_frames == rows < whole.n_frames
    assert (motion.rotations == whole.rotations[:rows]).all()
    begun = [line for line in amc.read_bytes()[:head].split(b"\n")[:-1] if line.isdigit()]
    motion = parse_amc(amc, asf, head_bytes=head)
    assert motion.n_frames == len(begun) - 1 > 0  # the last one begun may go on past the head
    assert (motion.root_positions == parse_amc(amc, asf).root_positions[:motion.n_frames]).all()
    for path, parse, says in [
            (CMU / "07.asf", parse_asf, "it goes on past 300 bytes: too long for an ASF skeleton"),
            (bvh, parse_bvh, "no MOTION in its first 300 bytes: not a BVH file"),
            (amc, lambda p, head_bytes: parse_amc(p, asf, head_bytes=head_bytes),
             "no whole frame in its first 300 bytes")]:
        with pytest.raises(MocapFormatError, match=says):
            parse(path, head_bytes=300)

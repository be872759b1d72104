"""A mocap file cut short says what is missing and where the file ends (file, line): a BVH cut
inside its HIERARCHY said "no HIERARCHY with a ROOT: not a BVH file" or "no MOTION section (file
truncated after the hierarchy?)", one cut in its frames "Frames says 994 but only 97 frame lines
follow"; an ASF cut before its bones said "not an ASF file", one cut in its :hierarchy named a
bone "not in the :hierarchy"; an AMC cut in its header said "not an AMC file". Line numbers
were one past the file's last line."""

from __future__ import annotations

from pathlib import Path

import pytest

from gpdmgraph import datasets
from gpdmgraph.errors import MocapFormatError
from gpdmgraph.motion.asf_amc import parse_amc, parse_asf
from gpdmgraph.motion.bvh import parse_bvh

BVH = datasets.path("bvh")  # CMU 131_01: HIERARCHY on line 1, MOTION on line 185, 994 frames
AMC = datasets.path("07_01")
ASF = AMC.with_name("07.asf")  # :root on line 12, :bonedata 17, :hierarchy 312


def _cut(source: Path, keep: int, folder: Path) -> Path:
    path = folder / f"cut{keep}{source.suffix}"
    path.write_text("".join(source.read_text().splitlines(keepends=True)[:keep]))
    return path


def _message(parse, path: Path) -> str:
    with pytest.raises(MocapFormatError) as caught:
        parse(path)
    text = str(caught.value)
    assert text.startswith(f"{path}:"), text
    return text.removeprefix(f"{path}:")


@pytest.mark.parametrize("keep, said", [
    (1, "1: the file ends at line 1 after HIERARCHY, before its ROOT (truncated?)"),
    (2, "2: the file ends at line 2 after ROOT Hips, before its '{' (truncated?)"),
    (5, "5: the file ends at line 5 inside the joint Hips, before MOTION (truncated?)"),
    (12, "12: the file ends at line 12 inside the joint LeftHip (Hips > LHipJoint > LeftHip), "
         "before MOTION (truncated?)"),
    (184, "184: the file ends at line 184 after the hierarchy: no MOTION section "
          "(truncated?)"),
    (185, "185: the file ends at line 185 after MOTION, before 'Frames: N' (truncated?)"),
    (186, "186: the file ends at line 186 after 'Frames:', before 'Frame Time: s' "
          "(truncated?)"),
    (284, "284: MOTION says 994 frames, the file has 97: it ends at line 284 (truncated?)"),
])
def test_a_bvh_cut_short_says_where_it_ends(tmp_path, keep, said) -> None:
    assert _message(parse_bvh, _cut(BVH, keep, tmp_path)) == said


def test_a_bvh_cut_inside_an_end_site_or_a_frame_line(tmp_path) -> None:
    lines = BVH.read_text().splitlines(keepends=True)
    end_site = next(i for i, line in enumerate(lines) if "End Site" in line)
    path = tmp_path / "site.bvh"
    path.write_text("".join(lines[:end_site + 2]))  # "End Site" and its "{"
    assert _message(parse_bvh, path) == (
        f"{end_site + 2}: the file ends at line {end_site + 2} inside the End Site of "
        "LeftToe (Hips > LHipJoint > LeftHip > LeftKnee > LeftAnkle > LeftToe > End Site), "
        "before MOTION (truncated?)")
    path = tmp_path / "frame.bvh"
    frames_line = next(i for i, line in enumerate(lines) if line.startswith("Frames:"))
    lines[frames_line] = "Frames: 3\n"
    path.write_text("".join(lines[:frames_line + 4]) + lines[frames_line + 4][:30])
    assert _message(parse_bvh, path) == (
        "190: frame 3 has 4 values, the hierarchy has 96 channels (the file ends there: cut "
        "short?)")
    text = BVH.read_text()  # a '}' too few: MOTION while a joint is open
    close = text.rindex("}", 0, text.index("MOTION"))
    path.write_text(text[:close] + text[close + 1:])
    assert _message(parse_bvh, path) == (
        "185: MOTION comes while the joint Hips is still open (Hips): a '}' is missing")


@pytest.mark.parametrize("keep, said", [
    (13, "13: the file ends at line 13 in :root, before :bonedata (truncated?)"),
    (17, "17: the file ends at line 17 in :bonedata, before its first bone (truncated?)"),
    (21, "21: the file ends at line 21 inside the bone 'lhipjoint' (begun at line 18), before "
         "its 'end' (truncated?)"),
    (312, "312: the file ends at line 312 inside :hierarchy, before its 'end' (truncated?): "
          "bone 'lhipjoint' has no parent yet"),
    (311, "311: the file ends at line 311 after :bonedata, before :hierarchy (truncated?)"),
])
def test_an_asf_cut_short_says_where_it_ends(tmp_path, keep, said) -> None:
    assert _message(parse_asf, _cut(ASF, keep, tmp_path)) == said


@pytest.mark.parametrize("keep, said", [
    (3, "3: the file ends at line 3 after its header, before the first frame (truncated?)"),
    (500, "500: the file ends at line 500 inside frame 17, which is incomplete (begun at line "
          "484; missing lfemur, ltibia, lfoot, ...): truncated?"),
])
def test_an_amc_cut_short_says_where_it_ends(tmp_path, keep, said) -> None:
    skeleton = parse_asf(ASF)
    assert _message(lambda p: parse_amc(p, skeleton), _cut(AMC, keep, tmp_path)) == said


def test_whole_files_still_read() -> None:
    assert parse_bvh(BVH).n_frames == 994
    assert parse_amc(AMC, parse_asf(ASF)).n_frames == 316

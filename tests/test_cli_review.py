"""What a new user met on the command line (the review of 2026-12-21): an ``--out`` the system
refuses to make, a model file given where a run is asked for, and help that named other takes
than the demo uses. Each is one line on stderr with status 2 (or help that says what runs)."""

from __future__ import annotations

import io
import threading
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from app_fixtures import free_port

from gpdmgraph import datasets
from gpdmgraph.cli import build_parser, main

LIMIT_S = 20.0


def _run(argv: list[str]) -> tuple[int | str | None, str]:
    """``main(argv)`` on a thread: (status, or None when it did not return in time; stderr)."""
    err, result = io.StringIO(), {}

    def target() -> None:
        with redirect_stdout(io.StringIO()), redirect_stderr(err):
            try:
                result["status"] = main(argv)
            except BaseException as exc:  # noqa: BLE001 - a traceback is the failure
                result["status"] = f"raised {type(exc).__name__}: {exc}"

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(LIMIT_S)
    return result.get("status"), err.getvalue()


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
@pytest.mark.parametrize("argv", [
    ["experiment", "reconstruction", "--protocols", "walking", "--out", "/proc/gpdmgraph-x"],
    ["experiment", "tracking", "--seeds", "1", "--out", "/proc/gpdmgraph-x"],
    ["render", "07_05", "--frames", "1:3", "--out", "/proc/gpdmgraph-x"],
], ids=["reconstruction", "tracking", "render"])
def test_an_out_folder_the_system_refuses_is_one_line(argv: list[str]) -> None:
    # /proc passes every permission check (root may write there) but no folder can be made in
    # it, as on a read-only disk: the mkdir's OSError was a traceback
    status, err = _run(argv)
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1, (status, err)
    assert lines[0] == (f"gpdmgraph {argv[0]}: error: --out cannot be written: "
                        "/proc/gpdmgraph-x: No such file or directory")


@pytest.fixture()
def not_a_run(tmp_path: Path) -> Path:
    """A model-like .npz: a file that exists and is not a run."""
    path = tmp_path / "walking.gpdmgraph.npz"
    np.savez(path, header=np.array("{}"))
    return path


def test_evaluate_names_the_file_given_when_it_is_not_a_run(not_a_run: Path) -> None:
    status, err = _run(["evaluate", str(not_a_run)])
    assert status == 2, (status, err)
    # it said "walking.gpdmgraph.run.npz: run file does not exist", a file never named
    assert err.strip() == (f"gpdmgraph evaluate: error: {not_a_run}: is not a run file (a run "
                           "is NAME.run.npz, written by 'gpdmgraph track', with NAME.run.json "
                           "beside it)")


def test_serve_starts_nothing_on_a_file_that_is_not_a_run(not_a_run: Path,
                                                          tmp_path: Path) -> None:
    # it started both servers and listed a run "walking.gpdmg" whose error named another file
    status, err = _run(["serve", str(not_a_run), "--data", str(tmp_path / "data"), "--port",
                        str(free_port())])
    assert status == 2, (status, err)
    assert err.strip().endswith(f"{not_a_run}: is not a run file (a run is NAME.run.npz, "
                                "written by 'gpdmgraph track', with NAME.run.json beside it)")


NOT_RUNS = {  # what a user may give as a run, and what they are told
    "a folder": (None, "is a folder, not a run file (a run is NAME.run.npz"),
    "an empty file": (b"", "run file is empty (a run is NAME.run.npz"),
    "a text file": (b"frame,error\n1,20\n", "not a run file: not an npz archive"),
    "a pickle": (b"\x80\x04K\x01.", "not a run file: it holds pickled objects"),
}


@pytest.mark.parametrize("case", sorted(NOT_RUNS))
def test_evaluate_says_what_a_file_that_is_no_run_is(case: str, tmp_path: Path) -> None:
    """Before, a folder was read as FOLDER.run.npz ("run file does not exist", a file never
    named), and a text file "truncated or corrupt (it holds pickled objects ...)"."""
    content, says = NOT_RUNS[case]
    path = tmp_path / ("runs" if content is None else "walk.run.npz")
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    status, err = _run(["evaluate", str(path)])
    assert status == 2, (status, err)
    assert err.strip().startswith(f"gpdmgraph evaluate: error: {path}: {says}"), err
    assert "truncated" not in err and len(err.strip().splitlines()) == 1


def test_serve_starts_nothing_on_a_damaged_run(tmp_path: Path) -> None:
    run = tmp_path / "walk.run.npz"
    run.write_bytes(b"PK\x03\x04 not a whole zip")
    status, err = _run(["serve", str(run), "--data", str(tmp_path / "data"), "--port",
                        str(free_port())])
    assert status == 2, (status, err)
    assert err.startswith(f"gpdmgraph serve: error: {run}: run file is truncated or corrupt")
    assert len(err.strip().splitlines()) == 1


def test_a_demo_made_again_says_what_it_reused_not_that_learning_took_no_time(
        tmp_path: Path) -> None:
    """The second ``gpdmgraph demo`` uses the model and capture of the first: it printed
    ``"train_seconds": 0.0``, as if learning had taken no time."""
    from gpdmgraph.cli.demo import demo_summary
    from gpdmgraph.demo import make_demo
    from gpdmgraph.graph.segment import SegmentSettings

    small = {"particles": 20, "test_frames": 5,
             "segment_settings": SegmentSettings(max_iter=5, n_rounds=1)}
    first = demo_summary(make_demo(tmp_path / "demo", **small))
    again = demo_summary(make_demo(tmp_path / "demo", **small))
    assert first["train_seconds"] > 0 and first["reused"] == []
    assert again["train_seconds"] is None and again["reused"] == ["model", "capture"]
    assert {k: v for k, v in again.items() if k not in ("train_seconds", "reused", "track_fps")} \
        == {k: v for k, v in first.items() if k not in ("train_seconds", "reused", "track_fps")}


def test_track_help_says_which_methods_need_which_model() -> None:
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices["track"]
    options = {a.dest: " ".join(a.help.split()) for a in sub._actions}
    # it said "a .gpdmgraph.npz model file" and "dynamics (default graph)", and a track without
    # --model was refused with "method 'graph' needs --model"
    assert "needed by every method but truth" in options["model"]
    assert "a --method gpdm one" in options["model"]
    assert "truth (the true poses replayed, a sanity check)" in options["method"]


def test_demo_help_names_the_takes_it_learns_and_tracks() -> None:
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices["demo"]
    text = " ".join(sub.format_help().split())
    # it said "learn ... on CMU 07_01 + 07_02, render ... CMU 07_05 frames 1-150" while the
    # demo learns 07_05 frames 1-138 too and tracks frames 139-258 (README, protocol v2)
    assert "(07_01, 07_02 and 07_05 frames 1-138, CMU, at 60 Hz)" in text
    assert "test capture of the held-back 07_05 frames 139-258" in text
    assert "1-150" not in text


@pytest.mark.parametrize("frames, said", [
    ("5:2", "--frames 5:2: the first frame is after the last"),
    ("0:10", "--frames 0:10: frames are counted from 1"),
    ("-1:4", "--frames must look like A:B (1-based, inclusive), not '-1:4'"),
])
def test_a_frame_range_out_of_order_is_said_so(frames: str, said: str, tmp_path: Path) -> None:
    # "5:2" was told its frames "are outside 1:259", which they are not
    status, err = _run(["render", "07_05", f"--frames={frames}", "--out", str(tmp_path / "b")])
    assert (status, err.strip()) == (2, f"gpdmgraph render: error: {said}")
    assert not (tmp_path / "b").exists()


def test_open_ended_frame_ranges_still_render(tmp_path: Path) -> None:
    assert _run(["render", "07_05", "--frames=257:", "--out", str(tmp_path / "end")])[0] == 0
    assert len(list((tmp_path / "end").glob("*.json"))) >= 2
    assert _run(["render", "07_05", "--frames=:2", "--out", str(tmp_path / "start")])[0] == 0


@pytest.mark.parametrize("argv, command", [
    (["info", "07_05", "--frames", "1:5"], "info"),
    (["experiment", "tracking", "--bogus"], "experiment tracking"),
    (["evaluate", "r.run.npz", "--particles", "5"], "evaluate"),
])
def test_an_option_a_command_does_not_take_points_to_that_commands_help(argv, command) -> None:
    # it said "gpdmgraph: error: ... (see 'gpdmgraph --help')", whose help lists no options
    status, err = _run(argv)
    extras = " ".join(argv[2:])
    assert (status, err.strip()) == (2, f"gpdmgraph {command}: error: unrecognized arguments: "
                                        f"{extras} (see 'gpdmgraph {command} --help')")


class _Terminal(io.StringIO):
    def isatty(self) -> bool:  # tqdm draws only on a terminal
        return True


def test_the_demos_progress_names_each_stage() -> None:
    # the bar said "demo: 52/1000 [68.27it/s]": neither what ran nor in what units
    from gpdmgraph.cli.output import stage_progress

    screen = _Terminal()
    report, close = stage_progress("demo", file=screen)
    report(0.05, "learning the walking graph")
    report(0.45, "rendering")
    report(0.62, "tracking")
    close()
    drawn = [line.strip() for line in screen.getvalue().split("\r") if line.strip()]
    assert any(line.startswith("demo: learning the walking graph:   5%|") for line in drawn)
    assert any(line.startswith("demo: rendering:  45%|") for line in drawn)
    assert any(line.startswith("demo: tracking:  62%|") for line in drawn)
    assert not any("it/s" in line for line in drawn), drawn


def test_a_take_given_twice_is_refused(tmp_path: Path) -> None:
    # "train 07_01 walk" learned 07_01 twice (walk is its short name), without a word
    out = tmp_path / "m.gpdmgraph.npz"
    status, err = _run(["train", "07_01", "walk", "--method", "gpdm", "--out", str(out)])
    path = datasets.path("07_01")
    assert (status, err.strip()) == (2, f"gpdmgraph train: error: 07_01 and walk are the same "
                                        f"take ({path}); give each take once")
    assert not out.exists()


def test_the_demos_progress_is_quiet_off_a_terminal() -> None:
    # a disabled bar has no .desc: the demo failed with an AttributeError when its stderr was
    # not a terminal (./scripts/demo --no-serve --json > file 2>&1)
    from gpdmgraph.cli.output import stage_progress

    file = io.StringIO()
    report, close = stage_progress("demo", file=file)
    report(0.0, "learning the walking graph")
    report(0.5, "tracking")
    close()
    assert file.getvalue() == ""


def test_frames_past_the_end_say_they_are_counted_at_the_resampled_rate(tmp_path) -> None:
    # 'gpdmgraph info 07_05' says 517 frames at 120 fps, and 'render 07_05 --frames 300:400'
    # said they "are outside 1:259" with no word of the rate they are counted at
    status, err = _run(["render", "07_05", "--frames", "300:400", "--out", str(tmp_path / "b")])
    assert (status, err.strip()) == (2, (
        f"gpdmgraph render: error: {datasets.path('07_05')}: frames 300:400 are outside 1:259, "
        "counted at --fps 60 (the file has 517 frames at 120 fps)"))
    status, err = _run(["render", "07_05", "--fps", "120", "--frames", "600:700", "--out",
                        str(tmp_path / "c")])
    assert (status, err.strip()) == (2, (
        f"gpdmgraph render: error: {datasets.path('07_05')}: frames 600:700 are outside 1:517"))
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()


def test_a_mistyped_short_name_lists_the_bundled_motions() -> None:
    # it said "nope: file not found", as if a file had been asked for
    status, err = _run(["info", "07-01"])
    assert (status, err.strip()) == (2, (
        "gpdmgraph info: error: '07-01' is neither a mocap file nor a bundled motion (bundled: "
        f"{', '.join(datasets.names())})"))
    assert "07_01, 07_02, 07_05" in err
    status, err = _run(["info", "missing.bvh"])  # a file's name: that file is missing
    assert (status, err.strip()) == (2, "gpdmgraph info: error: missing.bvh: file not found")

"""``--out`` in a folder that does not exist: the command makes the missing folders and says
so in one line on stderr; when it fails, it leaves none of them behind; ``--help`` says so."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gpdmgraph.cli import PIPE_CLOSED, build_parser, main


def test_missing_folders_above_out_are_made_and_said(tmp_path: Path, capsys) -> None:
    out = tmp_path / "captures" / "walks" / "b"
    assert main(["render", "07_05", "--frames", "1:3", "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"gpdmgraph render: made folder {tmp_path / 'captures'} for --out "
                   "(it did not exist)"]
    assert (out / "camera.json").is_file() and (out / "video.mp4").is_file()
    # the folders exist now: nothing more to say
    assert main(["render", "07_05", "--frames", "1:3", "--out", str(out.with_name("c"))]) == 0
    assert capsys.readouterr().err == ""


def test_a_failed_command_leaves_no_folder_it_made(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "nope.bvh"
    status = main(["train", str(missing), "--method", "gpdm", "--out",
                   str(tmp_path / "models" / "new" / "m.gpdmgraph.npz")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "nope.bvh" in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["train", "track", "render"])
def test_help_says_missing_folders_are_made(command: str) -> None:
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices[command]
    out = next(a for a in sub._actions if "--out" in a.option_strings)
    assert "missing folders above it are made" in out.help


def test_an_output_already_there_is_kept_unless_overwrite_is_given(tmp_path: Path, capsys):
    """A bundle, model or run at --out is refused before anything runs (a bundle rendered
    again under a run left the run on another video); --overwrite replaces it."""
    bundle = tmp_path / "walk-test"
    assert main(["render", "07_05", "--frames", "1:3", "--out", str(bundle)]) == 0
    video = (bundle / "video.mp4").read_bytes()
    capsys.readouterr()
    assert main(["render", "07_05", "--frames", "1:5", "--out", str(bundle)]) == 2
    assert capsys.readouterr().err == (f"gpdmgraph render: error: {bundle}: --out exists; give "
                                       "--overwrite to replace it\n")  # the path once
    assert (bundle / "video.mp4").read_bytes() == video
    assert main(["render", "07_05", "--frames", "1:5", "--out", str(bundle), "--overwrite"]) == 0
    assert (bundle / "video.mp4").read_bytes() != video

    model = tmp_path / "walk.gpdmgraph.npz"
    model.write_bytes(b"kept")
    run = tmp_path / "walk"
    (tmp_path / "walk.run.json").write_text("{}")
    for argv, there in ((["train", "07_01", "--method", "graph", "--out", str(model)], model),
                        (["track", str(bundle), "--model", str(model), "--out", str(run)],
                         tmp_path / "walk.run.json")):
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.endswith(f": error: {there}: --out exists; give --overwrite to replace "
                            "it\n"), err
    assert model.read_bytes() == b"kept"
    assert (tmp_path / "walk.run.json").read_text() == "{}"


@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_a_reader_that_closes_stdout_early_gets_no_traceback(json_flag: list[str]) -> None:
    """``gpdmgraph info 07_01 | head -1``: the reader goes before the result is written. Before,
    a BrokenPipeError traceback (or Python's "Exception ignored ... BrokenPipeError" at exit);
    now nothing on stderr and the status of a program ended by SIGPIPE."""
    process = subprocess.Popen([sys.executable, "-m", "gpdmgraph.cli", "info", "07_01",
                                *json_flag], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               stdin=subprocess.DEVNULL)
    process.stdout.close()  # long before the command has imported anything
    err = process.stderr.read().decode()
    assert process.wait(timeout=60) == PIPE_CLOSED, err
    assert err == ""

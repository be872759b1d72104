"""A table of bad command-line inputs: every one exits 2 with one line on stderr, quickly.

It covers every class of issue #14: mocap headers with missing or absurd numbers, damaged
run, camera, meta, truth and model files, out-of-range flags (negative seeds, NaN, infinity,
zero), outputs that cannot be written, and ``serve`` with bad ports and hosts. A case fails on a
traceback, on exit 0 (a silent acceptance), on more than one stderr line, or when it takes longer
than its time limit (a hang). Most cases run in-process through ``gpdmgraph.cli.main``; the
``serve`` start-up ones also run as real processes.
"""

from __future__ import annotations

import io
import json
import shutil
import socket
import subprocess
import sys
import threading
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from fuzzcount import record

from gpdmgraph import datasets
from gpdmgraph.cli import main
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.track.capture import render_motion

CMU = datasets.DATA_DIR / "cmu"
LIMIT_S = 10.0
"""Longest a bad input may take to be refused (in-process; loading a model file is included)."""


def _run(argv: list[str], limit_s: float = LIMIT_S) -> tuple[int | None, str, str, float]:
    """``main(argv)`` on a thread with captured output: (status or None if it hung, stdout,
    stderr, seconds)."""
    out, err = io.StringIO(), io.StringIO()
    result: dict = {}

    def target() -> None:
        with redirect_stdout(out), redirect_stderr(err):
            try:
                result["status"] = main(argv)
            except BaseException as exc:  # noqa: BLE001 - a traceback is what we look for
                import traceback

                err.write("Traceback (most recent call last):\n" + traceback.format_exc())
                result["status"] = f"raised {type(exc).__name__}"

    start = time.perf_counter()
    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(limit_s)
    return result.get("status"), out.getvalue(), err.getvalue(), time.perf_counter() - start


def _assert_refused(argv: list[str], fragment: str = "", limit_s: float = LIMIT_S) -> str:
    status, out, err, seconds = _run(argv, limit_s)
    if status is None:
        record("cli", "hang")
        pytest.fail(f"hung for more than {limit_s} s: {argv}")
    if "Traceback" in err or not isinstance(status, int):
        record("cli", "traceback")
        pytest.fail(f"traceback for {argv}:\n{err}")
    if status == 0:
        record("cli", "silent")
        pytest.fail(f"accepted silently (exit 0) {argv}:\n{out}")
    lines = err.strip().splitlines()
    assert status == 2, (status, err)
    assert len(lines) == 1, err
    assert "error:" in lines[0] and fragment in lines[0], lines[0]
    assert not out.strip(), out
    assert seconds < limit_s
    record("cli", "exit_2")
    return lines[0]


# ---- files the cases start from --------------------------------------------------------------

@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, Path]:
    """A small model, capture bundle and run, made once, and a folder for damaged copies."""
    root = tmp_path_factory.mktemp("bad_inputs")
    motion = datasets.protocol("walking").test_motion().select(1, 12)
    bundle = render_motion(motion, root / "bundle", seed=1, spec=FeatureSpec.fit([motion]))
    model = root / "m.gpdmgraph.npz"
    sink = io.StringIO()
    with redirect_stdout(sink), redirect_stderr(sink):
        assert main(["train", "07_01", "--frames", "1:40", "--method", "gpdm", "--iterations",
                     "3", "--out", str(model)]) == 0
        assert main(["track", str(bundle), "--method", "truth", "--particles", "10",
                     "--out", str(root / "run")]) == 0
    return {"root": root, "bundle": bundle, "model": model, "run": root / "run.run.npz"}


def _text_edit(source: Path, target: Path, edit) -> Path:
    lines = source.read_text().splitlines()
    target.write_text("\n".join(edit(lines)) + "\n")
    return target


def _replace_line(prefix: str, new: str):
    def edit(lines: list[str]) -> list[str]:
        at = next(i for i, line in enumerate(lines) if line.strip().startswith(prefix))
        return lines[:at] + [new] + lines[at + 1:]
    return edit


def _bvh(tmp: Path, prefix: str, new: str) -> Path:
    return _text_edit(CMU / "131_01.bvh", tmp / "x.bvh", _replace_line(prefix, new))


def _asf(tmp: Path, prefix: str, new: str) -> Path:
    shutil.copy(CMU / "07_01.amc", tmp / "07_01.amc")
    _text_edit(CMU / "07.asf", tmp / "07.asf", _replace_line(prefix, new))
    return tmp / "07_01.amc"


MOCAP_CASES = {
    "bvh CHANNELS without a count": (lambda t: _bvh(t, "CHANNELS 6", "CHANNELS"), "x.bvh:5"),
    "bvh Frames: without a value": (lambda t: _bvh(t, "Frames:", "Frames:"), "x.bvh:186"),
    "bvh Frame Time: without a value": (lambda t: _bvh(t, "Frame Time:", "Frame Time:"),
                                        "x.bvh:187"),
    "bvh Frames: -1": (lambda t: _bvh(t, "Frames:", "Frames: -1"), "x.bvh:186"),
    "bvh Frames: 1.5": (lambda t: _bvh(t, "Frames:", "Frames: 1.5"), "x.bvh:186"),
    "bvh Frame Time: 1e300": (lambda t: _bvh(t, "Frame Time:", "Frame Time: 1e300"),
                              "x.bvh:187"),
    "bvh Frame Time: 1e-320": (lambda t: _bvh(t, "Frame Time:", "Frame Time: 1e-320"),
                               "x.bvh:187"),
    "bvh Frame Time: 0": (lambda t: _bvh(t, "Frame Time:", "Frame Time: 0"), "x.bvh:187"),
    "asf units length without a value": (lambda t: _asf(t, "length 0.45", "  length"),
                                         "07.asf:"),
    "asf name without a value": (lambda t: _asf(t, "name lhipjoint", "  name"), "07.asf:"),
    "asf bone length without a value": (lambda t: _asf(t, "length 2.68184", "  length"),
                                        "07.asf:"),
    "asf root orientation with two values": (
        lambda t: _asf(t, "orientation", "  orientation 0 0"), "07.asf:"),
    "asf direction with two values": (lambda t: _asf(t, "direction", "  direction 1 0"),
                                      "07.asf:"),
    "asf direction with four values": (lambda t: _asf(t, "direction", "  direction 1 0 0 0"),
                                       "07.asf:"),
    "asf units length 1e-300": (lambda t: _asf(t, "length 0.45", "  length 1e-300"),
                                "07.asf:"),
    "asf units length 0": (lambda t: _asf(t, "length 0.45", "  length 0"), "07.asf:"),
    "mocap file is binary": (lambda t: (t / "b.bvh").write_bytes(b"\x00\xff" * 50) and
                             t / "b.bvh", "b.bvh:1"),
    "mocap path is a folder": (lambda t: (t / "d.bvh").mkdir() or t / "d.bvh", "d.bvh"),
    "mocap file is missing": (lambda t: t / "missing.amc", "missing.amc"),
    "unknown mocap format": (lambda t: (t / "a.txt").write_text("x") and t / "a.txt",
                             "unknown mocap format"),
}


@pytest.mark.parametrize("case", sorted(MOCAP_CASES))
@pytest.mark.parametrize("command", ["info", "train", "render"])
def test_bad_mocap_file(case, command, tmp_path):
    make, fragment = MOCAP_CASES[case]
    path = make(tmp_path)
    extra = {"info": ["--json"], "train": ["--method", "gpdm", "--out", str(tmp_path / "m")],
             "render": ["--out", str(tmp_path / "b")]}[command]
    line = _assert_refused([command, str(path), *extra], fragment)
    if fragment.endswith(":"):  # an ASF case: the message names the ASF's line
        assert any(c.isdigit() for c in line.split("07.asf:")[1][:4]), line


# ---- damaged model, bundle and run files ------------------------------------------------------

def _model_with(good: dict, tmp: Path, **changes) -> Path:
    with np.load(good["model"]) as data:
        arrays = {k: data[k] for k in data.files}
    for key, value in changes.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value(arrays[key]) if callable(value) else value
    path = tmp / "bad.gpdmgraph.npz"
    np.savez(path, **arrays)
    return path


MODEL_CASES = {
    "string array": dict(gpdm0_Z=lambda a: a.astype(str)),
    "2-D sequence lengths": dict(gpdm0_sequence_lengths=np.array([[20, 20]])),
    "bad skeleton parents": dict(features_skeleton_parents=lambda a: a[::-1].copy()),
    "parent after its child": dict(features_skeleton_parents=lambda a: np.r_[-1, a[1:] + 5]),
    "zero scale": dict(gpdm0_scale=lambda a: np.zeros_like(a)),
    "huge log_alpha": dict(gpdm0_log_alpha=lambda a: a + 1e6),
    "W = 0": dict(gpdm0_W=lambda a: np.zeros_like(a)),
    "NaN latent points": dict(gpdm0_Z=lambda a: a * np.nan),
    "header not JSON": dict(header=np.array("{not json")),
    "header n_spaces true": dict(header=lambda a: np.array(
        json.dumps({**json.loads(str(a)), "n_spaces": True}))),
    "settings NaN": dict(header=lambda a: np.array(json.dumps({**json.loads(str(a)), "settings": {
        **json.loads(str(a))["settings"], "jump_rate": "NaN"}}))),
    "missing W": dict(gpdm0_W=None),
}


@pytest.mark.parametrize("case", sorted(MODEL_CASES))
@pytest.mark.parametrize("command", ["inspect", "track"])
def test_bad_model_file(case, command, good, tmp_path):
    path = _model_with(good, tmp_path, **MODEL_CASES[case])
    argv = ["inspect", str(path), "--json"] if command == "inspect" else [
        "track", str(good["bundle"]), "--model", str(path), "--method", "gpdm", "--particles",
        "10", "--out", str(tmp_path / "r"), "--json"]
    _assert_refused(argv, "bad.gpdmgraph.npz")


PICKLED = b"\x80\x04\x95\x0a\x00\x00\x00\x00\x00\x00\x00}\x94\x8c\x01Z\x94K\x01s."
"""The bytes of a pickled dict {"Z": 1} (protocol 4), written out so that the tests, too,
never need the pickle module: a file a user might give where an npz belongs."""

NOT_MODELS = {  # what a user may give as --model or to inspect, and what they are told
    "a folder": (None, "is a folder, not a model file (a model is NAME.gpdmgraph.npz"),
    "no such file": (b"", "model file does not exist"),
    "an empty file": (b"", "model file is empty"),
    "a BVH file": (b"HIERARCHY\nROOT Hips\n", "not a model file: not an npz archive"),
    "a pickle": (PICKLED, "not a model file: it holds pickled objects"),
}


@pytest.mark.parametrize("case", sorted(NOT_MODELS))
@pytest.mark.parametrize("command", ["inspect", "track"])
def test_a_file_that_is_no_model_is_named_as_such(case, command, good, tmp_path):
    """Before, each of these was "cannot read model file: truncated or corrupt" (numpy's
    error in brackets), and a BVH file "holds pickled objects" (numpy reads any file that is
    not an npz archive as a pickle)."""
    content, says = NOT_MODELS[case]
    path = tmp_path / "m.gpdmgraph.npz"
    if content is None:
        path.mkdir()
    elif case != "no such file":
        path.write_bytes(content)
    argv = ["inspect", str(path), "--json"] if command == "inspect" else [
        "track", str(good["bundle"]), "--model", str(path), "--method", "gpdm", "--particles",
        "10", "--out", str(tmp_path / "r"), "--json"]
    line = _assert_refused(argv, f"{path}: {says}")
    assert "truncated" not in line


def _bundle_with(good: dict, tmp: Path, name: str, content: bytes | None) -> Path:
    folder = tmp / "bundle"
    shutil.copytree(good["bundle"], folder)
    if content is None:
        (folder / name).unlink()
    else:
        (folder / name).write_bytes(content)
    return folder


BUNDLE_CASES = {
    "binary camera.json": ("camera.json", bytes(range(256)) * 4),
    "camera.json of 100000 [": ("camera.json", b"[" * 100_000),
    "camera.json with NaN": ("camera.json", b'{"width": NaN}'),
    "camera.json with width true": ("camera.json", None),
    "binary meta.json": ("meta.json", b"\xff\xfe\x00\x01" * 100),
    "meta.json a list": ("meta.json", b"[1, 2]"),
    "truncated truth.npz": ("truth.npz", None),
    "truth.npz not a zip": ("truth.npz", b"PK\x03\x04 garbage"),
    "no video.mp4": ("video.mp4", None),
    "video.mp4 not a video": ("video.mp4", b"\x00" * 1000),
}


@pytest.mark.parametrize("case", sorted(BUNDLE_CASES))
def test_bad_bundle(case, good, tmp_path):
    name, content = BUNDLE_CASES[case]
    if case == "truncated truth.npz":
        content = (good["bundle"] / "truth.npz").read_bytes()[:2000]
    if case == "camera.json with width true":
        camera = json.loads((good["bundle"] / "camera.json").read_text())
        content = json.dumps({**camera, "width": True}).encode()
    folder = _bundle_with(good, tmp_path, name, content)
    _assert_refused(["track", str(folder), "--method", "truth", "--particles", "10", "--out",
                     str(tmp_path / "r")], name)


NOT_TRUTH = {  # a truth.npz that is no npz archive, and what the user is told
    "a text file": (b"hello\n", "truth.npz: truth is not an npz archive"),
    "a pickle": (PICKLED, "truth.npz: truth holds pickled objects"),
    "an empty file": (b"", "truth.npz: truth is empty, not an npz archive"),
}


@pytest.mark.parametrize("case", sorted(NOT_TRUTH))
def test_a_truth_that_is_no_npz_archive_is_named_as_such(case, good, tmp_path):
    """Before, a text or pickled truth.npz got numpy's words: "cannot read truth: truncated or
    corrupt (This file contains pickled (object) data. If you trust the file you can load it
    unsafely ...)", advice to load it unsafely."""
    content, says = NOT_TRUTH[case]
    folder = _bundle_with(good, tmp_path, "truth.npz", content)
    line = _assert_refused(["track", str(folder), "--method", "truth", "--particles", "10",
                            "--out", str(tmp_path / "r")], says)
    assert "unsafely" not in line and "truncated" not in line


def _run_with(good: dict, tmp: Path, header: dict | None = None, **arrays) -> Path:
    with np.load(good["run"]) as data:
        content = {k: data[k] for k in data.files}
    if header is not None:
        content["header"] = np.array(json.dumps({**json.loads(str(content["header"])),
                                                 **header}))
    content.update(arrays)
    path = tmp / "bad.run.npz"
    np.savez(path, **content)
    return path


RUN_CASES = {
    "frames abc": dict(header={"frames": "abc"}),
    "frames true": dict(header={"frames": True}),
    "frames -3": dict(header={"frames": -3}),
    "particles 1e400": dict(header={"particles": 10**400}),
    "bundle not text": dict(header={"bundle": 5}),
    "negative particles_space": dict(particles_space=lambda a: a - 5),
    "NaN weights": dict(particles_weight=lambda a: a * np.nan),
    "string ess": dict(ess=lambda a: a.astype(str)),
}


@pytest.mark.parametrize("case", sorted(RUN_CASES))
def test_bad_run_file(case, good, tmp_path):
    spec = dict(RUN_CASES[case])
    header = spec.pop("header", None)
    with np.load(good["run"]) as data:
        arrays = {k: (v(data[k]) if callable(v) else v) for k, v in spec.items()}
    path = _run_with(good, tmp_path, header, **arrays)
    _assert_refused(["evaluate", str(path), "--json"], "bad.run.npz")


def test_truncated_and_binary_run_files(good, tmp_path):
    path = tmp_path / "cut.run.npz"
    path.write_bytes(good["run"].read_bytes()[:5000])
    _assert_refused(["evaluate", str(path)], "cut.run.npz")
    path.write_bytes(b"\x00" * 100)
    _assert_refused(["evaluate", str(path)], "cut.run.npz")


# ---- flags ------------------------------------------------------------------------------------

def _flag_cases(good: dict, tmp: Path) -> dict[str, tuple[list[str], str]]:
    bundle, model = str(good["bundle"]), str(good["model"])
    track = ["track", bundle, "--model", model, "--method", "gpdm", "--particles", "10",
             "--out", str(tmp / "r")]
    train = ["train", "07_01", "--frames", "1:40", "--method", "gpdm", "--iterations", "2",
             "--out", str(tmp / "m.gpdmgraph.npz")]
    render = ["render", "07_05", "--frames", "1:5", "--out", str(tmp / "b")]
    (tmp / "afile").write_text("x")
    (tmp / "init.json").write_bytes(b"\x89PNG\x00\x00")
    (tmp / "init_nan.json").write_text('{"pose": [NaN], "ground": [0, 0], "heading": 0}')
    return {
        "render --seed -1": (render + ["--seed", "-1"], "--seed"),
        "track --seed -1": (track + ["--seed", "-1"], "--seed"),
        "train --seed -1": (train + ["--seed", "-1"], "--seed"),
        "render --seed 2**64": (render + ["--seed", str(2**64)], "--seed"),
        "render --fps nan": (render + ["--fps", "nan"], "--fps"),
        "render --fps 0": (render + ["--fps", "0"], "--fps"),
        "render --fps -60": (render + ["--fps", "-60"], "--fps"),
        "train --fps inf": (train + ["--fps", "inf"], "--fps"),
        "render --fps 7 (does not divide 120)": (render + ["--fps", "7"], "cannot resample"),
        "render --azimuth inf": (render + ["--azimuth", "inf"], "--azimuth"),
        "render --azimuth nan": (render + ["--azimuth", "nan"], "--azimuth"),
        "render --frames 5": (render[:-4] + ["--frames", "5", "--out", str(tmp / "b")],
                              "--frames"),
        "render --frames 10:2": (render[:-4] + ["--frames", "10:2", "--out", str(tmp / "b")],
                                 "frames 10:2"),
        "render --out names a file": (render[:-1] + [str(tmp / "afile")], "--out"),
        "train --out names a folder": (train[:-1] + [str(tmp)], "--out"),
        "track --out names a folder": (track[:-1] + [str(tmp)], "--out"),
        "train --out under a file": (train[:-1] + [str(tmp / "afile" / "m.npz")], "--out"),
        "train --threshold nan": (train[:5] + ["graph"] + train[6:] + ["--threshold", "nan"],
                                  "--threshold"),
        "train --threshold 0": (train + ["--threshold", "0"], "--threshold"),
        "train --latent-dim 0": (train + ["--latent-dim", "0"], "--latent-dim"),
        "train --iterations 0": (train[:-4] + ["--iterations", "0", "--out", train[-1]],
                                 "--iterations"),
        "train --clip 1": (train + ["--clip", "1"], "--clip"),
        "train --iterations abc": (train[:-4] + ["--iterations", "abc", "--out", train[-1]],
                                   "--iterations"),
        "track --ground-noise inf": (track + ["--ground-noise", "inf"], "--ground-noise"),
        "track --speed-noise inf": (track + ["--speed-noise", "inf"], "--speed-noise"),
        "track --speed-noise -1": (track + ["--speed-noise", "-1"], "--speed-noise"),
        "track --speed-spread 1e308": (track + ["--speed-spread", "1e308"], "--speed-spread"),
        "track --particles 0": (track + ["--particles", "0"], "--particles"),
        "track --particles 10**12": (track + ["--particles", str(10**12)], "--particles"),
        "track --annealing 0": (track + ["--annealing", "0"], "--annealing"),
        "track --method foo": (track[:5] + ["foo"] + track[6:], "--method"),
        "track without --model": (["track", bundle, "--method", "gpdm", "--out",
                                   str(tmp / "r")], "--model"),
        "track --init-pose binary": (track + ["--init-pose", str(tmp / "init.json")],
                                     "init.json"),
        "track --init-pose NaN": (track + ["--init-pose", str(tmp / "init_nan.json")],
                                  "init_nan.json"),
        "track a missing bundle": (["track", str(tmp / "nope"), "--model", model,
                                    "--out", str(tmp / "r")], "nope"),
        "track a NUL in a path": (["track", bundle + "\x00x", "--model", model, "--out",
                                   str(tmp / "r")], "NUL"),
        "demo --particles 0": (["demo", "--particles", "0", "--no-serve", "--data",
                                str(tmp / "d")], "--particles"),
        "demo --port 70000": (["demo", "--port", "70000", "--data", str(tmp / "d")], "--port"),
        "experiment tracking --seeds -1": (["experiment", "tracking", "--seeds", "-1",
                                            "--out", str(tmp / "e")], "--seeds"),
        "experiment tracking --seeds 0": (["experiment", "tracking", "--seeds", "0",
                                           "--out", str(tmp / "e")], "--seeds"),
        "experiment tracking --workers 0": (["experiment", "tracking", "--workers", "0",
                                             "--out", str(tmp / "e")], "--workers"),
        "experiment tracking --particles -5": (["experiment", "tracking", "--particles", "-5",
                                                "--out", str(tmp / "e")], "--particles"),
        "unknown command": (["frobnicate"], "invalid choice"),
        "unknown option": (["info", "07_01", "--bogus"], "unrecognized"),
        "missing argument": (["train", "07_01"], "required"),
        "serve --data names a file": (["serve", "--data", str(tmp / "afile")], "--data"),
        "serve --port -1": (["serve", "--data", str(tmp / "d"), "--port", "-1"], "--port"),
        "serve --port 0": (["serve", "--data", str(tmp / "d"), "--port", "0"], "--port"),
        "serve RUN --port 70000": (["serve", str(good["run"]), "--port", "70000"], "--port"),
        "serve --port 65535 (scene needs PORT+1)": (["serve", str(good["run"]), "--port",
                                                    "65535"], "--port"),
        "serve a missing RUN": (["serve", str(tmp / "nope.run.npz")], "nope.run.npz"),
        "serve --host unresolvable": (["serve", str(good["run"]), "--host",
                                       "no-such-host.invalid"], "--host"),
        "serve --host not this machine": (["serve", str(good["run"]), "--host",
                                           "192.0.2.1"], "--host"),
    }


def _flag_names() -> list[str]:
    import tempfile

    with tempfile.TemporaryDirectory() as name:
        return sorted(_flag_cases({"bundle": Path("b"), "model": Path("m"), "run": Path("r")},
                                  Path(name)))


@pytest.mark.parametrize("case", _flag_names())
def test_bad_flag(case, good, tmp_path):
    argv, fragment = _flag_cases(good, tmp_path)[case]
    _assert_refused(argv, fragment)


def _busy_port() -> socket.socket:
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    return listener


@pytest.mark.parametrize("which", ["http", "scene"])
def test_serve_port_in_use_starts_nothing(which, good, tmp_path):
    listener = _busy_port()
    try:
        busy = listener.getsockname()[1]
        port = busy if which == "http" else busy - 1
        line = _assert_refused(["serve", str(good["run"]), "--data", str(tmp_path),
                                "--port", str(port)], "in use")
        assert str(busy) in line
        with socket.socket() as probe:  # neither server was left listening on the other port
            other = port + 1 if which == "http" else port
            assert probe.connect_ex(("127.0.0.1", other)) != 0
    finally:
        listener.close()


SUBPROCESS_CASES = {
    "serve --host unresolvable": (["serve", "--host", "no-such-host.invalid"], "--host"),
    "serve RUN --port 70000": (["serve", "RUN", "--port", "70000"], "--port"),
    "serve --port in use": (["serve", "RUN", "--port", "BUSY"], "in use"),
    "info with a missing number": (["info", "BVH", "--json"], "x.bvh:186"),
}


@pytest.mark.parametrize("case", sorted(SUBPROCESS_CASES))
def test_real_process(case, good, tmp_path):
    """As a user runs it: a real process, exit 2, one line on stderr, no hang."""
    argv, fragment = SUBPROCESS_CASES[case]
    listener = _busy_port()
    bvh = _bvh(tmp_path, "Frames:", "Frames:")
    argv = [{"RUN": str(good["run"]), "BUSY": str(listener.getsockname()[1]),
             "BVH": str(bvh)}.get(a, a) for a in argv]
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "gpdmgraph.cli", *argv, "--data",
                               str(tmp_path)] if argv[0] == "serve" else
                              [sys.executable, "-m", "gpdmgraph.cli", *argv],
                              capture_output=True, text=True, timeout=30, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        record("cli", "hang")
        raise
    finally:
        listener.close()
    lines = done.stderr.strip().splitlines()
    if "Traceback" in done.stderr:
        record("cli", "traceback")
    elif done.returncode == 0:
        record("cli", "silent")
    else:
        record("cli", "exit_2")
    assert done.returncode == 2 and len(lines) == 1 and fragment in lines[0], done.stderr
    assert "Traceback" not in done.stderr and not done.stdout.strip()
    assert time.perf_counter() - start < 30

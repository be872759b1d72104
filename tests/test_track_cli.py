"""``gpdmgraph track`` and ``gpdmgraph evaluate`` on a short rendered capture (sanity method)."""

from __future__ import annotations

import json

import pytest

from gpdmgraph import datasets
from gpdmgraph.cli import main
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.track.capture import render_motion


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    motion = datasets.protocol("walking").test_motion().select(1, 20)
    spec = FeatureSpec.fit([motion])
    return render_motion(motion, tmp_path_factory.mktemp("cli") / "bundle", seed=5, spec=spec)


def test_track_then_evaluate_print_their_json_keys(bundle, tmp_path, capsys):
    out = tmp_path / "walk"
    assert main(["track", str(bundle), "--method", "truth", "--particles", "100", "--seed",
                 "2", "--out", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert {"method", "frames", "particles", "seconds", "fps", "mean_error_mm"} <= set(result)
    assert result["frames"] == 20 and result["particles"] == 100
    assert result["mean_error_mm"] < 40.0
    assert main(["evaluate", str(out) + ".run.json", "--json"]) == 0
    evaluated = json.loads(capsys.readouterr().out)
    assert set(evaluated) >= {"mean_error_mm", "median_error_mm", "frames", "per_frame_mm"}
    assert evaluated["mean_error_mm"] == pytest.approx(result["mean_error_mm"], rel=1e-5)


def test_bad_run_file_and_missing_model_exit_2_with_one_line(bundle, tmp_path, capsys):
    bad = tmp_path / "bad.run.npz"
    bad.write_bytes(b"not a zip")
    assert main(["evaluate", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.run.npz" in err[0]
    assert main(["track", str(bundle), "--method", "graph", "--out", str(tmp_path / "x")]) == 2
    assert "--model" in capsys.readouterr().err
    assert main(["track", str(tmp_path / "nowhere"), "--method", "truth",
                 "--out", str(tmp_path / "y")]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_a_capture_without_truth_needs_an_initial_pose(bundle, tmp_path, capsys):
    import shutil

    copy = tmp_path / "untruthful"
    shutil.copytree(bundle, copy)
    (copy / "truth.npz").unlink()
    assert main(["track", str(copy), "--method", "truth", "--out", str(tmp_path / "z")]) == 2
    assert "truth.npz" in capsys.readouterr().err
    pose = tmp_path / "pose.json"
    pose.write_text('{"pose": [1, 2]}')
    assert main(["track", str(copy), "--method", "truth", "--init-pose", str(pose),
                 "--out", str(tmp_path / "z")]) == 2
    assert "pose.json" in capsys.readouterr().err


def test_root_settings_reach_the_run_file_and_bad_ones_exit_2(bundle, tmp_path, capsys):
    from gpdmgraph.track.run import TrackingRun
    from gpdmgraph.track.settings import FilterSettings

    out = tmp_path / "still"
    assert main(["track", str(bundle), "--method", "truth", "--particles", "50",
                 "--speed-noise", "0", "--speed-spread", "0", "--ground-noise", "4",
                 "--relocate-share", "0.3", "--relocate-search", "40", "--relocate-always",
                 "--no-height-calibration", "--out", str(out)]) == 0
    run = TrackingRun.load(str(out) + ".run.npz")
    settings = FilterSettings.from_dict(run.header["settings"])
    assert (settings.speed_noise, settings.init_speed_spread, settings.ground_noise_mm,
            settings.relocate_share, settings.relocate_search, settings.relocate_adaptive,
            settings.calibrate_height) == (0.0, 0.0, 4.0, 0.3, 40, False, False)
    capsys.readouterr()
    assert main(["track", str(bundle), "--method", "truth", "--relocate-share", "1.5",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "--relocate-share" in capsys.readouterr().err
    assert main(["track", str(bundle), "--method", "truth", "--relocate-search", "-5",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "--relocate-search" in capsys.readouterr().err
    assert main(["track", str(bundle), "--method", "truth", "--speed-noise", "-1",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "--speed-noise" in capsys.readouterr().err


def test_mixture_settings_reach_the_run_file_and_bad_ones_exit_2(bundle, tmp_path, capsys):
    from gpdmgraph.track.run import TrackingRun
    from gpdmgraph.track.settings import FilterSettings

    out = tmp_path / "mixed"
    assert main(["track", str(bundle), "--method", "truth", "--particles", "50", "--mixture",
                 "--mixture-floor", "0.02", "--mixture-switch", "0.05", "--out", str(out)]) == 0
    settings = FilterSettings.from_dict(TrackingRun.load(str(out) + ".run.npz")
                                        .header["settings"])
    assert (settings.mixture_resampling, settings.mixture_floor,
            settings.mixture_switch) == (True, 0.02, 0.05)
    default = FilterSettings()
    assert (default.mixture_resampling, default.mixture_floor,
            default.mixture_switch) == (False, 0.0, 0.0)
    capsys.readouterr()
    assert main(["track", str(bundle), "--method", "truth", "--mixture-switch", "0.05",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "need --mixture" in capsys.readouterr().err
    assert main(["track", str(bundle), "--method", "truth", "--mixture", "--mixture-floor",
                 "1.5", "--out", str(tmp_path / "bad")]) == 2
    assert "--mixture-floor" in capsys.readouterr().err

"""The tracking experiment's cells run on a Dask cluster and resume without recomputing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gpdmgraph.experiments.tracking import Cell, collect, run_cells, table


@pytest.fixture(scope="module")
def cluster():
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None, host="127.0.0.1") as local:
        yield local


def test_cell_runs_on_a_dask_cluster_and_resumes(cluster, tmp_path):
    cell = Cell("walking", 0)
    results = run_cells([cell], tmp_path, particles=40, methods=("gpdm",),
                        scheduler=cluster.scheduler_address)
    assert len(results) == 1
    result = results[0]
    assert result["protocol"] == "walking" and result["method"] == "gpdm"
    assert result["frames"] == 120 and result["particles"] == 40
    assert result["failed"] == (result["max_error_mm"] > 150.0)
    assert 0.0 < result["mean_error_mm"] < 1000.0
    assert 0.0 < result["root_error_mm"] < 1000.0 and 0.0 < result["pose_error_mm"] < 1000.0
    path = tmp_path / "cells" / "walking-gpdm-s0.json"
    assert json.loads(path.read_text()) == result
    stamp = path.stat().st_mtime_ns
    again = run_cells([cell], tmp_path, particles=40, methods=("gpdm",), workers=1)
    assert again == [result] and path.stat().st_mtime_ns == stamp
    rows, markdown = table(collect(tmp_path))
    assert "walking" in markdown and "44.16" in markdown
    assert f"failed {int(result['failed'])}/1" in markdown
    assert rows and rows[0]["root_error_mm"] == pytest.approx(result["root_error_mm"])
    split = f"{result['root_error_mm']:.1f} / {result['pose_error_mm']:.1f}"
    assert f"| walking | {split} | — | — |" in markdown
    assert result["environment"]["packages"]["numpy"] == np.__version__
    assert "Made on " in markdown and "(1 run)" in markdown


def test_a_results_folder_holds_one_filters_runs(tmp_path, capsys):
    """A cell tracked with the default filter is not read back for a mixture run (nor the
    other way round): the command says which file and asks for another folder."""
    from gpdmgraph.cli import main
    from gpdmgraph.errors import InputError
    from gpdmgraph.experiments.tracking import filter_settings, run_cell

    cell = Cell("walking", 0)
    [plain] = run_cell(cell, tmp_path, particles=30, methods=("gpdm",))
    assert plain["filter"] == {"particles": 30, "mixture_resampling": False,
                               "mixture_floor": 0.0, "mixture_switch": 0.0,
                               "likelihood_scale": 0.5, "lost_likelihood_scale": 1.0,
                               "relocate_share": 0.2, "relocate_search": 2000}
    assert run_cell(cell, tmp_path, particles=30, methods=("gpdm",)) == [plain]
    with pytest.raises(InputError, match="'likelihood_scale': 0.5"):
        run_cell(cell, tmp_path, particles=30, methods=("gpdm",), likelihood_scale=1.0)
    with pytest.raises(InputError, match="walking-gpdm-s0.json"):
        run_cell(cell, tmp_path, particles=30, methods=("gpdm",), mixture=(0.02, 0.05))
    with pytest.raises(InputError, match="tracked with"):
        run_cell(cell, tmp_path, particles=40, methods=("gpdm",))
    settings = filter_settings(30, (0.02, 0.05))
    assert (settings.mixture_resampling, settings.mixture_floor,
            settings.mixture_switch) == (True, 0.02, 0.05)
    assert main(["experiment", "tracking", "--mixture", "0.02", "1.5", "--seeds", "1",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "--mixture" in capsys.readouterr().err
    assert main(["experiment", "tracking", "--mixture", "0.02", "0.05", "--seeds", "1",
                 "--protocols", "walking", "--methods", "gpdm", "--particles", "30",
                 "--out", str(tmp_path)]) == 2
    assert "another --out" in capsys.readouterr().err


def test_a_result_written_before_tempering_or_the_search_is_read_as_tracked(tmp_path):
    """Results of the filter before its default was tempered (with the filter key of that time,
    or with none) are what an untempered run without the search would track, not today's
    defaults; so are those tempered before the search."""
    import json
    from dataclasses import replace

    from gpdmgraph.errors import InputError
    from gpdmgraph.experiments.tracking import UNSEARCHED, _cached, filter_settings

    path = tmp_path / "walking-gpdm-s0.json"
    old_key = {"particles": 30, "mixture_resampling": False, "mixture_floor": 0.0,
               "mixture_switch": 0.0}
    untempered = replace(filter_settings(30, likelihood_scale=1.0), **UNSEARCHED)
    for recorded in ({"filter": old_key}, {}):
        path.write_text(json.dumps({"particles": 30, "mean_error_mm": 31.0, **recorded}))
        assert _cached(path, untempered)["mean_error_mm"] == 31.0
        for today in (filter_settings(30), filter_settings(30, likelihood_scale=1.0)):
            with pytest.raises(InputError, match="walking-gpdm-s0.json"):
                _cached(path, today)
    tempered = {**old_key, "likelihood_scale": 0.5, "lost_likelihood_scale": 1.0}
    path.write_text(json.dumps({"particles": 30, "mean_error_mm": 32.0, "filter": tempered}))
    assert _cached(path, replace(filter_settings(30), **UNSEARCHED))["mean_error_mm"] == 32.0
    with pytest.raises(InputError, match="'relocate_search': 0"):
        _cached(path, filter_settings(30))


def test_a_results_folder_moved_elsewhere_still_reports(tmp_path):
    """Results record their run file's path as written; read back, a result's run is the one
    beside it, so a copied or moved results folder reports (it failed naming the old path)."""
    import shutil

    from gpdmgraph.experiments.tracking import collect, run_cell

    [result] = run_cell(Cell("walking", 0), tmp_path / "here", particles=30, methods=("gpdm",))
    shutil.move(tmp_path / "here", tmp_path / "there")
    [moved] = collect(tmp_path / "there")
    assert moved["run"] == str(tmp_path / "there" / "cells" / "walking-gpdm-s0.run.npz")
    assert Path(moved["run"]).is_file() and not Path(result["run"]).exists()


def test_the_jump_floor_trains_the_graphs_with_it_and_a_folder_holds_one_floor(tmp_path, capsys):
    """`experiment tracking --jump-floor P` tracks with graphs that leave their space with at
    least P (as `train --jump-floor`); a results folder made without it is refused for it, by
    its results and by its saved graphs, and the option refuses what is not a probability."""
    from gpdmgraph.cli import main
    from gpdmgraph.errors import InputError
    from gpdmgraph.experiments.tracking import run_cell
    from gpdmgraph.graph.io import load_model

    cell = Cell("walking", 0)
    [floor] = run_cell(cell, tmp_path / "floor", particles=30, methods=("graph",), jump_floor=0.1)
    [plain] = run_cell(cell, tmp_path / "plain", particles=30, methods=("graph",))
    assert floor["model"] == {"jump_floor": 0.1} and plain["model"] == {"jump_floor": 0.0}
    cells = tmp_path / "floor" / "cells"
    assert load_model(cells / "walking-graph-s0.gpdmgraph.npz").settings.jump_floor == 0.1
    assert floor["jumps"] > plain["jumps"] + 30  # 0.1 of 30 particles over 120 frames is 360
    assert "at least probability 0.1 a frame" in table(collect(tmp_path / "floor"))[1]
    assert "at least probability" not in table(collect(tmp_path / "plain"))[1]
    with pytest.raises(InputError, match="walking-graph-s0.json.*jumped with"):
        run_cell(cell, tmp_path / "floor", particles=30, methods=("graph",))
    (cells / "walking-graph-s0.json").unlink()
    with pytest.raises(InputError, match="trained with jump floor 0.1, not 0"):
        run_cell(cell, tmp_path / "floor", particles=30, methods=("graph",))
    for bad, says in (("1.5", "must be a probability in [0, 1], not 1.5"),
                      ("-0.1", "must be >= 0, got -0.1"), ("nan", "must be a finite number")):
        assert main(["experiment", "tracking", "--jump-floor", bad, "--seeds", "1",
                     "--out", str(tmp_path / "bad")]) == 2
        assert f"--jump-floor {says}" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_a_baselines_result_is_read_whatever_the_jump_floor(tmp_path):
    """The floor changes only how a graph's particles jump: a switching GPDM's or one GPDM's
    result made without it is what a floor run would track, a graph's is not."""
    from gpdmgraph.errors import InputError
    from gpdmgraph.experiments.tracking import _cached, _filter_key, filter_settings

    plain = filter_settings(30)
    for method in ("switching", "gpdm", "graph"):
        path = tmp_path / f"walking-{method}-s0.json"
        path.write_text(json.dumps({"method": method, "particles": 30, "mean_error_mm": 31.0,
                                    "filter": _filter_key(plain)}))
        if method == "graph":
            with pytest.raises(InputError, match="jumped with"):
                _cached(path, plain, jump_floor=0.1)
        else:
            assert _cached(path, plain, jump_floor=0.1)["mean_error_mm"] == 31.0

"""The tracking experiment (the paper's Table 3, Figs. 6 and 7): protocols x seeds x methods.

A *cell* is one protocol and seed. It renders the protocol's test motion once with its seed,
trains the models from scratch with that seed (one GPDM graph, which ``graph`` and ``switching``
both track with, and one GPDM for ``gpdm``), and tracks the one render with each method and the
same filter seed, so that the methods' errors pair up seed by seed. Each method's result goes to
``cells/<protocol>-<method>-s<seed>.json`` (plus the run files); a finished result is not
recomputed, so an interrupted experiment resumes. Cells run on Dask: a ``LocalCluster`` on this
machine, or the cluster at a scheduler address. ``report`` turns the results into the tables
(mean, median, 95 % bootstrap interval, failure rate, paired differences of the graph against
each baseline), the per-frame error curves (Fig. 6) and the particles-per-space picture (Fig. 7).
"""

from __future__ import annotations

import json
import os
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.atomic import save_figure, write_text
from gpdmgraph.errors import InputError
from gpdmgraph.experiments import statistics
from gpdmgraph.experiments.environment import describe, environment
from gpdmgraph.track.capture import render_motion
from gpdmgraph.track.evaluate import evaluate_run
from gpdmgraph.track.run import TrackingRun
from gpdmgraph.track.session import track_bundle
from gpdmgraph.track.settings import FilterSettings

PROTOCOLS = datasets.MAIN_PROTOCOLS + datasets.GENERALISATION_PROTOCOLS
METHODS = ("graph", "gpdm", "switching")
SEEDS = 10
"""Seeds per cell by default: three could not tell the methods apart (one cell's seeds ranged
58-115 mm)."""
FAILURE_MM = 150.0
"""A run fails when some frame's error is above this (the tracker has lost the body)."""
PAPER_TABLE3 = {"walking": {"gpdm": 44.16, "switching": 56.09, "graph": 40.88},
                "jogging": {"gpdm": 57.21, "switching": 57.55, "graph": 53.26},
                "gesture": {"gpdm": 17.80, "switching": 16.33, "graph": 13.23}}
"""Mean tracking error (mm) of the paper's Table 3 (HumanEva S1, C1 camera)."""


@dataclass(frozen=True)
class Cell:
    """One protocol x seed of the experiment: one render, tracked by every method."""

    protocol: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.protocol}-s{self.seed}"

    def result_name(self, method: str) -> str:
        return f"{self.protocol}-{method}-s{self.seed}"


def cells(protocols: Sequence[str] = PROTOCOLS, seeds: int = SEEDS) -> list[Cell]:
    """Every cell, the slowest protocols (gesture: most training frames) first, so that the
    workers stay busy to the end."""
    order = sorted(protocols, key=lambda p: -sum(
        c.frames[1] - c.frames[0] if c.frames else 400 for c in datasets.protocol(p).train))
    return [Cell(p, s) for p in order for s in range(seeds)]


def train_model(protocol: str, method: str, seed: int = 0, jump_floor: float = 0.0):
    """The model a method tracks with, trained from scratch on the protocol's training data
    (a graph's smallest leaving probability ``jump_floor``, as ``gpdmgraph train --jump-floor``;
    it does not change what is learned, only how the graph's particles jump)."""
    from gpdmgraph.graph import learn_model
    from gpdmgraph.graph.segment import SegmentSettings
    from gpdmgraph.graph.spaces import TransitionSettings

    kind = "gpdm" if method == "gpdm" else "graph"
    moves = TransitionSettings(jump_floor=float(jump_floor) if kind == "graph" else 0.0)
    return learn_model(datasets.protocol(protocol).training_motions(), kind,
                       SegmentSettings(seed=seed), settings=moves)


def filter_settings(particles: int = 1000, mixture: tuple[float, float] | None = None,
                    likelihood_scale: float | None = None) -> FilterSettings:
    """The filter every method of the experiment tracks with: the defaults at ``particles``,
    with mixture resampling at ``mixture`` = (floor, switch) if given, and the likelihood
    tempered by ``likelihood_scale`` while tracked if given (default: the filter's)."""
    options: dict[str, Any] = {"particles": particles}
    if mixture is not None:
        floor, switch = mixture
        options.update(mixture_resampling=True, mixture_floor=floor, mixture_switch=switch)
    if likelihood_scale is not None:
        options["likelihood_scale"] = likelihood_scale
    return FilterSettings(**options)


UNTEMPERED = {"likelihood_scale": 1.0, "lost_likelihood_scale": 1.0}
"""What results written before the filter was tempered were tracked with."""

UNSEARCHED = {"relocate_share": 0.05, "relocate_search": 0}
"""What results written before the relocation searched for the pose were tracked with."""


def _filter_key(settings: FilterSettings) -> dict[str, Any]:
    """What a result records of the filter it was tracked with (and a cached one must match)."""
    return {"particles": settings.particles, "mixture_resampling": settings.mixture_resampling,
            "mixture_floor": settings.mixture_floor, "mixture_switch": settings.mixture_switch,
            "likelihood_scale": settings.likelihood_scale,
            "lost_likelihood_scale": settings.lost_likelihood_scale,
            "relocate_share": settings.relocate_share,
            "relocate_search": settings.relocate_search}


def recorded_filter(result: dict[str, Any]) -> dict[str, Any]:
    """The filter a result was tracked with, as :func:`filter_settings` fields (results written
    before the key existed were tracked with the then default filter at their particle count,
    untempered; those written before the search, with the root's relocation alone)."""
    old_default = _filter_key(FilterSettings(particles=result["particles"], **UNTEMPERED,
                                             **UNSEARCHED))
    return {**UNTEMPERED, **UNSEARCHED, **result.get("filter", old_default)}


def _model_key(jump_floor: float) -> dict[str, Any]:
    """What a result records of the graph's jump settings (results without it had none)."""
    return {"jump_floor": float(jump_floor)}


def _cached(path: Path, settings: FilterSettings, jump_floor: float = 0.0) -> dict[str, Any]:
    """A finished result, if it was tracked with ``settings`` and, a graph's, with
    ``jump_floor`` (the baselines do not jump by it, so theirs are read whatever it is)."""
    result = json.loads(path.read_text())
    made = recorded_filter(result)
    if made != _filter_key(settings):
        raise InputError(f"{path}: this result was tracked with {made}, not with "
                         f"{_filter_key(settings)}; give the experiment another --out")
    model = result.get("model", _model_key(0.0))
    if result.get("method", "graph") == "graph" and model != _model_key(jump_floor):
        raise InputError(f"{path}: this result's graph jumped with {model}, not with "
                         f"{_model_key(jump_floor)}; give the experiment another --out")
    return result


def _load_model(path: Path, jump_floor: float):
    """A cell's saved model, if its graph jumps with ``jump_floor``."""
    from gpdmgraph.graph.io import load_model

    model = load_model(path)
    saved = model.settings.jump_floor
    if model.method == "graph" and saved != jump_floor:
        raise InputError(f"{path}: this graph was trained with jump floor {saved:g}, not "
                         f"{jump_floor:g}; give the experiment another --out")
    return model


def run_cell(cell: Cell, out_dir: str | Path, particles: int = 1000,
             methods: Sequence[str] = METHODS,
             mixture: tuple[float, float] | None = None,
             likelihood_scale: float | None = None,
             jump_floor: float = 0.0) -> list[dict[str, Any]]:
    """Render, train, track and evaluate one cell for each method with the filter of
    :func:`filter_settings` and the graph's ``jump_floor``; write and return the results
    (results and models already on disk are read, not recomputed, and must have been made with
    the same settings)."""
    from gpdmgraph.graph.io import save_model

    out = Path(out_dir) / "cells"
    out.mkdir(parents=True, exist_ok=True)
    settings = filter_settings(particles, mixture, likelihood_scale)
    results, models, bundle = {}, {}, None
    for method in methods:
        path = out / f"{cell.result_name(method)}.json"
        if path.is_file():
            results[method] = _cached(path, settings, jump_floor)
            continue
        kind = "gpdm" if method == "gpdm" else "graph"
        model_path = out / f"{cell.protocol}-{kind}-s{cell.seed}.gpdmgraph.npz"
        train_seconds = 0.0
        if kind not in models:
            if model_path.is_file():
                models[kind] = _load_model(model_path, jump_floor)
            else:
                start = time.perf_counter()
                models[kind] = train_model(cell.protocol, kind, cell.seed, jump_floor)
                train_seconds = time.perf_counter() - start
                save_model(models[kind], model_path, {"train_seconds": train_seconds})
        if bundle is None:
            bundle = out / f"{cell.name}-bundle"
            if not (bundle / "camera.json").is_file():
                render_motion(datasets.protocol(cell.protocol).test_motion(), bundle,
                              seed=cell.seed, spec=models[kind].spec)
        run = track_bundle(bundle, model_path, method, settings, cell.seed,
                           out / cell.result_name(method))
        errors = evaluate_run(run)
        per_frame = np.asarray(errors["per_frame_mm"])
        result = {"protocol": cell.protocol, "method": method, "seed": cell.seed,
                  "particles": particles, "filter": _filter_key(settings),
                  "model": _model_key(jump_floor if method == "graph" else 0.0),
                  "frames": run.n_frames,
                  "spaces": run.header["spaces"],
                  **{key: errors[key] for key in ("mean_error_mm", "root_error_mm",
                                                  "pose_error_mm", "median_error_mm")},
                  "max_error_mm": round(float(per_frame.max()), 2),
                  "failed": bool(per_frame.max() > FAILURE_MM),
                  "jumps": int(run["jumps"].sum()),
                  "train_seconds": round(train_seconds, 2),
                  "track_seconds": round(run.seconds, 2), "fps": round(run.fps, 2),
                  "run": str(out / f"{cell.result_name(method)}.run.npz"),
                  "environment": environment()}
        _write_json(path, result)
        results[method] = result
    return [results[m] for m in methods]


def _finished(cell: Cell, out_dir: str | Path, methods: Sequence[str]) -> bool:
    return all((Path(out_dir) / "cells" / f"{cell.result_name(m)}.json").is_file()
               for m in methods)


def run_cells(todo: Sequence[Cell], out_dir: str | Path, particles: int = 1000,
              methods: Sequence[str] = METHODS, workers: int | None = None,
              scheduler: str | None = None,
              on_done: Callable[[dict], None] | None = None,
              mixture: tuple[float, float] | None = None,
              likelihood_scale: float | None = None,
              jump_floor: float = 0.0) -> list[dict[str, Any]]:
    """Run cells on Dask: the cluster at ``scheduler``, or a ``LocalCluster`` of ``workers``
    single-threaded processes (default: one per core, at most one per cell). Finished cells
    are read from disk without starting a cluster."""
    results: list[dict[str, Any]] = []

    def done(cell_results: list[dict]) -> None:
        for result in cell_results:
            results.append(result)
            if on_done is not None:
                on_done(result)

    pending = []
    for cell in todo:
        if _finished(cell, out_dir, methods):
            done(run_cell(cell, out_dir, particles, methods, mixture, likelihood_scale,
                          jump_floor))
        else:
            pending.append(cell)
    if not pending:
        return results
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        n = workers or max(1, min(len(pending), os.cpu_count() or 1))
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, host="127.0.0.1")
    try:
        with Client(scheduler if scheduler is not None else cluster) as client:
            token = uuid.uuid4().hex[:8]
            futures = [client.submit(run_cell, c, str(out_dir), particles, tuple(methods),
                                     mixture, likelihood_scale, jump_floor,
                                     key=f"cell-{c.name}-{token}",
                                     pure=False)
                       for c in pending]
            for future in as_completed(futures):
                done(future.result())
    finally:
        if cluster is not None:
            cluster.close()
    return results


def collect(out_dir: str | Path) -> list[dict[str, Any]]:
    """Every finished cell result in ``out_dir``, its run file read from beside it (so that a
    results folder moved or copied elsewhere still reports)."""
    results = []
    for path in sorted((Path(out_dir) / "cells").glob("*.json")):
        if path.name.endswith(".run.json"):
            continue
        result = json.loads(path.read_text())
        result["run"] = str(path.with_name(Path(result["run"]).name))
        results.append(result)
    return results


def table(results: Sequence[dict[str, Any]]) -> tuple[list[dict[str, Any]], str]:
    """Rows (one per protocol and method, see :func:`statistics.summarise`, plus the graph's
    paired differences against each baseline) and the Markdown tables: Table 3 on the main
    protocols beside the paper's, the same on the generalisation protocols, and where the error
    is (root / pose)."""
    rows = []
    for protocol in PROTOCOLS:
        mine = {m: [r for r in results if r["protocol"] == protocol and r["method"] == m]
                for m in METHODS}
        for method in METHODS:
            if not mine[method]:
                continue
            row = {"protocol": protocol, "method": method, **statistics.summarise(mine[method]),
                   "paper_mm": PAPER_TABLE3.get(protocol, {}).get(method)}
            if all("root_error_mm" in r for r in mine[method]):
                for key in ("root_error_mm", "pose_error_mm"):
                    row[key] = round(float(np.mean([r[key] for r in mine[method]])), 2)
            if method != "graph" and mine["graph"]:
                row["graph_minus_this"] = statistics.paired_difference(mine["graph"],
                                                                       mine[method])
            rows.append(row)
    lines = [f"Mean 15-marker error over seeds, [95 % bootstrap interval of the mean], median, "
             f"failed runs (some frame > {FAILURE_MM:g} mm):", ""]
    floors = sorted({r.get("model", _model_key(0.0))["jump_floor"] for r in results
                     if r["method"] == "graph"} - {0.0})
    if floors:
        lines[:0] = [f"The GPDM graphs leave their space with at least probability "
                     f"{', '.join(f'{f:g}' for f in floors)} a frame (`--jump-floor`), "
                     f"not the paper's graph.", ""]
    lines += _error_table(rows, datasets.MAIN_PROTOCOLS, paper=True)
    lines += ["", "The graph against each baseline, paired (same render, same seed): mean of "
              "graph - baseline, [95 % bootstrap interval], seeds where the graph is better:", ""]
    lines += _paired_table(rows, datasets.MAIN_PROTOCOLS)
    general = [r for r in rows if r["protocol"] in datasets.GENERALISATION_PROTOCOLS]
    if general:
        lines += ["", "Generalisation: across takes (walking: train CMU 07_01 + 07_02, test "
                  "07_05 frames 1-150) and moves not in training (gesture: train 135_06 frames "
                  "1-420, test 421-570):", ""]
        lines += _error_table(rows, datasets.GENERALISATION_PROTOCOLS, paper=False)
        lines += [""]
        lines += _paired_table(rows, datasets.GENERALISATION_PROTOCOLS)
    split = [r for r in rows if "root_error_mm" in r]
    if split:
        lines += ["", "Where the error is: root (pelvis distance on the ground) / pose (markers "
                  "relative to the pelvis), mm, mean over seeds:", "",
                  "| motion | GPDM | switching GPDM | GPDM graph |", "|---|---|---|---|"]
        lines += _markdown_rows(split, PROTOCOLS, lambda r: f"{r['root_error_mm']:.1f} / "
                                                            f"{r['pose_error_mm']:.1f}")
    lines += ["", *_environment_lines(results)]
    return rows, "\n".join(lines) + "\n"


def _environment_lines(results: Sequence[dict[str, Any]]) -> list[str]:
    """Where the runs were made (the models' fits depend on the machine's floating point): one
    line per machine and package set, with its count of runs."""
    made: dict[str, int] = {}
    for r in results:
        key = describe(r["environment"]) if "environment" in r else (
            "Made before runs recorded their machine and packages.")
        made[key] = made.get(key, 0) + 1
    return [f"{key} ({count} run{'' if count == 1 else 's'})"
            for key, count in sorted(made.items())]


_COLUMNS = ("gpdm", "switching", "graph")
"""The methods in the tables' column order (the paper's)."""


def _error_table(rows: Sequence[dict[str, Any]], protocols: Sequence[str], paper: bool
                 ) -> list[str]:
    head = "| motion | GPDM | switching GPDM | GPDM graph |"
    rule = "|---|---|---|---|"
    extra = None
    if paper:
        head += " paper: GPDM / switching / graph |"
        rule += "---|"
        extra = {p: [" / ".join(f"{PAPER_TABLE3[p][m]:.2f}" for m in _COLUMNS)]
                 for p in protocols if p in PAPER_TABLE3}
    return [head, rule] + _markdown_rows(
        rows, protocols, lambda r: f"{r['mean_error_mm']:.1f} mm [{r['ci_low_mm']:.1f}, "
                                   f"{r['ci_high_mm']:.1f}], median {r['median_error_mm']:.1f}, "
                                   f"failed {r['failures']}/{r['seeds']}", extra)


def _paired_table(rows: Sequence[dict[str, Any]], protocols: Sequence[str]) -> list[str]:
    lines = ["| motion | graph - GPDM | graph - switching GPDM |", "|---|---|---|"]
    for protocol in protocols:
        cells = []
        for method in ("gpdm", "switching"):
            row = next((r for r in rows if r["protocol"] == protocol and r["method"] == method),
                       None)
            d = row.get("graph_minus_this") if row else None
            cells.append("—" if not d else
                         f"{d['mean_difference_mm']:+.1f} mm [{d['ci_low_mm']:+.1f}, "
                         f"{d['ci_high_mm']:+.1f}], {d['first_better']}/{d['pairs']}")
        if any(c != "—" for c in cells):
            lines.append(f"| {protocol} | " + " | ".join(cells) + " |")
    return lines


def _markdown_rows(rows: Sequence[dict[str, Any]], protocols: Sequence[str],
                   cell: Callable[[dict[str, Any]], str],
                   extra: dict[str, list[str]] | None = None) -> list[str]:
    """One Markdown row per protocol that has rows: ``cell(row)`` per method column ("—" where
    the method has none), then the protocol's ``extra`` columns."""
    lines = []
    for protocol in protocols:
        mine = {r["method"]: r for r in rows if r["protocol"] == protocol}
        if mine:
            cells = [cell(mine[m]) if m in mine else "—" for m in _COLUMNS]
            lines.append(f"| {protocol} | " + " | ".join(cells + (extra or {}).get(protocol, []))
                         + " |")
    return lines


def plot_errors(results: Sequence[dict[str, Any]], path: str | Path,
                protocols: Sequence[str] = PROTOCOLS) -> Path:
    """Fig. 6: per-frame error of the three methods for each protocol: the median over seeds
    (line) and the seeds' inter-quartile range (band)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = {"graph": ("tab:red", ":"), "gpdm": ("black", "-"), "switching": ("tab:blue", "--")}
    protocols = [p for p in protocols if any(r["protocol"] == p for r in results)]
    fig, axes = plt.subplots(1, len(protocols), figsize=(4.8 * len(protocols), 3.6),
                             squeeze=False)
    for ax, protocol in zip(axes[0], protocols, strict=True):
        for method in METHODS:
            found = [r for r in results if r["protocol"] == protocol and r["method"] == method]
            if not found:
                continue
            errs = np.stack([TrackingRun.load(r["run"])["error_mm"] for r in found])
            q1, med, q3 = np.percentile(errs, [25, 50, 75], axis=0)
            colour, line = styles[method]
            t = np.arange(1, errs.shape[1] + 1)
            ax.plot(t, med, line, color=colour, label=f"{method} (median of {len(found)})")
            ax.fill_between(t, q1, q3, color=colour, alpha=0.12, lw=0)
        ax.set_title(protocol)
        ax.set_xlabel("frame")
        ax.set_ylabel("error (mm)")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_transitions(results: Sequence[dict[str, Any]], path: str | Path,
                     protocol: str = "gesture") -> Path:
    """Fig. 7: the share of particles in each space over time, graph vs switching (seed 0),
    with the space of the training frame nearest (Eq. 8) the true pose of each frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
    for ax, method in zip(axes, ("graph", "switching"), strict=True):
        found = [r for r in results if r["protocol"] == protocol and r["method"] == method]
        if not found:
            ax.set_visible(False)
            continue
        first = min(found, key=lambda r: r["seed"])
        run = TrackingRun.load(first["run"])
        k = int(run.header["spaces"])
        space = run["particles_space"].astype(np.int64)
        share = np.stack([(space == j).mean(axis=1) for j in range(k)])
        t = np.arange(1, run.n_frames + 1)
        ax.imshow(share, aspect="auto", origin="lower", cmap="magma", vmin=0, vmax=1,
                  extent=(0.5, run.n_frames + 0.5, -0.5, k - 0.5), interpolation="nearest")
        ax.plot(t, share.argmax(axis=0), "c--", lw=1, label="space of most particles")
        truth = _truth_spaces(first)
        if truth is not None:
            ax.plot(t, truth[:run.n_frames], ".", color="lime", ms=2.5,
                    label="space of the training pose nearest the truth")
        ax.set_title(f"{protocol}: {method} (seed {first['seed']})")
        ax.set_xlabel("frame")
        ax.set_ylabel("latent space k")
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def _truth_spaces(result: dict[str, Any]) -> np.ndarray | None:
    """(T,) the space of the training frame nearest (Eq. 8) each true test pose of a result's
    run, or None when its model or capture is gone."""
    from gpdmgraph.graph.io import load_model
    from gpdmgraph.track.filter import true_poses
    from gpdmgraph.vision.bundle import CaptureBundle

    cells_dir = Path(result["run"]).parent
    model_path = cells_dir / f"{result['protocol']}-graph-s{result['seed']}.gpdmgraph.npz"
    bundle_path = cells_dir / f"{result['protocol']}-s{result['seed']}-bundle"
    if not model_path.is_file() or not (bundle_path / "camera.json").is_file():
        return None
    model = load_model(model_path)
    with CaptureBundle.open(bundle_path) as bundle:
        poses = None if bundle.truth is None else true_poses(bundle.truth, model.spec)
    if poses is None:
        return None
    return nearest_training_spaces(model, poses)


def nearest_training_spaces(model: Any, poses: np.ndarray) -> np.ndarray:
    """(T,) the space of the training frame nearest (Eq. 8) each pose (T, D) of ``model`` (a
    graph or a baseline): where in the model a motion lies, frame by frame (Fig. 7's dots)."""
    from gpdmgraph.motion.distance import pose_distance

    nearest = np.argmin(pose_distance(model.spec, poses, model.training_poses()), axis=1)
    return np.concatenate([np.full(n, k) for k, n in enumerate(model.frames_per_space)])[nearest]


def report(out_dir: str | Path) -> dict[str, Any]:
    """Write ``table.md``, ``tracking_errors.png`` (main protocols),
    ``tracking_errors_generalisation.png`` and ``tracking_transitions.png`` (gesture)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = collect(out)
    rows, markdown = table(results)
    write_text(out / "table.md", markdown)
    figures = []
    if any(r["protocol"] in datasets.MAIN_PROTOCOLS for r in results):
        figures.append(str(plot_errors(results, out / "tracking_errors.png",
                                       datasets.MAIN_PROTOCOLS)))
    if any(r["protocol"] in datasets.GENERALISATION_PROTOCOLS for r in results):
        figures.append(str(plot_errors(results, out / "tracking_errors_generalisation.png",
                                       datasets.GENERALISATION_PROTOCOLS)))
    if any(r["protocol"] == "gesture" for r in results):
        figures.append(str(plot_transitions(results, out / "tracking_transitions.png")))
    return {"rows": rows, "table": markdown, "figures": figures, "cells": len(results)}


def _write_json(path: Path, data: dict[str, Any]) -> None:
    write_text(path, json.dumps(data, indent=2) + "\n")

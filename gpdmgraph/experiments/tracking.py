"""The tracking experiment (the paper's Table 3, Figs. 6 and 7): protocols x methods x seeds.

Each cell renders the protocol's test motion with its seed, trains its model from scratch
(``graph`` and ``switching`` a GPDM graph, ``gpdm`` one GPDM), tracks, and writes
``cells/<protocol>-<method>-s<seed>.json`` (plus the run files). A finished cell is not
recomputed, so an interrupted experiment resumes. Cells run in parallel processes, or on a Dask
distributed cluster given its scheduler address. ``report`` turns the cell files into the
Markdown table, the per-frame error curves (Fig. 6) and the particles-per-space picture (Fig. 7).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.atomic import save_figure, write_text
from gpdmgraph.track.capture import render_motion
from gpdmgraph.track.evaluate import evaluate_run
from gpdmgraph.track.filter import FilterSettings
from gpdmgraph.track.run import TrackingRun
from gpdmgraph.track.session import track_bundle

PROTOCOLS = ("walking", "jogging", "gesture")
METHODS = ("graph", "gpdm", "switching")
PAPER_TABLE3 = {"walking": {"gpdm": 44.16, "switching": 56.09, "graph": 40.88},
                "jogging": {"gpdm": 57.21, "switching": 57.55, "graph": 53.26},
                "gesture": {"gpdm": 17.80, "switching": 16.33, "graph": 13.23}}
"""Mean tracking error (mm) of the paper's Table 3 (HumanEva S1, C1 camera)."""


@dataclass(frozen=True)
class Cell:
    """One protocol x method x seed of the experiment."""

    protocol: str
    method: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.protocol}-{self.method}-s{self.seed}"


def cells(protocols: Sequence[str] = PROTOCOLS, methods: Sequence[str] = METHODS,
          seeds: int = 3) -> list[Cell]:
    """Every cell, slowest protocols first so the pool stays busy."""
    return [Cell(p, m, s) for p in protocols for s in range(seeds) for m in methods]


def train_model(protocol: str, method: str, seed: int = 0):
    """The model a method tracks with, trained from scratch on the protocol's training data."""
    from gpdmgraph.graph import learn_model
    from gpdmgraph.graph.segment import SegmentSettings

    return learn_model(datasets.protocol(protocol).training_motions(),
                       "gpdm" if method == "gpdm" else "graph", SegmentSettings(seed=seed))


def run_cell(cell: Cell, out_dir: str | Path, particles: int = 1000) -> dict[str, Any]:
    """Render, train, track and evaluate one cell; write and return its result JSON."""
    from gpdmgraph.graph.io import save_model

    out = Path(out_dir) / "cells"
    out.mkdir(parents=True, exist_ok=True)
    result_path = out / f"{cell.name}.json"
    if result_path.is_file():
        return json.loads(result_path.read_text())
    start = time.perf_counter()
    model = train_model(cell.protocol, cell.method, cell.seed)
    train_seconds = time.perf_counter() - start
    model_path = save_model(model, out / f"{cell.name}.gpdmgraph.npz")
    motion = datasets.protocol(cell.protocol).test_motion()
    bundle = render_motion(motion, out / f"{cell.name}-bundle", seed=cell.seed, spec=model.spec)
    run = track_bundle(bundle, model_path, cell.method, FilterSettings(particles=particles),
                       cell.seed, out / cell.name)
    errors = evaluate_run(run)
    result = {"protocol": cell.protocol, "method": cell.method, "seed": cell.seed,
              "particles": particles, "frames": run.n_frames,
              "spaces": run.header["spaces"],
              **{key: errors[key] for key in ("mean_error_mm", "root_error_mm",
                                              "pose_error_mm", "median_error_mm")},
              "train_seconds": round(train_seconds, 2), "track_seconds": round(run.seconds, 2),
              "fps": round(run.fps, 2), "run": str(out / f"{cell.name}.run.npz")}
    _write_json(result_path, result)
    return result


def run_cells(todo: Sequence[Cell], out_dir: str | Path, particles: int = 1000,
              workers: int | None = None, scheduler: str | None = None,
              on_done: Callable[[dict], None] | None = None) -> list[dict[str, Any]]:
    """Run cells in parallel processes (or on the Dask cluster at ``scheduler``)."""
    results: list[dict[str, Any]] = []

    def done(result: dict) -> None:
        results.append(result)
        if on_done is not None:
            on_done(result)

    if scheduler is not None:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        with Client(scheduler) as client:
            futures = [client.submit(run_cell, c, str(out_dir), particles, key=c.name, pure=False)
                       for c in todo]
            for future in dask_completed(futures):
                done(future.result())
        return results
    workers = workers or max(1, min(len(todo), os.cpu_count() or 1))
    if workers == 1:
        for c in todo:
            done(run_cell(c, out_dir, particles))
        return results
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_cell, c, str(out_dir), particles) for c in todo]
        for future in as_completed(futures):
            done(future.result())
    return results


def collect(out_dir: str | Path) -> list[dict[str, Any]]:
    """Every finished cell result in ``out_dir``."""
    return [json.loads(p.read_text()) for p in sorted((Path(out_dir) / "cells").glob("*.json"))
            if not p.name.endswith(".run.json")]


def table(results: Sequence[dict[str, Any]]) -> tuple[list[dict[str, Any]], str]:
    """Rows (one per protocol and method: mean over seeds) and the Markdown table beside the
    paper's Table 3, then a second table splitting each mean into root and pose error."""
    rows = []
    for protocol in PROTOCOLS:
        for method in METHODS:
            mine = [r for r in results if r["protocol"] == protocol and r["method"] == method]
            if not mine:
                continue
            errors = [r["mean_error_mm"] for r in mine]
            row = {"protocol": protocol, "method": method, "seeds": len(errors),
                   "mean_error_mm": round(float(np.mean(errors)), 2),
                   "std_error_mm": round(float(np.std(errors)), 2),
                   "paper_mm": PAPER_TABLE3[protocol][method]}
            if all("root_error_mm" in r for r in mine):   # cells of older runs lack the split
                for key in ("root_error_mm", "pose_error_mm"):
                    row[key] = round(float(np.mean([r[key] for r in mine])), 2)
            rows.append(row)
    paper = {p: [f"{PAPER_TABLE3[p][m]:.2f} mm" for m in _COLUMNS] for p in PROTOCOLS}
    lines = ["| motion | GPDM (ours) | switching GPDM (ours) | GPDM graph (ours) | "
             "GPDM (paper) | switching (paper) | graph (paper) |",
             "|---|---|---|---|---|---|---|"]
    lines += _markdown_rows(rows, lambda r: f"{r['mean_error_mm']:.2f} ± "
                                            f"{r['std_error_mm']:.2f} mm ({r['seeds']})", paper)
    split = [r for r in rows if "root_error_mm" in r]
    if split:
        lines += ["", "Where the error is: root (pelvis distance on the ground) / pose (markers "
                  "relative to the pelvis), mm, mean over seeds:", "",
                  "| motion | GPDM | switching GPDM | GPDM graph |", "|---|---|---|---|"]
        lines += _markdown_rows(split, lambda r: f"{r['root_error_mm']:.1f} / "
                                                 f"{r['pose_error_mm']:.1f}")
    return rows, "\n".join(lines) + "\n"


_COLUMNS = ("gpdm", "switching", "graph")
"""The methods in the tables' column order (the paper's)."""


def _markdown_rows(rows: Sequence[dict[str, Any]], cell: Callable[[dict[str, Any]], str],
                   extra: dict[str, list[str]] | None = None) -> list[str]:
    """One Markdown row per protocol that has rows: ``cell(row)`` per method column ("—" where
    the method has none), then the protocol's ``extra`` columns."""
    lines = []
    for protocol in PROTOCOLS:
        mine = {r["method"]: r for r in rows if r["protocol"] == protocol}
        if mine:
            cells = [cell(mine[m]) if m in mine else "—" for m in _COLUMNS]
            lines.append(f"| {protocol} | " + " | ".join(cells + (extra or {}).get(protocol, []))
                         + " |")
    return lines


def plot_errors(results: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Fig. 6: per-frame error curves of the three methods (seed 0) for each protocol."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = {"graph": ("tab:red", ":"), "gpdm": ("black", "-"), "switching": ("tab:blue", "--")}
    fig, axes = plt.subplots(1, len(PROTOCOLS), figsize=(15, 3.6))
    for ax, protocol in zip(axes, PROTOCOLS, strict=True):
        for method in METHODS:
            found = [r for r in results if r["protocol"] == protocol and r["method"] == method]
            if not found:
                continue
            first = min(found, key=lambda r: r["seed"])
            err = TrackingRun.load(first["run"])["error_mm"]
            colour, line = styles[method]
            ax.plot(np.arange(1, len(err) + 1), err, line, color=colour, label=method)
        ax.set_title(protocol)
        ax.set_xlabel("frame")
        ax.set_ylabel("error (mm)")
        ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)


def plot_transitions(results: Sequence[dict[str, Any]], path: str | Path,
                     protocol: str = "gesture") -> Path:
    """Fig. 7: the share of particles in each space over time, graph vs switching (seed 0)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
    for ax, method in zip(axes, ("graph", "switching"), strict=True):
        found = [r for r in results if r["protocol"] == protocol and r["method"] == method]
        if not found:
            ax.set_visible(False)
            continue
        run = TrackingRun.load(min(found, key=lambda r: r["seed"])["run"])
        k = int(run.header["spaces"])
        space = run["particles_space"].astype(np.int64)
        share = np.stack([(space == j).mean(axis=1) for j in range(k)])
        ax.imshow(share, aspect="auto", origin="lower", cmap="magma", vmin=0, vmax=1,
                  extent=(0.5, run.n_frames + 0.5, -0.5, k - 0.5), interpolation="nearest")
        ax.plot(np.arange(1, run.n_frames + 1), share.argmax(axis=0), "c--", lw=1,
                label="space of most particles")
        ax.set_title(f"{protocol}: {method}")
        ax.set_xlabel("frame")
        ax.set_ylabel("latent space k")
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def report(out_dir: str | Path) -> dict[str, Any]:
    """Write ``table.md``, ``tracking_errors.png`` and ``tracking_transitions.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = collect(out)
    rows, markdown = table(results)
    write_text(out / "table.md", markdown)
    figures = []
    if results:
        figures = [str(plot_errors(results, out / "tracking_errors.png")),
                   str(plot_transitions(results, out / "tracking_transitions.png"))]
    return {"rows": rows, "table": markdown, "figures": figures, "cells": len(results)}


def _write_json(path: Path, data: dict[str, Any]) -> None:
    write_text(path, json.dumps(data, indent=2) + "\n")

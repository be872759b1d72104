"""The reconstruction experiment (the paper's Fig. 3 and Fig. 4) on the three protocols.

For each protocol of ARCHITECTURE section 5, learn one GPDM on all training data and the GPDM
graph, and compare their reconstruction error per training frame: Eq. 9 (pose distance of each
training pose to its mean-prediction reconstruction, Eq. 10) and the 15-marker error in mm.
Pictures: per-frame error curves of both models (Fig. 3), and the frame-distance matrix of the
training frames with the detected candidates crossed (Fig. 4).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.atomic import save_figure, write_text
from gpdmgraph.experiments.environment import describe, environment
from gpdmgraph.graph import GPDMGraph, SingleGPDM, learn_graph, learn_single
from gpdmgraph.graph.segment import PAPER_THRESHOLD, SegmentSettings
from gpdmgraph.motion.distance import pose_distance
from gpdmgraph.motion.features import FeatureSpec

PROTOCOLS = ("walking", "jogging", "gesture")
COMMAND = "gpdmgraph experiment reconstruction --out docs"


@dataclass
class ProtocolResult:
    """Both models of one protocol and their per-frame errors."""

    name: str
    spec: FeatureSpec
    sequence_lengths: list[int]
    graph: GPDMGraph
    single: SingleGPDM
    graph_seconds: float
    single_seconds: float

    def rows(self) -> list[dict]:
        """One table row per method."""
        g, s = self.graph.reconstruction_errors(), self.single.reconstruction_errors()
        gm, sm = self.graph.reconstruction_error_mm(), self.single.reconstruction_error_mm()
        common = {"protocol": self.name, "frames": int(sum(self.sequence_lengths))}
        return [
            {**common, "method": "gpdm", "mean_error": float(s.mean()),
             "mean_error_mm": float(sm.mean()), "percent_of_gpdm": 100.0, "segments": 1,
             "candidates": 0, "seconds": round(self.single_seconds, 3)},
            {**common, "method": "graph", "mean_error": float(g.mean()),
             "mean_error_mm": float(gm.mean()),
             "percent_of_gpdm": float(100.0 * g.mean() / s.mean()),
             "segments": self.graph.n_spaces, "candidates": len(self.graph.candidates),
             "seconds": round(self.graph_seconds, 3),
             "candidate_gap_frames": self.candidate_gap()},
        ]

    def candidate_gap(self) -> float:
        """Median frames between consecutive candidates of one training sequence."""
        c = self.graph.candidates
        seq = np.array([self.graph.segments[k].sequence for k in c.space])
        gaps = [np.diff(np.sort(c.frame[seq == i])) for i in range(len(self.sequence_lengths))]
        gaps = np.concatenate(gaps) if gaps else np.zeros(0)
        return float(np.median(gaps)) if len(gaps) else float("nan")


def run_protocol(name: str) -> ProtocolResult:
    """Learn both models on a protocol's training motions (the spec fitted on all of them)."""
    motions = datasets.protocol(name).training_motions()
    spec = FeatureSpec.fit(motions)
    seqs = [spec.encode(m) for m in motions]
    start = time.perf_counter()
    graph = learn_graph(spec, seqs)
    graph_seconds = time.perf_counter() - start
    start = time.perf_counter()
    single = learn_single(spec, seqs)
    single_seconds = time.perf_counter() - start
    return ProtocolResult(name, spec, [len(s) for s in seqs], graph, single, graph_seconds,
                          single_seconds)


def candidate_index(result: ProtocolResult) -> np.ndarray:
    """Candidates' indices into the stacked training frames."""
    offsets = np.concatenate([[0], np.cumsum(result.sequence_lengths)[:-1]])
    seq = np.array([result.graph.segments[k].sequence for k in result.graph.candidates.space],
                   dtype=np.int64)
    return offsets[seq] + result.graph.candidates.frame


def plot_errors(results: list[ProtocolResult], path: Path) -> Path:
    """Fig. 3: per-frame Eq. 9 error of one GPDM and of the graph, segment starts marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 1, figsize=(9, 2.6 * len(results)), squeeze=False)
    for ax, r in zip(axes[:, 0], results, strict=True):
        offsets = np.concatenate([[0], np.cumsum(r.sequence_lengths)[:-1]])
        ax.semilogy(r.single.reconstruction_errors(), color="black", lw=1.2, label="one GPDM")
        ax.semilogy(r.graph.reconstruction_errors(), color="red", lw=1.2, ls=":",
                    label="GPDM graph")
        for s in r.graph.segments:
            ax.axvline(offsets[s.sequence] + s.first, color="0.6", lw=0.8, ls="--")
        for o in offsets[1:]:
            ax.axvline(o, color="tab:blue", lw=1.2)
        ax.set_title(f"{r.name}: reconstruction error per training frame "
                     "(dashed: segment starts, blue: next sequence)", fontsize=9)
        ax.set_ylabel("Eq. 9 distance")
        ax.legend(fontsize=8, loc="lower right")
    axes[-1, 0].set_xlabel("training frame (60 Hz, sequences stacked)")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_distances(results: list[ProtocolResult], path: Path) -> Path:
    """Fig. 4: frame-distance matrices of the training frames, candidate pairs crossed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(4.6 * len(results), 4.4), squeeze=False)
    for ax, r in zip(axes[0], results, strict=True):
        Y = r.graph.training_poses()
        D = pose_distance(r.spec, Y, Y)
        im = ax.imshow(D, cmap="jet", origin="upper", interpolation="nearest")
        c = candidate_index(r)
        a, b = np.meshgrid(c, c)
        ax.plot(a.ravel(), b.ravel(), "x", color="white", ms=4, mew=1.0)
        ax.set_title(f"{r.name}: frame distances, {len(c)} candidates (x)", fontsize=9)
        ax.set_xlabel("frame")
        ax.set_ylabel("frame")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    fig.tight_layout()
    return save_figure(fig, path)





def markdown(rows: list[dict], figures: list[Path], made_on: str = "") -> str:
    """The table and the pictures as a Markdown page (``made_on``: where it was made)."""
    lines = [
        "# Reconstruction: one GPDM vs the GPDM graph (paper Fig. 3 and Fig. 4)",
        "",
        f"Made by `{COMMAND}`. Training motions of ARCHITECTURE section 5 at 60 Hz. Error of "
        "a frame: Eq. 9 (the Eq. 8 pose distance between the training pose and its "
        "mean-prediction reconstruction, Eq. 10) and the mean 15-marker distance (mm) of the "
        "two bodies at the same root; the table gives means over all training frames.",
        "",
        "| protocol | frames | method | segments | candidates | mean Eq. 9 error | "
        "mean error (mm) | % of one GPDM | learning (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['protocol']} | {r['frames']} | {r['method']} | {r['segments']} | "
            f"{r['candidates']} | {r['mean_error']:.5f} | {r['mean_error_mm']:.2f} | "
            f"{r['percent_of_gpdm']:.1f}% | {r['seconds']:.2f} |")
    th = SegmentSettings().threshold
    gaps = ", ".join(f"{r['protocol']} {r['candidate_gap_frames']:g}" for r in rows
                     if r["method"] == "graph")
    lines += ["", "The paper (HumanEva S1) reports the graph's error at 9.7%, 61.5% and 2.5% of "
              "one GPDM's for walking, jogging and gesture.", "",
              f"Segmentation threshold: TH = {th:g} in this project's Eq. 8 units (the paper's "
              f"TH = {PAPER_THRESHOLD:g} never splits walking here: one GPDM's worst walking "
              "frame is about 0.43; see `gpdmgraph/graph/segment.py`). Median frames between "
              f"consecutive candidates (60 Hz): {gaps}; a walking gait cycle is about 65 "
              "frames, so walking has one candidate per half cycle, at the extreme stride "
              "poses (the blue/red crossings of the distance matrix).", ""]
    if made_on:
        lines += [made_on, ""]
    lines += [f"![{p.stem}]({p.name})" for p in figures]
    return "\n".join(lines) + "\n"


def run_experiment(out: str | Path, protocols: tuple[str, ...] = PROTOCOLS) -> dict:
    """Run every protocol; write reconstruction.md and two reconstruction_*.png to ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = [run_protocol(name) for name in protocols]
    rows = [row for r in results for row in r.rows()]
    figures = [plot_errors(results, out / "reconstruction_errors.png"),
               plot_distances(results, out / "reconstruction_candidates.png")]
    table = out / "reconstruction.md"
    write_text(table, markdown(rows, figures, describe(environment())))
    return {"rows": rows, "table": str(table), "figures": [str(p) for p in figures]}




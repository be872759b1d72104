"""Why the GPDM graph is behind the one GPDM on jogging, frame by frame (issue #12).

    python benchmarks/root_graph_vs_gpdm.py RESULTS [--protocol jogging] [--cells 0 1 ...]
        [--tag] [--true-root] [--variants NAME ...] [--threshold TH] [--repeats R]
        [--filter KEY=VALUE ...]

``RESULTS`` is a ``gpdmgraph experiment tracking --out RESULTS`` folder. Prints:

1. **models**: per cell, the graph's spaces (training frames each, the segments' takes and
   frames), links and candidates; how many distinct graphs there are;
2. **saved runs, paired** (graph - one GPDM, same render and filter seed), per 10-frame window
   over the cells: the error, |depth| (pelvis along the line of sight), depth signed, across
   the line of sight, pelvis height and pose (markers relative to the pelvis); the graph's
   jumps per frame (links, other: candidates and take ends) and the correlation over frames of
   the graph's excess error growth with its jump traffic a few frames before; then (2b)
   graph - one GPDM frame by frame around the frame where half the graph's weight has crossed
   a segment link;
3. with ``--tag``: each cell's graph run tracked again (the same filter seed, so the same run
   to the bit) with every particle tagged by how it last changed space (link, take end,
   candidate) and how many frames ago: per kind, the weighted share of the particles in the
   10 frames after such a jump, how the likelihood rates them (weight x P, 1 = as the
   average particle), their pose error against the particles that did not jump, and the
   particles' mean speed scale per window, graph and one GPDM;
4. with ``--true-root``: graph and one GPDM tracked with every particle's root set to the true
   root each frame (what the poses alone cost), and with fixed speed scales (``speed_noise=0
   init_speed_spread=0``, what the drifting scale costs), paired per cell and filter seed;
5. with ``--variants``: the graph changed one step at a time (fixed speed scales, no candidate
   jumps, links landing refined, links landing without the particle's offset; the last two by
   a patch of ``LatentSpaces.jump`` inside this process only), paired with the graph as it is
   and with the one GPDM (the experiment's own runs when ``--repeats`` is 1);
6. with ``--threshold TH``: graphs trained again with another segmentation threshold (10: one
   space per take, no links; kept in ``--models``, never in RESULTS), tracked on the same
   renders and filter seeds, paired with the experiment's graphs.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from jogging_diagnostics import decompose, sight_frame  # noqa: E402
from retrack import overrides  # noqa: E402
from root_diagnostics import TrueRootFilter  # noqa: E402

from gpdmgraph.experiments.statistics import bootstrap_interval  # noqa: E402
from gpdmgraph.experiments.tracking import FAILURE_MM  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.track.evaluate import error_split, marker_errors  # noqa: E402
from gpdmgraph.track.filter import ParticleFilter  # noqa: E402
from gpdmgraph.track.settings import FilterSettings  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402

WINDOW = 10
AFTER = 10
"""Frames after a jump during which a particle counts as a recent jumper (section 3)."""
KINDS = ("link", "take end", "candidate")
PARTS = ("error", "depth_abs", "depth", "across", "height", "pose")


def interval(x: np.ndarray) -> str:
    low, high = bootstrap_interval(np.asarray(x, dtype=float))
    return f"{np.mean(x):+6.1f} [{low:+6.1f}, {high:+6.1f}]"


# ---- 1. models -------------------------------------------------------------------------------
def models(cells: Path, protocol: str, seeds: list[int]) -> list[str]:
    lines = ["1. models (graph: spaces = segments; frames per space; links; candidates)"]
    digests: dict[str, list[int]] = {}
    for seed in seeds:
        path = cells / f"{protocol}-graph-s{seed}.gpdmgraph.npz"
        digests.setdefault(hashlib.sha1(path.read_bytes()).hexdigest()[:10], []).append(seed)
        model = load_model(path)
        graph = dynamics_for(model, "graph")
        segs = ", ".join(f"{s.sequence}:{s.first}-{s.last}" for s in graph.segments)
        lines.append(f"  cell {seed}: {graph.n_spaces} spaces, frames {graph.frames_per_space}, "
                     f"{len(graph.links)} links, {len(graph.candidates)} candidates; segments "
                     f"(take:frames) {segs}")
    gpdm = dynamics_for(load_model(cells / f"{protocol}-gpdm-s{seeds[0]}.gpdmgraph.npz"), "gpdm")
    lines.append(f"  one GPDM: {gpdm.n_spaces} space, {gpdm.frames_per_space} frames")
    lines.append("  distinct graphs: " + "; ".join(f"{d} cells {s}" for d, s in digests.items()))
    return lines


# ---- 2. saved runs ---------------------------------------------------------------------------
def run_parts(cells: Path, protocol: str, method: str, seed: int) -> dict[str, np.ndarray]:
    run = np.load(cells / f"{protocol}-{method}-s{seed}.run.npz")
    truth = run["truth_markers"]
    ray, _ = sight_frame(cells / f"{protocol}-s{seed}-bundle" / "camera.json", truth[:, 0])
    parts = decompose(run["estimate_markers"], truth, ray)
    parts["depth_abs"] = np.abs(parts["depth"])
    parts["jumps"] = run["jumps"]
    return parts


def link_mask(cells: Path, protocol: str, seed: int) -> np.ndarray:
    graph = dynamics_for(load_model(cells / f"{protocol}-graph-s{seed}.gpdmgraph.npz"), "graph")
    mask = np.zeros((graph.n_spaces, graph.n_spaces), dtype=bool)
    for a, b in graph.links:
        mask[a, b] = True
    return mask


def saved(cells: Path, protocol: str, seeds: list[int]) -> list[str]:
    g = {s: run_parts(cells, protocol, "graph", s) for s in seeds}
    o = {s: run_parts(cells, protocol, "gpdm", s) for s in seeds}
    n = min(len(g[s]["error"]) for s in seeds)
    lines = ["2. saved runs, graph - one GPDM per 10-frame window (mean over cells, mm; depth "
             "+ = too far), graph's jumping particles per frame (links / other), cells where "
             "the graph is worse"]
    mask = {s: link_mask(cells, protocol, s) for s in seeds}
    lines.append("   frames  " + "  ".join(f"{p:>9s}" for p in PARTS) + "   links  other  worse")
    for start in range(0, n, WINDOW):
        w = slice(start, min(n, start + WINDOW))
        row = [np.mean([g[s][p][w].mean() - o[s][p][w].mean() for s in seeds]) for p in PARTS]
        link = np.mean([g[s]["jumps"][w][:, mask[s]].sum(axis=1).mean() for s in seeds])
        total = np.mean([g[s]["jumps"][w].sum(axis=(1, 2)).mean() for s in seeds])
        worse = sum(g[s]["error"][w].mean() > o[s]["error"][w].mean() for s in seeds)
        lines.append(f"   {start:3d}-{w.stop - 1:3d}  " + "  ".join(f"{x:+9.1f}" for x in row)
                     + f"  {link:6.1f} {total - link:6.1f}  {worse:2d}/{len(seeds)}")
    whole = {p: np.array([g[s][p][:n].mean() - o[s][p][:n].mean() for s in seeds])
             for p in PARTS}
    lines.append("   whole run, paired over cells: " + "; ".join(
        f"{p} {interval(whole[p])}" for p in ("error", "depth_abs", "across", "pose")))
    for name, parts in (("graph", g), ("one GPDM", o)):
        failed = [s for s in seeds if parts[s]["error"].max() > FAILURE_MM]
        lines.append(f"   {name}: mean {np.mean([parts[s]['error'].mean() for s in seeds]):.1f}"
                     f" mm, failed cells {failed}")
    # Does the graph's excess error grow after its jumps? Over frames t, the growth of
    # (graph - GPDM) error over the next 5 frames against the jump traffic at t.
    lag = 5
    for label, select in (("links", True), ("other jumps", False)):
        corr, hi, lo = [], [], []
        for s in seeds:
            diff = g[s]["error"][:n] - o[s]["error"][:n]
            growth = diff[lag:] - diff[:-lag]
            m = mask[s]
            traffic = (g[s]["jumps"][:n - lag][:, m].sum(axis=1) if select else
                       g[s]["jumps"][:n - lag][:, ~m].sum(axis=1))
            if traffic.std() > 0:
                corr.append(np.corrcoef(traffic, growth)[0, 1])
            busy = traffic > np.percentile(traffic, 80)
            if busy.any() and (~busy).any():
                hi.append(growth[busy].mean())
                lo.append(growth[~busy].mean())
        lines.append(f"   {label}: correlation of the traffic at t with the growth of graph - "
                     f"GPDM over t..t+{lag}: median {np.median(corr):+.2f} "
                     f"[{min(corr):+.2f}, {max(corr):+.2f}]; growth after the busiest 20 % "
                     f"of frames {np.mean(hi):+.2f} mm, after the rest {np.mean(lo):+.2f}")
    return lines


def around_link(cells: Path, protocol: str, seeds: list[int]) -> list[str]:
    """Graph - GPDM around the frame c where half the graph's weight has crossed a link (the
    weight in spaces that a link enters first exceeds a half)."""
    rows, crossing = [], []
    for s in seeds:
        g, o = run_parts(cells, protocol, "graph", s), run_parts(cells, protocol, "gpdm", s)
        run = np.load(cells / f"{protocol}-graph-s{s}.run.npz")
        graph = dynamics_for(load_model(cells / f"{protocol}-graph-s{s}.gpdmgraph.npz"), "graph")
        entered = np.isin(run["particles_space"], graph.links[:, 1])
        share = (run["particles_weight"] * entered).sum(axis=1)
        c = int(np.argmax(share > 0.5))
        if share[c] <= 0.5 or c < 4:
            continue
        crossing.append(c)
        rows.append({k: g[k][c - 4:c + 11] - o[k][c - 4:c + 11]
                     for k in ("error", "ankle", "height", "depth", "pose")})
    lines = [f"2b. around the link (graph - one GPDM, mean over {len(rows)} cells; crossing "
             f"frames c = {crossing}): frame - c, error, lowest ankle, pelvis height, depth, "
             "pose (mm)"]
    for i in range(0, 15, 2):
        m = {k: np.mean([r[k][i] for r in rows]) for k in rows[0]}
        lines.append(f"   {i - 4:+3d}  {m['error']:+6.1f} {m['ankle']:+6.1f} {m['height']:+6.1f}"
                     f" {m['depth']:+6.1f} {m['pose']:+6.1f}")
    return lines


# ---- 3. tagged re-track ----------------------------------------------------------------------
class TaggedFilter(ParticleFilter):
    """The filter, each particle tagged by how it last changed space and how long ago; the
    tags ride along with resampling, and no random draw changes (the same run to the bit)."""

    def init(self, *args, **kwargs):
        state = super().init(*args, **kwargs)
        n = self.settings.particles
        self._state["kind"] = np.full(n, -1, dtype=np.int64)
        self._state["age"] = np.full(n, 10**6, dtype=np.int64)
        self.log: list[dict[str, np.ndarray]] = []
        return state

    def _select(self, index: np.ndarray) -> None:
        st = self._state
        extra = {k: st[k][index] for k in ("kind", "age") if k in st}
        super()._select(index)
        st.update(extra)

    def _likelihood(self) -> None:
        super()._likelihood()
        st = self._state
        truth = self.truth_markers[self.frame]
        markers = st["markers"]
        pose = np.linalg.norm((markers - markers[:, :1]) - (truth - truth[0]), axis=-1).mean(1)
        self.log.append({"weights": st["weights"].copy(), "kind": st["kind"].copy(),
                         "age": st["age"].copy(), "pose": pose,
                         "speed": np.exp(st["log_speed"]).copy()})

    def _inter_transition(self) -> None:
        st = self._state
        model = self.model
        before = st["space"].copy()
        cont = getattr(model, "continuation", None)
        at_end = (cont.end_target[cont.phase(before, st["z"])] >= 0 if cont is not None
                  and model.n_spaces > 1 else np.zeros(len(before), dtype=bool))
        super()._inter_transition()
        after = st["space"]
        links = {(int(a), int(b)) for a, b in getattr(model, "links", np.zeros((0, 2), int))}
        is_link = np.array([(int(a), int(b)) in links for a, b in zip(before, after,
                                                                       strict=True)])
        kind = np.where(at_end & is_link, 0, np.where(at_end, 1,
                                                      np.where(after != before, 2, -1)))
        jumped = kind >= 0
        st["kind"] = np.where(jumped, kind, st["kind"])
        st["age"] = np.where(jumped, 0, st["age"] + 1)


def tagged(cells: Path, protocol: str, seeds: list[int], settings: FilterSettings) -> list[str]:
    lines = [f"3. tagged re-track (filter seed = cell): particles within {AFTER} frames after a "
             "jump, per kind: weighted share, weight x P (1 = the average particle), pose error "
             "minus the non-jumpers' (weighted, mm); then the mean speed scale per 20 frames"]
    share = {k: [] for k in KINDS}
    favour = {k: [] for k in KINDS}
    excess = {k: [] for k in KINDS}
    speeds = {"graph": [], "gpdm": []}
    for seed in seeds:
        for method in ("graph", "gpdm"):
            kind_file = "gpdm" if method == "gpdm" else "graph"
            model = load_model(cells / f"{protocol}-{kind_file}-s{seed}.gpdmgraph.npz")
            with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
                    TaggedFilter(dynamics_for(model, method), bundle, bundle.camera,
                                 settings=settings, rng=np.random.default_rng(seed)) as pf:
                pf.init()
                run = pf.run()
            saved_err = np.load(cells / f"{protocol}-{method}-s{seed}.run.npz")["error_mm"]
            same = np.array_equal(saved_err, run["error_mm"])
            speeds[method].append([f["speed"].mean() for f in pf.log])
            err = marker_errors(run["estimate_markers"], run["truth_markers"]).mean()
            lines.append(f"  cell {seed} {method}: {err:.1f} mm (saved run reproduced: {same})")
            if method != "graph":
                continue
            for k, name in enumerate(KINDS):
                s_, f_, e_ = [], [], []
                for f in pf.log:
                    w, P = f["weights"], len(f["weights"])
                    recent = (f["kind"] == k) & (f["age"] < AFTER)
                    rest = f["age"] >= AFTER
                    s_.append(w[recent].sum())
                    if recent.any():
                        f_.append(w[recent].mean() * P)
                    if w[recent].sum() > 1e-3 and w[rest].sum() > 1e-3:
                        e_.append(np.average(f["pose"][recent], weights=w[recent])
                                  - np.average(f["pose"][rest], weights=w[rest]))
                share[name].append(np.mean(s_))
                favour[name].append(np.mean(f_) if f_ else np.nan)
                excess[name].append(np.mean(e_) if e_ else np.nan)
    for name in KINDS:
        lines.append(f"  {name:9s}: share {np.mean(share[name]):5.1%}, weight x P "
                     f"{np.nanmean(favour[name]):.2f}, pose error vs non-jumpers "
                     f"{np.nanmean(excess[name]):+5.1f} mm (cells: "
                     + " ".join(f"{x:+.0f}" for x in excess[name]) + ")")
    for method, rows in speeds.items():
        m = np.mean(np.array([r[:min(map(len, rows))] for r in rows]), axis=0)
        lines.append(f"  mean speed scale, {method:5s}: "
                     + " ".join(f"{m[s:s + 20].mean():.2f}" for s in range(0, len(m), 20)))
    return lines


# ---- 4. true root, fixed scales --------------------------------------------------------------
def true_root(cells: Path, protocol: str, seeds: list[int], repeats: int,
              settings: FilterSettings) -> list[str]:
    fixed = replace(settings, speed_noise=0.0, init_speed_spread=0.0)
    variants = {"filter's root": (ParticleFilter, settings), "true root": (TrueRootFilter,
                                                                           settings),
                "fixed scales": (ParticleFilter, fixed)}
    out: dict[tuple[str, str], list[tuple[float, float, float, float]]] = {}
    for seed in seeds:
        for method in ("graph", "gpdm"):
            kind = "gpdm" if method == "gpdm" else "graph"
            model = load_model(cells / f"{protocol}-{kind}-s{seed}.gpdmgraph.npz")
            for name, (cls, s) in variants.items():
                for repeat in range(repeats):
                    with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
                            cls(dynamics_for(model, method), bundle, bundle.camera, settings=s,
                                rng=np.random.default_rng(seed + 1000 * repeat)) as pf:
                        pf.init()
                        run = pf.run()
                    e = marker_errors(run["estimate_markers"], run["truth_markers"])
                    root, pose = error_split(run["estimate_markers"], run["truth_markers"])
                    out.setdefault((name, method), []).append((float(e.mean()), root, pose,
                                                               float(e.max())))
            print(f"  (cell {seed} done)", file=sys.stderr, flush=True)
    lines = [f"4. root variants ({len(seeds)} cells x {repeats} filter seeds): mean error "
             "(root / pose) mm, failed runs; graph - one GPDM paired"]
    for name in variants:
        g, o = np.array(out[(name, "graph")]), np.array(out[(name, "gpdm")])
        lines.append(f"  {name:13s}: graph {g[:, 0].mean():5.1f} ({g[:, 1].mean():4.1f} / "
                     f"{g[:, 2].mean():4.1f}), failed {(g[:, 3] > FAILURE_MM).sum()}; one GPDM "
                     f"{o[:, 0].mean():5.1f} ({o[:, 1].mean():4.1f} / {o[:, 2].mean():4.1f}), "
                     f"failed {(o[:, 3] > FAILURE_MM).sum()}; graph - GPDM "
                     f"{interval(g[:, 0] - o[:, 0])}, pose part {interval(g[:, 2] - o[:, 2])}")
    return lines


# ---- 5. the graph's links and scales, one change at a time -----------------------------------
def _jump_without_link_offset(original):
    """``LatentSpaces.jump`` with the offset of particles at their space's last frame (links
    and take ends, the jumps passed with ``refined`` False) dropped: they land on the landing
    point itself (plus the landing noise, the same draws)."""
    def jump(self, phase, target, space, z, refined, rng):
        z = np.array(z, dtype=float)
        at_end = ~np.asarray(refined, dtype=bool)
        z[at_end] = self.continuation.Z[phase[at_end]]
        return original(self, phase, target, space, z, refined, rng)
    return jump


def _jump_refining_links(original):
    """``LatentSpaces.jump`` refining the landings of links and take ends (and no others)."""
    def jump(self, phase, target, space, z, refined, rng):
        return original(self, phase, target, space, z, ~np.asarray(refined, dtype=bool), rng)
    return jump


VARIANTS = {
    "no link offset": ({}, {}, _jump_without_link_offset),
    "links refined (3 steps)": ({}, {"landing_refine_steps": 3}, _jump_refining_links),
    "no candidate jumps": ({}, {"jump_rate": 0.0}, None),
    "fixed speed scales": ({"speed_noise": 0.0, "init_speed_spread": 0.0}, {}, None),
}
"""label -> (FilterSettings changes, TransitionSettings changes, patch of LatentSpaces.jump)."""


def graph_runs(cells: Path, protocol: str, seeds: list[int], repeats: int,
               settings: FilterSettings, method: str = "graph", transition: dict | None = None,
               patch=None) -> list[np.ndarray]:
    """Per-frame errors of each cell x filter seed (the cell's seed, + 1000, ...)."""
    from gpdmgraph.graph.spaces import LatentSpaces

    if repeats == 1 and transition is None and patch is None \
            and settings == FilterSettings(particles=1000):
        # the experiment's own runs: the filter reproduces them to the bit (section 3 checks)
        return [np.load(cells / f"{protocol}-{method}-s{seed}.run.npz")["error_mm"]
                for seed in seeds]
    original = LatentSpaces.jump
    if patch is not None:
        LatentSpaces.jump = patch(original)
    try:
        out = []
        for seed in seeds:
            kind = "gpdm" if method == "gpdm" else "graph"
            model = load_model(cells / f"{protocol}-{kind}-s{seed}.gpdmgraph.npz")
            model.settings = replace(model.settings, **(transition or {}))
            for repeat in range(repeats):
                with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
                        ParticleFilter(dynamics_for(model, method), bundle, bundle.camera,
                                       settings=settings,
                                       rng=np.random.default_rng(seed + 1000 * repeat)) as pf:
                    run = pf.run()
                out.append(marker_errors(run["estimate_markers"], run["truth_markers"]))
        return out
    finally:
        LatentSpaces.jump = original


def variants(cells: Path, protocol: str, seeds: list[int], repeats: int,
             settings: FilterSettings, names: list[str]) -> list[str]:
    base = graph_runs(cells, protocol, seeds, repeats, settings)
    gpdm = graph_runs(cells, protocol, seeds, repeats, settings, method="gpdm")
    b, o = np.array([e.mean() for e in base]), np.array([e.mean() for e in gpdm])

    def summary(errs: list[np.ndarray]) -> str:
        m = np.array([e.mean() for e in errs])
        start = np.mean([e[:30].mean() for e in errs])
        w = np.mean([e[60:70].mean() for e in errs])
        late = np.mean([e[80:].mean() for e in errs])
        failed = sum(e.max() > FAILURE_MM for e in errs)
        return (f"{m.mean():5.1f} mm, frames 0-29 {start:5.1f}, 60-69 {w:5.1f}, 80- "
                f"{late:5.1f}, failed {failed}/{len(errs)}")

    lines = [f"5. the graph changed one step at a time ({len(seeds)} cells x {repeats} filter "
             "seeds), paired with the graph as it is and with the one GPDM"]
    lines.append(f"  graph as it is         : {summary(base)}")
    lines.append(f"  one GPDM               : {summary(gpdm)}; graph - GPDM {interval(b - o)}")
    for name in names:
        filt, trans, patch = VARIANTS[name]
        errs = graph_runs(cells, protocol, seeds, repeats, replace(settings, **filt),
                          transition=trans, patch=patch)
        m = np.array([e.mean() for e in errs])
        lines.append(f"  {name:23s}: {summary(errs)}; - graph {interval(m - b)}, - GPDM "
                     f"{interval(m - o)}")
        print(lines[-1], file=sys.stderr, flush=True)
    return lines


# ---- 6. another segmentation -----------------------------------------------------------------
def segmentation(cells: Path, protocol: str, seeds: list[int], repeats: int,
                 settings: FilterSettings, threshold: float, models_dir: Path) -> list[str]:
    """Graphs trained again with another Table 1 threshold (the cell's seed; saved in
    ``models_dir``, never in the experiment), tracked on the cells' renders."""
    from gpdmgraph import datasets
    from gpdmgraph.graph import learn_model
    from gpdmgraph.graph.io import save_model
    from gpdmgraph.graph.segment import SegmentSettings

    models_dir.mkdir(parents=True, exist_ok=True)
    lines = [f"6. the graph segmented with threshold {threshold} (default "
             f"{SegmentSettings().threshold}), {len(seeds)} cells x {repeats} filter seeds"]
    new, base = [], []
    for seed in seeds:
        path = models_dir / f"{protocol}-graph-th{threshold:g}-s{seed}.gpdmgraph.npz"
        if not path.is_file():
            model = learn_model(datasets.protocol(protocol).training_motions(), "graph",
                                SegmentSettings(seed=seed, threshold=threshold))
            save_model(model, path)
        graph = dynamics_for(load_model(path), "graph")
        lines.append(f"  cell {seed}: {graph.n_spaces} spaces, frames {graph.frames_per_space}, "
                     f"{len(graph.links)} links, {len(graph.candidates)} candidates")
        for repeat in range(repeats):
            for out, model_path in ((new, path),
                                    (base, cells / f"{protocol}-graph-s{seed}.gpdmgraph.npz")):
                with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
                        ParticleFilter(dynamics_for(load_model(model_path), "graph"), bundle,
                                       bundle.camera, settings=settings,
                                       rng=np.random.default_rng(seed + 1000 * repeat)) as pf:
                    run = pf.run()
                out.append(marker_errors(run["estimate_markers"], run["truth_markers"]))
        print(lines[-1], file=sys.stderr, flush=True)
    m, b = np.array([e.mean() for e in new]), np.array([e.mean() for e in base])
    lines.append(f"  graph {b.mean():.1f} mm (failed {sum(e.max() > FAILURE_MM for e in base)}) "
                 f"-> {m.mean():.1f} (failed {sum(e.max() > FAILURE_MM for e in new)}), paired "
                 f"{interval(m - b)}; frames 55-69 {np.mean([e[55:70].mean() for e in base]):.1f}"
                 f" -> {np.mean([e[55:70].mean() for e in new]):.1f}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--protocol", default="jogging")
    parser.add_argument("--cells", type=int, nargs="*", default=list(range(10)))
    parser.add_argument("--tag", action="store_true", help="section 3 (re-tracks every cell)")
    parser.add_argument("--true-root", action="store_true", help="section 4 (re-tracks)")
    parser.add_argument("--repeats", type=int, default=1, help="filter seeds in section 4")
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="numeric FilterSettings fields to replace")
    parser.add_argument("--variants", nargs="*", choices=list(VARIANTS), metavar="NAME",
                        help="section 5: the graph with these changes (" + "; ".join(VARIANTS)
                        + "), re-tracked with --repeats filter seeds per cell")
    parser.add_argument("--threshold", type=float,
                        help="section 6: graphs trained again with this segmentation threshold")
    parser.add_argument("--models", type=Path, default=Path("/tmp/root-graph-models"),
                        help="where section 6 keeps its models")
    args = parser.parse_args()
    cells = args.results / "cells"
    if not cells.is_dir():
        raise SystemExit(f"{cells}: no such folder (give a tracking experiment's --out)")
    settings = FilterSettings(particles=1000, **overrides(args.filter_settings, FilterSettings,
                                                          "--filter"))
    print("\n".join(models(cells, args.protocol, args.cells)), flush=True)
    print("\n".join(saved(cells, args.protocol, args.cells)), flush=True)
    print("\n".join(around_link(cells, args.protocol, args.cells)), flush=True)
    if args.tag:
        print("\n".join(tagged(cells, args.protocol, args.cells, settings)), flush=True)
    if args.variants:
        print("\n".join(variants(cells, args.protocol, args.cells, args.repeats, settings,
                                  args.variants)), flush=True)
    if args.threshold is not None:
        print("\n".join(segmentation(cells, args.protocol, args.cells, args.repeats, settings,
                                      args.threshold, args.models)), flush=True)
    if args.true_root:
        print("\n".join(true_root(cells, args.protocol, args.cells, args.repeats, settings)),
              flush=True)


if __name__ == "__main__":
    main()

"""Why and where the body is lost on gesture v2 (issue #12), measured inside the filter.

On an experiment's saved cells (``gpdmgraph experiment tracking --out RESULTS``; same models,
renders and filter seeds as ``benchmarks/retrack.py``):

0. **training**: how far each test pose lies from the nearest training pose (mm and Eq. 8).
1. **scores**: every frame, the log-likelihood (the filter's own, on that frame) of the truth
   (the true markers), of the best particle, of the particle nearest the truth and of the
   estimate (the weighted mean markers), with the errors (mm) and the best particle's heading
   error; then the frame where the run goes wrong (error first over ``--lost-mm``) and what the
   four terms say there. Truth clearly above every particle: the search does not propose it;
   truth no higher than the estimate: the likelihood prefers the wrong body.
2. **one true coordinate at a time**: the same run with, after every root move, the particles'
   heading set to the true heading, their ground position to the true one, both (the true
   root), the heading rate (the decoded velocity term that turns the root) replaced by the true
   one, or a share of the particles re-seeded (Eqs. 11-14) on the true pose of the next frame
   (the latent phase).
3. **heading**: the likelihood of the true pose at the true root turned by a few angles about
   the vertical, so how sharply the likelihood pins the heading of a turning body.

    python benchmarks/gesture_diagnostics.py RESULTS [--protocol gesture] [--method graph]
        [--cells 0 1 2] [--every 5] [--parts training scores coordinates heading]
        [--filter KEY=VALUE ...]

"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from retrack import overrides

from gpdmgraph.graph import dynamics_for
from gpdmgraph.graph.io import load_model
from gpdmgraph.motion.features import ROOT_TERMS
from gpdmgraph.track.evaluate import marker_errors
from gpdmgraph.track.filter import ParticleFilter, fit_root, true_poses
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.likelihood import likelihood_terms, log_likelihood

SETTINGS = FilterSettings(particles=1000)
"""The filter's settings in every part (``--filter`` replaces fields)."""
TURNS_RAD = (-np.pi, -1.0, -0.5, -0.25, -0.1, 0.1, 0.25, 0.5, 1.0)


def true_root_path(pf: ParticleFilter) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2) ground and (T,) heading of the true poses' velocity terms from the fitted start."""
    poses = pf.truth_poses
    start = fit_root(pf.spec.markers(poses[:1], np.zeros((1, 2)), np.zeros(1))[0],
                     pf.truth_markers[0])
    return pf.spec.integrate_root(poses, start)


def wrap(angle: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


class ScoringFilter(ParticleFilter):
    """The filter, recording per frame the scores of the truth, the particles and the estimate."""

    def _likelihood(self) -> None:
        super()._likelihood()
        st, t = self._state, self.frame
        obs = self._last_obs
        truth = self.truth_markers[t]
        candidates = np.concatenate([truth[None], self._pending["markers"][None],
                                     st["markers"]])
        terms = likelihood_terms(candidates, obs, self.camera, self.body,
                                 self.settings.likelihood)
        ll = log_likelihood(candidates, obs, self.camera, self.body, self.settings.likelihood)
        particle_ll = ll[2:]
        errors = marker_errors(st["markers"], np.broadcast_to(truth, st["markers"].shape))
        best, nearest = int(np.argmax(particle_ll)), int(np.argmin(errors))
        if not hasattr(self, "_root_path"):
            self._root_path = true_root_path(self)
        heading = self._root_path[1][t]
        turned = self.spec.markers(st["poses"], st["ground"], np.full(len(errors), heading))
        at_true_heading = log_likelihood(turned, obs, self.camera, self.body,
                                         self.settings.likelihood)
        self.scores = getattr(self, "scores", [])
        self.scores.append({
            "truth": ll[0], "estimate": ll[1], "best": particle_ll[best],
            "best_at_true_heading": float(at_true_heading.max()),
            "nearest": particle_ll[nearest], "err_estimate": float(marker_errors(
                self._pending["markers"][None], truth[None])[0]),
            "err_best": errors[best], "err_nearest": errors[nearest],
            "heading_best": float(wrap(st["heading"][best] - heading)),
            "heading_nearest": float(wrap(st["heading"][nearest] - heading)),
            "terms_truth": {k: float(v[0]) for k, v in terms.items()},
            "terms_best": {k: float(v[2 + best]) for k, v in terms.items()},
            "rate_truth": float(self.truth_poses[t, -1]),
            "rate_best": float(st["poses"][best, -1])})

    def _observation(self):
        self._last_obs = super()._observation()
        return self._last_obs


class TrueCoordinateFilter(ParticleFilter):
    """The filter with one coordinate of every particle made true after each root move."""

    coordinate = "none"
    reseed_share = 0.1

    def _intra_transition(self) -> None:
        if not hasattr(self, "_root_path"):
            self._root_path = true_root_path(self)
        t = min(self.frame + 1, len(self.truth_poses) - 1)
        st = self._state
        if self.coordinate == "heading rate":
            st["poses"][:, -1] = self.truth_poses[self.frame, -1]
        super()._intra_transition()
        ground, heading = self._root_path
        if self.coordinate in ("heading", "root"):
            st["heading"][:] = heading[t]
        if self.coordinate in ("ground", "root"):
            st["ground"][:] = ground[t]
        if self.coordinate == "latent":
            n = int(round(self.reseed_share * len(st["heading"])))
            pick = self.rng.choice(len(st["heading"]), n, replace=False)
            space, z = self.model.initial_particles(self.truth_poses[t], n, self.rng)
            st["space"][pick] = space[:n]
            st["z"][pick] = z[:n]


def open_cell(results: Path, protocol: str, method: str, cell: int):
    kind = "gpdm" if method == "gpdm" else "graph"
    model = load_model(results / "cells" / f"{protocol}-{kind}-s{cell}.gpdmgraph.npz")
    return dynamics_for(model, method), results / "cells" / f"{protocol}-s{cell}-bundle"


def scores(results: Path, protocol: str, method: str, cell: int, every: int,
           lost_mm: float) -> list[str]:
    dynamics, path = open_cell(results, protocol, method, cell)
    with CaptureBundle.open(path) as bundle, \
            ScoringFilter(dynamics, bundle, bundle.camera, settings=SETTINGS,
                          rng=np.random.default_rng(cell)) as pf:
        pf.run()
        rows = pf.scores
    lines = [f"{protocol} {method} cell {cell} (filter seed {cell}): log-likelihood truth / best "
             "/ nearest / estimate / best of the particles' poses put at the true heading; error "
             "(mm) estimate / best / nearest; heading of best and nearest minus true (rad); "
             "heading rate true / best (rad/s)"]
    for t, r in enumerate(rows):
        if t % every == 0:
            lines.append(f"  {t:3d}  {r['truth']:7.2f} {r['best']:7.2f} {r['nearest']:7.2f} "
                         f"{r['estimate']:7.2f} {r['best_at_true_heading']:7.2f}   "
                         f"{r['err_estimate']:5.0f} {r['err_best']:5.0f} "
                         f"{r['err_nearest']:5.0f}   {r['heading_best']:+5.2f} "
                         f"{r['heading_nearest']:+5.2f}   {r['rate_truth']:+5.2f} "
                         f"{r['rate_best']:+5.2f}")
    lost = next((t for t, r in enumerate(rows) if r["err_estimate"] > lost_mm), None)
    above = np.mean([r["truth"] > r["best"] for r in rows])
    lines.append(f"  truth above the best particle in {100 * above:.0f} % of frames; mean "
                 f"truth - best {np.mean([r['truth'] - r['best'] for r in rows]):+.2f}")
    if lost is not None:
        r = rows[lost]
        terms = "  ".join(f"{k} {r['terms_truth'][k]:.3f}/{r['terms_best'][k]:.3f}"
                          for k in r["terms_truth"])
        lines.append(f"  first frame over {lost_mm:.0f} mm: {lost}; truth - best "
                     f"{r['truth'] - r['best']:+.2f}; costs truth/best: {terms}")
    return lines


COORDINATES = ("none", "heading", "ground", "root", "heading rate", "latent")


def coordinates(results: Path, protocol: str, method: str, cells: list[int]) -> list[str]:
    lines = [f"{protocol} {method}: mean error (mm) with one true coordinate per frame, cells "
             f"{cells} (filter seed = cell); failed = some frame > 150 mm"]
    for coordinate in COORDINATES:
        errs, fails = [], 0
        for cell in cells:
            dynamics, path = open_cell(results, protocol, method, cell)
            with CaptureBundle.open(path) as bundle:
                pf = TrueCoordinateFilter(dynamics, bundle, bundle.camera,
                                          settings=SETTINGS,
                                          rng=np.random.default_rng(cell))
                pf.coordinate = coordinate
                with pf:
                    run = pf.run()
            e = marker_errors(run["estimate_markers"], run["truth_markers"])
            errs.append(float(e.mean()))
            fails += int(e.max() > 150.0)
        lines.append(f"  {coordinate:13s} " + " ".join(f"{e:6.1f}" for e in errs)
                     + f"   mean {np.mean(errs):6.1f}, failed {fails}/{len(cells)}")
    return lines


def heading(results: Path, protocol: str, cell: int, every: int) -> list[str]:
    dynamics, path = open_cell(results, protocol, "gpdm", cell)
    with CaptureBundle.open(path) as bundle:
        pf = ParticleFilter(dynamics, bundle, bundle.camera, settings=SETTINGS,
                            rng=np.random.default_rng(cell))
        with pf:
            pf.init()
            ground, head = true_root_path(pf)
            poses = pf.truth_poses.copy()
            poses[:, pf.spec.dim - len(ROOT_TERMS)] += pf.height_offset
            lines = [f"{protocol} cell {cell}: log-likelihood of the true pose at the true root "
                     "turned by " + ", ".join(f"{a:+.2f}" for a in TURNS_RAD)
                     + " rad, minus at the true heading"]
            drops = []
            for t in range(0, len(poses), every):
                obs = bundle.observation(t)
                h = head[t] + np.array((0.0, *TURNS_RAD))
                m = pf.spec.markers(np.repeat(poses[t:t + 1], len(h), 0),
                                    np.repeat(ground[t:t + 1], len(h), 0), h)
                ll = log_likelihood(m, obs, bundle.camera, pf.body)
                drops.append(ll[1:] - ll[0])
                lines.append(f"  {t:3d} " + " ".join(f"{d:+6.2f}" for d in drops[-1]))
            lines.append("  mean " + " ".join(f"{d:+6.2f}" for d in np.mean(drops, axis=0)))
    return lines


def training(results: Path, protocol: str, cell: int, every: int) -> list[str]:
    """How far each test pose lies from the model's nearest training pose: mm (15 markers,
    pelvis-relative, both at heading 0) and Eq. 8."""
    dynamics, path = open_cell(results, protocol, "graph", cell)
    with CaptureBundle.open(path) as bundle:
        poses = true_poses(bundle.truth, dynamics.spec)
    spec, train = dynamics.spec, dynamics.training_poses()

    def relative(x: np.ndarray) -> np.ndarray:
        m = spec.markers(x, np.zeros((len(x), 2)), np.zeros(len(x)))
        return m - m[:, :1]

    mm = np.linalg.norm(relative(poses)[:, None] - relative(train)[None], axis=-1).mean(-1)
    eq8 = dynamics._distances(dynamics._quats, spec.joint_quaternions(poses))
    near_mm, near_eq8 = mm.min(axis=1), eq8.min(axis=1)
    lines = [f"{protocol} cell {cell}: nearest training pose to each test pose, mm / Eq. 8; "
             "true heading rate (rad/s)"]
    lines += [f"  {t:3d}  {near_mm[t]:5.0f} {near_eq8[t]:6.3f}  {poses[t, -1]:+5.2f}"
              for t in range(0, len(poses), every)]
    fast = np.abs(poses[:, -1]) > 4.0
    lines.append(f"  median over the test {np.median(near_mm):.0f} mm / {np.median(near_eq8):.3f}"
                 f"; where |heading rate| > 4 rad/s {np.median(near_mm[fast]):.0f} mm / "
                 f"{np.median(near_eq8[fast]):.3f}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("results", type=Path, help="a `gpdmgraph experiment tracking` folder")
    parser.add_argument("--protocol", default="gesture")
    parser.add_argument("--method", default="graph", choices=("graph", "gpdm", "switching"))
    parser.add_argument("--cells", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--every", type=int, default=5, help="print every N-th frame")
    parser.add_argument("--lost-mm", type=float, default=100.0)
    parser.add_argument("--parts", nargs="+",
                        default=["training", "scores", "coordinates", "heading"],
                        choices=("training", "scores", "coordinates", "heading"))
    parser.add_argument("--filter", dest="changes", nargs="*", default=[], metavar="KEY=VALUE",
                        help="numeric FilterSettings fields to replace (e.g. relocate_share=0)")
    args = parser.parse_args()
    global SETTINGS
    SETTINGS = replace(SETTINGS, **overrides(args.changes, FilterSettings, "--filter"))
    if "training" in args.parts:
        print("\n".join(training(args.results, args.protocol, args.cells[0], args.every)))
    if "scores" in args.parts:
        for cell in args.cells:
            print("\n".join(scores(args.results, args.protocol, args.method, cell, args.every,
                                   args.lost_mm)), flush=True)
    if "coordinates" in args.parts:
        print("\n".join(coordinates(args.results, args.protocol, args.method, args.cells)),
              flush=True)
    if "heading" in args.parts:
        print("\n".join(heading(args.results, args.protocol, args.cells[0], args.every)))


if __name__ == "__main__":
    main()

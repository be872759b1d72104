"""How good can a jump's landing be? Lower bounds and a breakdown of the one-step jump error.

Run: ``python benchmarks/jump_bounds.py`` (30-45 s: it learns the walking graph of
``benchmarks/transitions.py``, CMU 07_01 + 07_02 at 60 Hz, seed 0; ``--model FILE`` reuses a
saved one). At every frame where ``benchmarks/transitions.py`` measures a jump (a particle on a
training frame g, inside its space, with a candidate exit open), every exit the graph can take
there is weighted as the graph weighs it (the frame by its leaving probability, the exit by its
share), noise-free, and the pose after the jump and one intra-transition is compared by Eq. 8
with the training sequence's next pose (the truth). Rows, each a weighted mean over the jumps:

* ``staying``: no jump, the particle's own space's one-step prediction;
* ``(a) best frame``: the best single training frame of the exit's destination space;
* ``(a') best frame, any other space``: the best training frame outside the particle's space;
* ``(b) best decodable point``: the destination GP's decoded mean at the latent point that best
  matches the truth (least squares in d=3 on Eq. 8's residuals, started at the 3 best frames);
* ``(b') best landing``: the best latent point to *land on*, i.e. after the destination's own
  dynamics step (what a landing rule could reach at best);
* ``(c) target's pose``: the windowed-match target frame's training pose (the choice alone);
* ``(c') target, GP step``: landing on the target's landing point (no offset, as in this
  benchmark the particle sits on its frame) and one intra-transition: what the graph does;
* a second table: the same, ``AHEAD`` frames on (mean dynamics from the landing), whether a
  landing goes on with the motion, not only matches one pose;
* ``refined``: (c') after the landing refinement (``LatentSpaces.refine_landing``): the latent
  point moved so that the destination's decoded next pose matches the particle's own predicted
  next pose (never the truth).

The particle's offset is zero here (it sits on its training frame), so the offset's share of
the error is measured apart: ``offset`` rows land particles displaced by the landing noise's
std (5 % of the source space's spread) and report the change of error they cause.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from gpdmgraph import datasets
from gpdmgraph.graph import learn_graph
from gpdmgraph.graph.io import load_model
from gpdmgraph.graph.refine import next_pose
from gpdmgraph.motion.distance import joint_weights, paired_distance
from gpdmgraph.motion.features import FeatureSpec

AHEAD = 5
"""Frames on at which the second table compares the motion after a jump (its continuation)."""


def learn():
    motions = [datasets.load("07_01", fps=60), datasets.load("07_02", fps=60)]
    spec = FeatureSpec.fit(motions)
    return learn_graph(spec, [spec.encode(m) for m in motions])


def jump_cases(graph) -> list[tuple[int, int, float]]:
    """(phase g, target n, weight) of every exit a particle sitting on frame g can take."""
    cont = graph.continuation
    s = graph.settings
    targets, costs = graph._exits
    tl = cont.timeline
    out = []
    for g in range(len(tl.space)):
        if cont.end_target[g] >= 0 or tl.next[g] < 0:
            continue
        c = costs[g]
        p = np.where(c < s.jump_threshold, s.jump_rate * np.exp(-c / s.jump_scale), 0.0)
        if p.max() <= 0:
            continue
        for i in np.flatnonzero(p > 0):
            out.append((g, int(targets[g, i]), float(p.max() * p[i] / p.sum())))
    return out


def eq8_residual(graph, truth_q: np.ndarray):
    """Residuals whose squared sum is Eq. 8 of a pose to the truth."""
    w = np.sqrt(joint_weights(graph.spec))

    def residual(pose: np.ndarray) -> np.ndarray:
        q = graph.spec.joint_quaternions(pose[None])[0]
        dots = np.abs(np.sum(q * truth_q, axis=-1))
        return w * np.arccos(np.clip(dots, 0.0, 1.0))

    return residual


def best_point(graph, k: int, truth: np.ndarray, through_dynamics: bool) -> float:
    """The least Eq. 8 error to ``truth`` of space k's decoded mean (after one mean dynamics
    step when ``through_dynamics``), over its latent points."""
    g = graph.gpdms[k]
    res = eq8_residual(graph, graph.spec.joint_quaternions(truth[None])[0])

    def pose(z: np.ndarray) -> np.ndarray:
        zz = g.predict_next(z[None])[0] if through_dynamics else z[None]
        return g.pose_mean(zz)[0]

    d = paired_distance(graph.spec, g.Y_, np.repeat(truth[None], len(g.Y_), 0))
    best = np.inf
    for m in np.argsort(d)[:3]:
        start = g.Z_[m - 1] if through_dynamics and m > 0 else g.Z_[m]
        fit = least_squares(lambda z: res(pose(z)), start, diff_step=1e-4, max_nfev=60)
        best = min(best, float(np.sum(fit.fun ** 2)))
    return best


def measure(graph, rng: np.random.Generator, refine: bool) -> dict[str, float]:
    cont = graph.continuation
    tl = cont.timeline
    Y = graph.training_poses()
    Z = cont.Z
    cases = jump_cases(graph)
    rows: dict[str, list[float]] = {}
    rows5: dict[str, list[float]] = {}
    weights, weights5 = [], []

    def add(key: str, value: float) -> None:
        rows.setdefault(key, []).append(value)

    def one_step(k: int, z: np.ndarray) -> np.ndarray:
        return next_pose(graph.gpdms[k], z)

    def ahead(k: int, z: np.ndarray, steps: int) -> np.ndarray:
        for _ in range(steps):
            z = graph.gpdms[k].predict_next(z)[0]
        return graph.gpdms[k].pose_mean(z)

    later = tl.shifted(AHEAD)
    spread = cont.spread
    for g, n, w in cases:
        k, k2 = int(tl.space[g]), int(tl.space[n])
        truth = Y[tl.next[g]][None]
        weights.append(w)
        add("staying", paired_distance(graph.spec, one_step(k, Z[g][None]), truth)[0])
        others = tl.space != k
        d_all = paired_distance(graph.spec, Y, np.repeat(truth, len(Y), 0))
        add("(a) best frame, destination space", d_all[tl.space == k2].min())
        add("(a') best frame, any other space", d_all[others].min())
        add("(b) best decodable point", best_point(graph, k2, truth[0], False))
        add("(b') best landing point", best_point(graph, k2, truth[0], True))
        add("(c) target's training pose", d_all[n])
        dest, landed = cont.land(np.array([g]), np.array([n]), Z[g][None])
        add("(c') target, GP step (graph now)", paired_distance(
            graph.spec, one_step(k2, landed), truth)[0])
        # The offset's share: particles displaced by 5 % of their space's spread.
        z_off = Z[g][None] + 0.05 * spread[k] * rng.standard_normal((16, Z.shape[1]))
        truth16 = np.repeat(truth, 16, 0)
        stay_off = paired_distance(graph.spec, one_step(k, z_off), truth16).mean()
        add("staying, offset 5 % spread", stay_off)
        _, landed_off = cont.land(np.full(16, g), np.full(16, n), z_off)
        add("(c') with offset 5 % spread", paired_distance(
            graph.spec, one_step(k2, landed_off), truth16).mean())
        ok = later[g] >= 0
        truth5 = Y[later[g]][None]
        if ok:
            add5 = {"staying": ahead(k, Z[g][None], AHEAD),
                    "(c')": ahead(k2, landed, AHEAD)}
        if refine:
            own = one_step(k, Z[g][None])
            z_ref = graph.refine_landing(np.array([k2]), landed, own)
            add("refined (c')", paired_distance(graph.spec, one_step(k2, z_ref), truth)[0])
            if ok:
                add5["refined (c')"] = ahead(k2, z_ref, AHEAD)
            own16 = one_step(k, z_off)
            z_ref16 = graph.refine_landing(np.full(16, k2), landed_off, own16)
            add("refined (c') with offset 5 % spread", paired_distance(
                graph.spec, one_step(k2, z_ref16), truth16).mean())
        if ok:
            weights5.append(w)
            for key, pose in add5.items():
                rows5.setdefault(key, []).append(paired_distance(graph.spec, pose, truth5)[0])
    w = np.array(weights) / np.sum(weights)
    w5 = np.array(weights5) / np.sum(weights5)
    return ({key: float(w @ np.array(v)) for key, v in rows.items()},
            {key: float(w5 @ np.array(v)) for key, v in rows5.items()}, len(cases))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", help="a saved walking graph instead of learning one")
    parser.add_argument("--steps", type=int, default=3,
                        help="landing refinement's Gauss-Newton steps (0: no refined rows)")
    args = parser.parse_args()
    start = time.perf_counter()
    graph = load_model(args.model) if args.model else learn()
    graph.settings = replace(graph.settings, landing_noise=0.0, dynamics_noise=0.0,
                             landing_refine_steps=args.steps)
    refine = graph.settings.landing_refine_steps > 0
    out, out5, jumps = measure(graph, np.random.default_rng(0), refine)
    print(f"walking graph: {graph.n_spaces} spaces, {jumps} (frame, exit) jumps, "
          f"weighted as the graph takes them ({time.perf_counter() - start:.1f} s)")
    for title, table in (("one-step Eq. 8 to the truth", out),
                         (f"Eq. 8 {AHEAD} frames on (mean dynamics)", out5)):
        stay = table["staying"]
        print(f"{title:42s} {'mean':>9s} {'/ staying':>10s}")
        for key, value in table.items():
            print(f"{key:42s} {value:9.5f} {value / stay:10.2f}")
    print("target: a jump's one-step error at most 2x staying")


if __name__ == "__main__":
    main()

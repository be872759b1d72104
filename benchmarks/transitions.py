"""What an inter-transition does to the motion: one-step measurements on the walking graph.

Run: ``python benchmarks/transitions.py`` (about a minute: it learns the graph of CMU 07_01 +
07_02 at 60 Hz, seed 0, then measures). ``--model FILE`` reuses a saved graph
(``gpdmgraph train ... --method graph``). Every measurement is noise-free except where it says
so (landing noise and dynamics noise set to 0; the jump draws themselves stay random, 2000
copies per frame). Prints, for the code as it is, next to the numbers recorded before the
issue #12 rewrite (``benchmarks/transitions_before.json``, measured with this script on commit
4060ec3, its one import of ``learn_graph`` from ``gpdmgraph.graph.model``, the module then):

* jumps per 150 frames for a particle that follows a training motion (its latent point and
  pose the training frame's, every frame of every training sequence); links counted apart;
* the one-step Eq. 8 error (pose after inter- and intra-transition against the training
  sequence's next pose) after jumping against staying, at the frames where a jump is possible
  inside a space, weighted by how many copies jump there (target: jumping at most 2x staying);
  and after going through a segment's end (link), where staying would leave the training data;
* mean |change of decoded pelvis height| (mm) a jump makes: the pose after jumping against the
  pose after staying, one frame on, weighted alike (target under 3 mm), and root tilt (deg);
* the share of particle steps whose latent speed is under 20 % of the space's training speed,
  over 150 noise-free frames from every training frame (target under 1 %), and the share of
  particles that are that slow at the last of those frames (frozen particles pile up there);
* the seed weights of Eqs. 11-14 for the first test pose (CMU 07_05 frame 1);
* milliseconds of one inter-transition at 1000 particles (issue #15's budget: 2 ms);
* the jump's rows again with the landing refinement on (``*_refined``: 3 Gauss-Newton steps,
  ``TransitionSettings.landing_refine_steps``, off by default; ``benchmarks/jump_bounds.py``
  says how far any landing could go).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from gpdmgraph import datasets
from gpdmgraph.graph import learn_graph
from gpdmgraph.graph.io import load_model
from gpdmgraph.motion.distance import paired_distance
from gpdmgraph.motion.features import FeatureSpec

BEFORE = Path(__file__).with_name("transitions_before.json")
COPIES = 2000
REFINE_STEPS = 3
"""Gauss-Newton steps of the landing refinement for the ``*_refined`` rows."""
HEIGHT = -6  # root height (mm) in the pose vector
PITCH, ROLL = -5, -4


def learn() -> object:
    motions = [datasets.load("07_01", fps=60), datasets.load("07_02", fps=60)]
    spec = FeatureSpec.fit(motions)
    return learn_graph(spec, [spec.encode(m) for m in motions])


def quiet(graph) -> object:
    """The graph with landing and dynamics noise off (rates and thresholds unchanged)."""
    graph.settings = replace(graph.settings, landing_noise=0.0, dynamics_noise=0.0)
    return graph


def timeline(graph) -> list[dict]:
    """Every training sequence as (space, latent, pose) per frame, in time order."""
    seqs: dict[int, list] = {}
    for k, seg in enumerate(graph.segments):
        g = graph.gpdms[k]
        for t in range(seg.n_frames):
            seqs.setdefault(seg.sequence, []).append((seg.first + t, k, g.Z_[t], g.Y_[t]))
    out = []
    for rows in seqs.values():
        rows.sort(key=lambda r: r[0])
        out.append({"space": np.array([r[1] for r in rows]), "z": np.array([r[2] for r in rows]),
                    "pose": np.array([r[3] for r in rows])})
    return out


def follow(graph, rng: np.random.Generator) -> dict:
    """Jump counts, one-step errors and root changes along every training sequence."""
    spec = graph.spec
    jumps = links = frames = 0
    err_jump, err_stay, err_link, weight, dh, dtilt = [], [], [], [], [], []
    for seq in timeline(graph):
        T = len(seq["space"])
        for t in range(T - 1):
            k = int(seq["space"][t])
            space = np.full(COPIES, k)
            z = np.repeat(seq["z"][t][None], COPIES, axis=0)
            poses = np.repeat(seq["pose"][t][None], COPIES, axis=0)
            new_space, new_z, _ = graph.inter_transition(space, z, poses, rng)
            moved = new_space != k
            frames += 1
            at_end = int(seq["space"][t + 1]) != k
            via_link = moved & (new_space == int(seq["space"][t + 1])) & at_end
            links += float(via_link.mean())
            jumps += float((moved & ~via_link).mean())
            if not np.any(moved):
                continue
            stay = graph.decode(space[:1], graph.intra_transition(space[:1], z[:1], rng))
            idx = np.flatnonzero(moved)[:200]
            nxt = graph.decode(new_space[idx], graph.intra_transition(new_space[idx], new_z[idx],
                                                                        rng))
            truth = np.repeat(seq["pose"][t + 1][None], len(idx), 0)
            err = paired_distance(spec, nxt, truth)
            if at_end:
                err_link.append(float(err.mean()))
                continue
            weight.append(float(moved.mean()))
            err_jump.append(float(err.mean()))
            err_stay.append(float(paired_distance(spec, stay, truth[:1])[0]))
            dh.append(float(np.abs(nxt[:, HEIGHT] - stay[0, HEIGHT]).mean()))
            dtilt.append(float(np.degrees(np.abs(nxt[:, [PITCH, ROLL]]
                                                 - stay[0, [PITCH, ROLL]])).max(axis=1).mean()))
    per150 = 150.0 / frames
    w = np.array(weight) / np.sum(weight)
    jump, stay = float(w @ err_jump), float(w @ err_stay)
    return {"jumps_per_150_frames": round(jumps * per150, 2),
            "link_jumps_per_150_frames": round(links * per150, 2),
            "frames_where_a_jump_is_possible": len(err_jump),
            "one_step_eq8_after_jump": round(jump, 5),
            "one_step_eq8_staying": round(stay, 5),
            "jump_over_stay": round(jump / stay, 2),
            "one_step_eq8_after_link": round(float(np.mean(err_link)), 5) if err_link else None,
            "pelvis_height_change_mm_mean": round(float(w @ dh), 2),
            "pelvis_height_change_mm_max": round(float(np.max(dh)), 2),
            "root_tilt_change_deg_mean": round(float(w @ dtilt), 2)}


def freezing(graph, rng: np.random.Generator, frames: int = 150, jumps: bool = True) -> dict:
    """Share of in-space particle steps slower than 20 % of the space's training speed (without
    ``jumps``: the spaces' own dynamics, no inter-transition)."""
    space = np.concatenate([np.full(len(g.Z_), k) for k, g in enumerate(graph.gpdms)])
    z = np.vstack([g.Z_ for g in graph.gpdms])
    speed = np.array([np.linalg.norm(np.diff(g.Z_, axis=0), axis=1).mean()
                      for g in graph.gpdms])
    slow = steps = 0
    v = np.ones(len(z))
    for _ in range(frames):
        poses = graph.decode(space, z)
        space2, z2, _ = (graph.inter_transition(space, z, poses, rng) if jumps
                         else (space, z, None))
        z3 = graph.intra_transition(space2, z2, rng)
        stayed = space2 == space
        v = np.where(stayed, np.linalg.norm(z3 - z, axis=1) / speed[space], 1.0)
        slow += int((v[stayed] < 0.2).sum())
        steps += int(stayed.sum())
        space, z = space2, z3
    tag = "" if jumps else "_without_jumps"
    return {f"slow_step_share{tag}": round(slow / steps, 4),
            f"slow_share_last_frame{tag}": round(float((v < 0.2).mean()), 4)}


def replace_noise(graph, settings) -> object:
    """The graph with the noise of ``settings`` back (for timing as tracking runs it)."""
    graph.settings = replace(graph.settings, landing_noise=settings.landing_noise,
                             dynamics_noise=settings.dynamics_noise)
    return graph


def seeding(graph) -> dict:
    motion = datasets.load("07_05", fps=60)
    pose = graph.spec.encode(motion)[0]
    seeds, p = graph.seed_weights(pose)
    dist = paired_distance(graph.spec, np.repeat(pose[None], len(seeds), 0),
                           graph.training_poses()[seeds])
    return {"seeds": int(len(seeds)), "p_min": round(float(p.min()), 4),
            "p_max": round(float(p.max()), 4), "p_max_over_min": round(float(p.max() / p.min()), 2),
            "dist_min": round(float(dist.min()), 4), "dist_max": round(float(dist.max()), 4)}


def inter_ms(graph, rng: np.random.Generator, n: int = 1000, repeats: int = 30) -> float:
    pose = graph.spec.encode(datasets.load("07_05", fps=60))[0]
    space, z = graph.initial_particles(pose, n, rng)
    poses = graph.decode(space, z)
    times = []
    with threadpool_limits(limits=1, user_api="blas"):
        for _ in range(repeats):
            start = time.perf_counter()
            graph.inter_transition(space, z, poses, rng)
            times.append(time.perf_counter() - start)
    return round(1000.0 * float(np.median(times)), 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", help="a saved walking graph instead of learning one")
    parser.add_argument("--save", help="save the learned graph here (for --model next time)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    start = time.perf_counter()
    graph = load_model(args.model) if args.model else learn()
    if args.save:
        from gpdmgraph.graph.io import save_model

        save_model(graph, args.save)
    learn_s = time.perf_counter() - start
    rng = np.random.default_rng(0)
    ms = inter_ms(graph, rng)
    noisy = graph.settings
    graph = quiet(graph)
    now = {"spaces": graph.n_spaces, "candidates": len(graph.candidates),
           **follow(graph, rng), **freezing(graph, rng),
           **freezing(graph, rng, jumps=False), **seeding(graph),
           "inter_transition_ms_1000": ms}
    # The same with the landing refinement on (an option, off by default).
    graph.settings = replace(graph.settings, landing_refine_steps=REFINE_STEPS)
    refined = follow(graph, rng)
    for key in ("one_step_eq8_after_jump", "jump_over_stay", "pelvis_height_change_mm_mean"):
        now[f"{key}_refined"] = refined[key]
    now["inter_transition_ms_1000_refined"] = inter_ms(replace_noise(graph, noisy), rng)
    if args.json:
        print(json.dumps(now))
        return
    before = json.loads(BEFORE.read_text()) if BEFORE.is_file() else {}
    print(f"walking graph (07_01 + 07_02, 60 Hz): {graph.n_spaces} spaces, "
          f"{len(graph.candidates)} candidates ({learn_s:.1f} s to get it)")
    print(f"{'measure':40s} {'before':>12s} {'now':>12s}  target")
    targets = {"jump_over_stay": "<= 2", "pelvis_height_change_mm_mean": "< 3 mm",
               "slow_step_share": "< 0.01", "slow_share_last_frame": "< 0.01",
               "inter_transition_ms_1000": "<= 2 ms", "jump_over_stay_refined": "<= 2",
               "pelvis_height_change_mm_mean_refined": "< 3 mm",
               "inter_transition_ms_1000_refined": "<= 2 ms"}
    for key, value in now.items():
        print(f"{key:40s} {str(before.get(key, '-')):>12s} {str(value):>12s}  "
              f"{targets.get(key, '')}")


if __name__ == "__main__":
    main()

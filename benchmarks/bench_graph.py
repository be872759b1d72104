"""Speed of GPDM graph learning (walking protocol) and of the dynamics steps at 1000 particles.

Run: ``python benchmarks/bench_graph.py``. Prints the walking graph's learning time (target:
under 60 s on a 2-core machine), its segments and candidates, and milliseconds per call of
each dynamics step for the graph and the two baselines, with BLAS on one thread (as at these
sizes it is fastest) and with BLAS's default threads.
"""

from __future__ import annotations

import time

import numpy as np
from threadpoolctl import threadpool_limits

from gpdmgraph import datasets
from gpdmgraph.graph import SwitchingGPDM, learn_graph, learn_single
from gpdmgraph.motion.features import FeatureSpec

PARTICLES = 1000
REPEATS = 30


def per_call_ms(fn, repeats: int = REPEATS) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return 1000.0 * (time.perf_counter() - start) / repeats


def steps(model, pose: np.ndarray) -> dict[str, float]:
    rng = np.random.default_rng(0)
    space, z = model.initial_particles(pose, PARTICLES, rng)
    poses = model.decode(space, z)
    return {
        "initial": per_call_ms(lambda: model.initial_particles(pose, PARTICLES, rng), 5),
        "inter": per_call_ms(lambda: model.inter_transition(space, z, poses, rng)),
        "intra": per_call_ms(lambda: model.intra_transition(space, z, rng)),
        "decode": per_call_ms(lambda: model.decode(space, z)),
    }


def main() -> None:
    protocol = datasets.protocol("walking")
    motions = protocol.training_motions()
    spec = FeatureSpec.fit(motions)
    seqs = [spec.encode(m) for m in motions]
    start = time.perf_counter()
    graph = learn_graph(spec, seqs)
    seconds = time.perf_counter() - start
    print(f"walking graph: {sum(map(len, seqs))} frames learned in {seconds:.2f} s "
          f"(target < 60 s); {graph.n_spaces} segments "
          f"{[(s.sequence, s.first, s.last) for s in graph.segments]}, "
          f"{len(graph.candidates)} candidates, links {graph.links.tolist()}")
    single = learn_single(spec, seqs)
    print(f"walking single GPDM: learned in {single.learn_seconds_:.2f} s")
    pose = spec.encode(protocol.test_motion())[0]
    models = {"graph": graph, "switching": SwitchingGPDM.from_graph(graph), "gpdm": single}
    for threads, label in ((1, "BLAS 1 thread"), (None, "BLAS default threads")):
        with threadpool_limits(limits=threads):
            for name, model in models.items():
                ms = steps(model, pose)
                total = ms["inter"] + ms["intra"] + ms["decode"]
                print(f"{label:21s} {name:9s} " + "  ".join(f"{k} {v:6.2f} ms"
                                                          for k, v in ms.items())
                      + f"  | per frame {total:6.2f} ms")


if __name__ == "__main__":
    main()

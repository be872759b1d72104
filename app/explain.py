"""What one stage of the particle filter did, from the particles before and after it (two
:class:`~gpdmgraph.track.filter.ParticleState`), in numbers and in one line of words each; the
step-through shows them under the stage's name.

* likelihood: the ESS of the new weights and how heavy the heaviest particle is;
* resampling: the ESS before and after, and how many distinct particles survived;
* inter_transition: how many particles changed space, from which to which, and how many
  of them went on through a link at their space's end rather than by a candidate's jump;
* intra_transition: how far the particles moved in latent space and on the ground, and how
  many were relocated because the body looked lost (searched for in the frame just seen, or
  their root alone re-proposed);
* mapping: the spread of the decoded poses (RMS distance of the particles' markers from their
  mean pose);
* a whole frame at once (:func:`explain_frame`): the stages run, the frame's ESS and jumps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def ess(weights: np.ndarray) -> float:
    w = np.asarray(weights, dtype=np.float64)
    return float(1.0 / np.sum(w * w))


@dataclass
class StageExplanation:
    """The numbers of a stage, and the sentences that say them."""

    stage: str
    numbers: dict[str, float] = field(default_factory=dict)
    lines: list[str] = field(default_factory=list)
    jumps: list[tuple[int, int, int]] = field(default_factory=list)
    """(from space, to space, particles) of the inter-transition, most first."""
    jumped: np.ndarray | None = None
    """Indices of the particles that changed space (inter-transition)."""


def explain_stage(stage: str, before, after, at_end: np.ndarray | None = None,
                  relocated: np.ndarray | None = None, search: int = 0) -> StageExplanation:
    """The explanation of ``stage`` turning the particles ``before`` into ``after``;
    ``at_end`` (P,) marks the particles that were at their space's last frame before an
    inter-transition (they go on through a link), when the model can say; ``relocated`` are
    the indices of the particles an intra-transition relocated, ``search`` the candidates
    their poses were searched among (0: their root alone was re-proposed)."""
    out = StageExplanation(stage)
    p = len(after.weights)
    if stage == "likelihood":
        value = ess(after.weights)
        top = float(np.max(after.weights)) * p
        out.numbers = {"ess": value, "top_times_uniform": top}
        out.lines = [f"weighted the {p} particles by the frame's edges and silhouette: "
                     f"ESS {value:.1f} of {p}",
                     f"the heaviest particle has {top:.1f}× the uniform weight 1/P"]
    elif stage == "resampling":
        distinct = int(len(np.unique(np.column_stack([after.space, after.z, after.ground]),
                                     axis=0)))
        out.numbers = {"ess_before": ess(before.weights), "ess_after": ess(after.weights),
                       "distinct": float(distinct)}
        out.lines = [f"drew {p} particles in proportion to their weights: ESS "
                     f"{out.numbers['ess_before']:.1f} → {out.numbers['ess_after']:.1f}",
                     f"{distinct} distinct particles survived ({p - distinct} copies)"]
    elif stage == "inter_transition":
        changed = np.flatnonzero(np.asarray(before.space) != np.asarray(after.space))
        pairs, counts = (np.unique(np.stack([before.space[changed], after.space[changed]], 1),
                                   axis=0, return_counts=True) if len(changed)
                         else (np.zeros((0, 2), int), np.zeros(0, int)))
        order = np.argsort(-counts, kind="stable")
        out.jumps = [(int(pairs[i, 0]), int(pairs[i, 1]), int(counts[i])) for i in order]
        out.jumped = changed
        out.numbers = {"jumped": float(len(changed))}
        moves = ", ".join(f"{a} → {b}: {n}" for a, b, n in out.jumps[:6])
        out.lines = [f"{len(changed)} of {p} particles jumped to another latent space"
                     + (f" ({moves})" if moves else ""),
                     "drawn as arrows in the latent view" if len(changed) else
                     "every particle stayed in its space"]
        if at_end is not None and len(changed):
            linked = int(np.count_nonzero(np.asarray(at_end, dtype=bool)[changed]))
            out.numbers["through_links"] = float(linked)
            out.lines.insert(1, f"{linked} of them went on through a link at their space's "
                                f"end, {len(changed) - linked} by a candidate's jump")
    elif stage == "intra_transition":
        dz = np.linalg.norm(np.asarray(after.z) - np.asarray(before.z), axis=1)
        dg = np.linalg.norm(np.asarray(after.ground) - np.asarray(before.ground), axis=1)
        out.numbers = {"latent_median": float(np.median(dz)), "latent_max": float(np.max(dz)),
                       "ground_mean_mm": float(np.mean(dg))}
        out.lines = [f"each space's dynamics moved the particles by {np.median(dz):.3f} latent "
                     f"units (median; at most {np.max(dz):.3f})",
                     f"their roots moved {np.mean(dg):.0f} mm on the ground (mean)"]
        if relocated is not None and len(relocated):
            out.numbers["relocated"] = float(len(relocated))
            how = (f"each given one of {search} training poses at new roots, drawn by how "
                   "well it fits the frame just seen" if search > 0
                   else "each given a new heading and ground position")
            out.lines.append(f"the body looked lost: {len(relocated)} of {p} particles were "
                             f"relocated, {how}")
    elif stage == "mapping":
        markers = np.asarray(after.markers, dtype=np.float64)
        w = np.asarray(after.weights, dtype=np.float64)
        mean = np.einsum("p,pmc->mc", w, markers)
        spread = float(np.sqrt(np.sum(w * np.mean(np.sum((markers - mean) ** 2, axis=2),
                                                  axis=1))))
        moved = float(np.mean(np.linalg.norm(np.asarray(after.markers)
                                             - np.asarray(before.markers), axis=2)))
        out.numbers = {"pose_spread_mm": spread, "markers_moved_mm": moved}
        out.lines = [f"decoded the latent points to poses: their markers spread {spread:.0f} mm "
                     "(RMS from the mean pose)",
                     f"a marker moved {moved:.0f} mm on average since the last mapping"]
    return out


def explain_frame(frame: int, stages: tuple[str, ...], ess_value: float, jumps: np.ndarray,
                  particles: int) -> StageExplanation:
    """What finishing frame ``frame`` did: the ``stages`` that ran, the ESS of the frame's
    likelihood and how many particles jumped (``jumps``: the frame's K x K jump counts)."""
    jumps = np.asarray(jumps)
    moved = int(jumps.sum() - np.trace(jumps)) if jumps.ndim == 2 else 0
    ran = "all five stages" if len(stages) == 5 else ", ".join(stages)
    out = StageExplanation("frame", numbers={"ess": float(ess_value), "jumped": float(moved)})
    out.lines = [f"ran {ran} of frame {frame}",
                 f"the frame's edges and silhouette weighted the particles: ESS "
                 f"{ess_value:.1f} of {particles}",
                 f"{moved} of {particles} particles jumped to another latent space"]
    return out


def jump_arrows(start: np.ndarray, end: np.ndarray, head: float = 0.06) -> np.ndarray:
    """(3N, 2, 3) segments drawing arrows from scene points ``start`` (N, 3) to ``end``: the
    shaft and two barbs at the end, in the plane of the shaft and the vertical."""
    start = np.asarray(start, dtype=np.float64).reshape(-1, 3)
    end = np.asarray(end, dtype=np.float64).reshape(-1, 3)
    d = end - start
    length = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    u = d / length
    side = np.cross(u, (0.0, 1.0, 0.0))
    flat = np.linalg.norm(side, axis=1, keepdims=True) < 1e-6
    side = np.where(flat, np.cross(u, (1.0, 0.0, 0.0)), side)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-9)
    size = np.minimum(head, 0.4 * length)
    back = end - u * size
    shafts = np.stack([start, end], 1)
    barb1 = np.stack([end, back + side * size * 0.5], 1)
    barb2 = np.stack([end, back - side * size * 0.5], 1)
    return np.concatenate([shafts, barb1, barb2]).astype(np.float32)

"""Landing refinement: move a jumper's latent point so that its next pose continues its own.

A jump lands on the destination frame that best continues the particle's motion (the windowed
match of ``gpdmgraph.graph.continuation``), but a frame is a coarse choice: on the walking graph
the chosen target's pose is 20x staying's one-step error away from the truth's next pose, while
the destination GP can decode a point about twice as close (``benchmarks/jump_bounds.py``).
Refinement takes a few damped Gauss-Newton steps in the destination's d-dimensional latent
space so that the pose after the destination's mean dynamics step matches the pose the particle's
*own* space predicts for its next frame (the particle's prediction, never the truth), all
jumpers of one destination at once (finite-difference Jacobians: d + 1 decodes per step).

The residual approximates Eq. 8 plus a pelvis-height term on pose vectors: a joint's
rotation-vector components weigh sqrt(w_j) / 2 (half the rotation angle, as Eq. 8 measures), the
root tilt 1 / 2, the pelvis height 1 / ``refine_height_mm``; root velocities do not count.

Off by default (``TransitionSettings.landing_refine_steps``): it lowers the one-step error but
not the tracking error (see that setting). With 3 steps one inter-transition at 1000 particles
takes 2.3-2.6 ms instead of 0.53 (``benchmarks/transitions.py``, about 26 jumpers a frame)."""

from __future__ import annotations

import numpy as np

from gpdmgraph.gp import GPDM

MAX_STEP = 0.5
"""Largest Gauss-Newton step, as a multiple of the space's latent spread (stays near the data)."""

DAMPING = 1e-6
"""Levenberg damping added to J^T J, relative to its trace."""


def next_pose(gpdm: GPDM, z: np.ndarray) -> np.ndarray:
    """(P, D) the decoded mean pose after one mean dynamics step from each row of z (P, d)."""
    return gpdm.pose_mean(gpdm.dynamics_mean(z))


def refine(gpdm: GPDM, z: np.ndarray, goal: np.ndarray, column_weights: np.ndarray,
           spread: float, steps: int) -> np.ndarray:
    """(P, d) latent points, from z (P, d), whose next pose in ``gpdm`` is nearer ``goal``
    (P, D) in the weighted residual; each point keeps the best of its iterates (never worse)."""
    z = np.array(z, dtype=float)
    P, d = z.shape
    if P == 0 or steps <= 0:
        return z
    h = 1e-4 * max(spread, 1e-12)
    probes = np.concatenate([np.zeros((1, d)), h * np.eye(d)])    # (d + 1, d)
    damping = DAMPING * np.eye(d)
    best_z, best_cost = z.copy(), np.full(P, np.inf)
    step = np.zeros_like(z)
    for it in range(steps + 1):
        pts = (z[:, None, :] + probes).reshape(-1, d)
        r = next_pose(gpdm, pts).reshape(P, d + 1, -1)
        r -= goal[:, None, :]
        r *= column_weights
        r0 = r[:, 0]
        cost = (r0 * r0).sum(axis=1)
        better = cost < best_cost
        best_z[better], best_cost[better] = z[better], cost[better]
        if it == steps:
            break
        # A Gauss-Newton step from an improved point; from a worse one, back to the best point
        # and half the step that overshot.
        J = (r[:, 1:] - r0[:, None]) * (1.0 / h)                     # (P, d, D)
        JtJ = J @ J.transpose(0, 2, 1)
        JtJ += damping * JtJ.trace(axis1=1, axis2=2)[:, None, None] + 1e-12 * np.eye(d)
        gn = -np.linalg.solve(JtJ, (J @ r0[:, :, None]))[..., 0]
        norm = np.sqrt((gn * gn).sum(axis=1, keepdims=True))
        gn *= np.minimum(1.0, MAX_STEP * spread / np.maximum(norm, 1e-300))
        step = np.where(better[:, None], gn, 0.5 * step)
        z = best_z + step
    return best_z

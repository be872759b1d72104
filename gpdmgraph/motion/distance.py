"""The pose distance of Eq. 8: a weighted sum of squared quaternion-log differences of joints.

``dist(x_a, x_b) = sum_j w_j * ||log(q_{a,j}^-1 q_{b,j})||^2``, where ``||log(q)||`` is half the
rotation angle and the sign of q is chosen for the shorter arc (so it is unchanged when a
quaternion's sign flips). The rotations compared are the root tilt (pitch and roll; heading is
ignored, as in motion graphs) and every moving joint.

Joint weights follow Wang and Bodenheimer's finding that joints near the root matter most: the
root tilt and the joints one step from the root weigh 1, and each step down the tree multiplies the
weight by 0.7 (hips and lower back 1, knees 0.7, ankles 0.49, ...).
"""

from __future__ import annotations

import numpy as np

from gpdmgraph.motion.features import FeatureSpec

DEPTH_DECAY = 0.7


def joint_weights(spec: FeatureSpec) -> np.ndarray:
    """(M,) weights of the rotations :meth:`FeatureSpec.joint_quaternions` returns."""
    depth = spec.skeleton.depths[spec.moving_joints]
    # Joints without a DOF of their own (e.g. ASF hip joints) do not count as a step.
    moving = set(spec.moving_joints.tolist())
    steps = np.zeros(len(depth))
    for i, j in enumerate(spec.moving_joints):
        parent, count = spec.skeleton.parents[j], 0
        while parent > 0:
            count += parent in moving
            parent = spec.skeleton.parents[parent]
        steps[i] = count
    return np.concatenate([[1.0], DEPTH_DECAY ** steps])


def quat_distance(qa: np.ndarray, qb: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Eq. 8 on quaternions: qa (P, M, 4) x qb (I, M, 4) -> (P, I), one vectorised call."""
    dots = np.abs(np.einsum("pmk,imk->pim", qa, qb, optimize=True))
    half_angles = np.arccos(np.clip(dots, 0.0, 1.0))
    return np.einsum("pim,m->pi", half_angles * half_angles, weights, optimize=True)


def pose_distance(spec: FeatureSpec, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """Eq. 8 distances between pose vectors: xa (P, D) x xb (I, D) -> (P, I)."""
    weights = joint_weights(spec)
    qa = spec.joint_quaternions(np.atleast_2d(xa))
    qb = spec.joint_quaternions(np.atleast_2d(xb))
    return quat_distance(qa, qb, weights)


def paired_distance(spec: FeatureSpec, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """Eq. 8 between matching rows: xa (N, D), xb (N, D) -> (N,) (e.g. Eq. 9 per frame)."""
    weights = joint_weights(spec)
    qa = spec.joint_quaternions(np.atleast_2d(xa))
    qb = spec.joint_quaternions(np.atleast_2d(xb))
    dots = np.abs(np.sum(qa * qb, axis=-1))
    half = np.arccos(np.clip(dots, 0.0, 1.0))
    return (half * half) @ weights

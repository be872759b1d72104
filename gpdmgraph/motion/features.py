"""Pose vectors x_t (what the GPDMs model) <-> motions and joint positions.

A pose vector holds, in this order:

* the rotation vector (exp map) of each moving joint's local rotation in its DOF frame, with the
  components that never move in the training data dropped (they are refilled with their mean);
* root height (mm), root pitch and roll (rad; the root rotation is Ry(heading) Rx(pitch) Rz(roll));
* root velocity in the body's heading frame, forward (local z) and sideways (local x), mm/s, by a
  forward difference; and the heading rate (rad/s).

The global root (position on the ground and heading) is not in the vector: decoding integrates the
velocity terms from a given start, which is what the particle filter carries per particle.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from gpdmgraph.errors import InputError
from gpdmgraph.motion.motion import Motion
from gpdmgraph.motion.rotations import (
    axis_rotation,
    continuous_quats,
    matrix_to_quat,
    quat_to_matrix,
    rotvec_to_matrix,
    rotvec_to_quat,
)
from gpdmgraph.motion.skeleton import Skeleton, forward_kinematics_matrices, marker_indices

if TYPE_CHECKING:
    from gpdmgraph.motion.fk_kernel import KinematicPlan

ROOT_TERMS = ("root_height", "root_pitch", "root_roll", "root_forward_velocity",
              "root_sideways_velocity", "root_heading_rate")
MOVING_THRESHOLD_RAD = 1e-3
"""A rotation-vector component whose standard deviation is below this never moves: it is dropped."""


def root_world_rotations(skeleton: Skeleton, motion_rotations: np.ndarray) -> np.ndarray:
    """(T, 3, 3) world rotation of the root from the motion's root quaternions."""
    axis = skeleton.axes[0]
    return axis @ quat_to_matrix(motion_rotations[:, 0]) @ axis.T


def heading_pitch_roll(world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decompose rotations (..., 3, 3) as Ry(heading) @ Rx(pitch) @ Rz(roll)."""
    pitch = np.arcsin(np.clip(-world[..., 1, 2], -1.0, 1.0))
    heading = np.arctan2(world[..., 0, 2], world[..., 2, 2])
    roll = np.arctan2(world[..., 1, 0], world[..., 1, 1])
    return heading, pitch, roll


def root_rotation(heading: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Ry(heading) @ Rx(pitch) @ Rz(roll), vectorised."""
    return axis_rotation("y", heading) @ axis_rotation("x", pitch) @ axis_rotation("z", roll)


@dataclass(frozen=True)
class RootStart:
    """Where decoding starts: position on the ground (x, z) in mm and heading in radians."""

    x: float
    z: float
    heading: float


@dataclass(frozen=True)
class FeatureSpec:
    """Which rotation components a pose vector keeps, and how to turn it back into a body.

    Attributes:
        skeleton: the skeleton all encoded motions share.
        keep: (J-1, 3) bool, the kept rotation-vector components of joints 1..J-1.
        fill: (J-1, 3) value of each component when it is not kept (its training mean).
        fps: frame rate the velocity terms were computed at.
    """

    skeleton: Skeleton
    keep: np.ndarray
    fill: np.ndarray
    fps: float

    @property
    def dim(self) -> int:
        """D, the length of a pose vector."""
        return int(self.keep.sum()) + len(ROOT_TERMS)

    @cached_property
    def _rotvec_columns(self) -> np.ndarray:
        """(J-1, 3) pose-vector column of each rotation-vector component, -1 where dropped."""
        columns = np.full(self.keep.shape, -1)
        columns[self.keep] = np.arange(int(self.keep.sum()))
        return columns

    @property
    def moving_joints(self) -> np.ndarray:
        """Indices (into the skeleton) of the joints that have a kept component."""
        return np.flatnonzero(self.keep.any(axis=1)) + 1

    @property
    def labels(self) -> list[str]:
        """A name for each pose-vector entry, e.g. ``lfemur.rx`` or ``root_height``."""
        names = [f"{self.skeleton.names[j + 1]}.r{'xyz'[c]}" for j, c in zip(*np.nonzero(self.keep),
                                                                                strict=True)]
        return names + list(ROOT_TERMS)

    @classmethod
    def fit(cls, motions: list[Motion]) -> FeatureSpec:
        """Learn which components move from training motions (all on one skeleton and rate)."""
        if not motions:
            raise InputError("FeatureSpec.fit needs at least one motion")
        first = motions[0]
        for m in motions[1:]:
            if m.skeleton.names != first.skeleton.names or m.fps != first.fps:
                raise InputError(
                    "training motions must share one skeleton and frame rate", path=m.source)
        rotvecs = np.concatenate([_joint_rotvecs(m) for m in motions])
        std = rotvecs.std(axis=0)
        return cls(skeleton=first.skeleton, keep=std > MOVING_THRESHOLD_RAD,
                   fill=rotvecs.mean(axis=0), fps=first.fps)

    def _check(self, motion: Motion) -> None:
        if motion.skeleton.names != self.skeleton.names:
            raise InputError("motion has a different skeleton from the feature spec",
                             path=motion.source)
        if abs(motion.fps - self.fps) > 1e-6:
            raise InputError(f"motion is at {motion.fps:g} fps, the feature spec at {self.fps:g}",
                             path=motion.source)

    def encode(self, motion: Motion) -> np.ndarray:
        """(T, D) pose vectors of a motion."""
        self._check(motion)
        if motion.n_frames < 2:
            raise InputError("a motion needs at least 2 frames for velocities", path=motion.source)
        joints = _joint_rotvecs(motion)[:, self.keep]
        world = root_world_rotations(motion.skeleton, motion.rotations)
        heading, pitch, roll = heading_pitch_roll(world)
        heading = np.unwrap(heading)
        step = np.diff(motion.root_positions[:, [0, 2]], axis=0) * self.fps
        step = np.vstack([step, step[-1:]])
        c, s = np.cos(heading), np.sin(heading)
        # Ry(-heading) applied to (vx, vz): forward = local z, sideways = local x.
        sideways = c * step[:, 0] - s * step[:, 1]
        forward = s * step[:, 0] + c * step[:, 1]
        rate = np.diff(heading) * self.fps
        rate = np.append(rate, rate[-1])
        root = np.stack([motion.root_positions[:, 1], pitch, roll, forward, sideways, rate], 1)
        return np.hstack([joints, root])

    def root_start(self, motion: Motion, frame: int = 0) -> RootStart:
        """The global root of a motion's frame (0-based), to decode from."""
        world = root_world_rotations(motion.skeleton, motion.rotations[frame:frame + 1])
        heading = heading_pitch_roll(world)[0][0]
        p = motion.root_positions[frame]
        return RootStart(x=float(p[0]), z=float(p[2]), heading=float(heading))

    def integrate_root(self, X: np.ndarray, start: RootStart) -> tuple[np.ndarray, np.ndarray]:
        """Ground positions (T, 2) (x, z) and headings (T,) of pose vectors, from a start."""
        X = np.asarray(X, dtype=float)
        forward, sideways, rate = X[:, -3], X[:, -2], X[:, -1]
        heading = start.heading + np.concatenate([[0.0], np.cumsum(rate[:-1]) / self.fps])
        c, s = np.cos(heading), np.sin(heading)
        vx = c * sideways + s * forward
        vz = -s * sideways + c * forward
        steps = np.stack([vx, vz], axis=1)[:-1] / self.fps
        ground = np.array([start.x, start.z]) + np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
        return ground, heading

    def local_matrices(self, X: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """(P, J, 3, 3) local DOF-frame rotations of pose vectors (P, D) at headings (P,)."""
        X = np.asarray(X, dtype=float)
        n = X.shape[0]
        rotvecs = np.broadcast_to(self.fill, (n,) + self.fill.shape).copy()
        rotvecs[:, self.keep] = X[:, : int(self.keep.sum())]
        local = np.empty((n, self.skeleton.n_joints, 3, 3))
        local[:, 1:] = rotvec_to_matrix(rotvecs)
        axis = self.skeleton.axes[0]
        world_root = root_rotation(np.asarray(heading, dtype=float), X[:, -5], X[:, -4])
        local[:, 0] = axis.T @ world_root @ axis
        return local

    def joint_positions(self, X: np.ndarray, ground: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """(P, J, 3) joint positions (mm) of pose vectors (P, D), ground (P, 2) and heading (P,)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        ground = np.asarray(ground, dtype=float).reshape(-1, 2)
        root = np.stack([ground[:, 0], X[:, -6], ground[:, 1]], axis=1)
        return forward_kinematics_matrices(self.skeleton, root, self.local_matrices(X, heading))

    def markers(self, X: np.ndarray, ground: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """(P, 15, 3) evaluation markers (mm) of pose vectors; see :meth:`joint_positions`.

        The particle filter's hot path: only the joints on the way to a marker are computed.
        """
        return self.selected_positions(X, ground, heading, marker_indices(self.skeleton))

    def selected_positions(self, X: np.ndarray, ground: np.ndarray, heading: np.ndarray,
                           joints: np.ndarray) -> np.ndarray:
        """(P, len(joints), 3) positions (mm) of some joints, computing only their ancestors
        (compiled, pose by pose: :mod:`gpdmgraph.motion.fk_kernel`, imported here so that
        numba loads only where poses are decoded to positions)."""
        from gpdmgraph.motion.fk_kernel import planned_positions

        X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
        n = len(X)
        ground = np.ascontiguousarray(np.broadcast_to(
            np.asarray(ground, dtype=np.float64).reshape(-1, 2), (n, 2)))
        heading = np.ascontiguousarray(np.broadcast_to(
            np.asarray(heading, dtype=np.float64).reshape(-1), (n,)))
        plan = self._plan(tuple(int(j) for j in np.asarray(joints).reshape(-1)))
        return planned_positions(X, ground, heading, plan.parent, plan.offsets, plan.rotation,
                                 plan.columns, plan.fill, plan.axes, plan.wanted)

    def _plan(self, joints: tuple[int, ...]) -> KinematicPlan:
        """The walk to some joints (made once per joint set, kept on the spec)."""
        from gpdmgraph.motion.fk_kernel import KinematicPlan

        plans = self.__dict__.setdefault("_plans", {})
        if joints in plans:
            return plans[joints]
        parents = self.skeleton.parents
        needed = _with_ancestors(parents, np.array(joints))
        slot = {j: i for i, j in enumerate(needed)}
        rotating = [j for j in needed if j > 0 and np.any(parents[needed] == j)]
        rotation = np.full(len(needed), -1, dtype=np.int64)
        for r, j in enumerate(rotating):
            rotation[slot[j]] = r
        rotating = np.array(rotating, dtype=np.int64)
        plan = KinematicPlan(
            parent=np.array([slot.get(int(parents[j]), -1) for j in needed], dtype=np.int64),
            offsets=np.ascontiguousarray(self.skeleton.offsets[needed], dtype=np.float64),
            rotation=rotation,
            columns=np.ascontiguousarray(self._rotvec_columns[rotating - 1], dtype=np.int64),
            fill=np.ascontiguousarray(self.fill[rotating - 1], dtype=np.float64),
            axes=np.ascontiguousarray(self.skeleton.axes[rotating], dtype=np.float64),
            wanted=np.array([slot[j] for j in joints], dtype=np.int64))
        plans[joints] = plan
        return plan

    def decode(self, X: np.ndarray, start: RootStart, source: str = "decoded") -> Motion:
        """A :class:`Motion` from pose vectors (T, D) and the global root of the first frame."""
        ground, heading = self.integrate_root(X, start)
        local = self.local_matrices(X, heading)
        root = np.stack([ground[:, 0], np.asarray(X)[:, -6], ground[:, 1]], axis=1)
        return Motion(skeleton=self.skeleton, root_positions=root,
                      rotations=continuous_quats(matrix_to_quat(local)), fps=self.fps,
                      source=source, frame_numbers=np.arange(1, len(root) + 1))

    def joint_quaternions(self, X: np.ndarray) -> np.ndarray:
        """(..., M, 4) rotations compared by the pose distance: root tilt, then moving joints.

        Heading is left out: two poses that differ only in the direction they face are equal.
        """
        X = np.asarray(X, dtype=float)
        flat = X.reshape(-1, X.shape[-1])
        rotvecs = np.broadcast_to(self.fill, (flat.shape[0],) + self.fill.shape).copy()
        rotvecs[:, self.keep] = flat[:, : int(self.keep.sum())]
        moving = rotvecs[:, self.moving_joints - 1]
        tilt = _tilt_quats(flat[:, -5], flat[:, -4])
        joints = rotvec_to_quat(moving)
        out = np.concatenate([tilt[:, None, :], joints], axis=1)
        return out.reshape(X.shape[:-1] + out.shape[1:])

    def to_arrays(self, prefix: str = "features_") -> dict[str, np.ndarray]:
        """Plain arrays for an ``.npz`` file (no pickle)."""
        arrays = self.skeleton.to_arrays(prefix + "skeleton_")
        arrays.update({prefix + "keep": self.keep, prefix + "fill": self.fill,
                       prefix + "fps": np.array(self.fps)})
        return arrays

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str = "features_") -> FeatureSpec:
        return cls(skeleton=Skeleton.from_arrays(arrays, prefix + "skeleton_"),
                   keep=np.asarray(arrays[prefix + "keep"], dtype=bool),
                   fill=np.asarray(arrays[prefix + "fill"], dtype=float),
                   fps=float(arrays[prefix + "fps"]))


def _with_ancestors(parents: np.ndarray, joints: np.ndarray) -> list[int]:
    """Sorted joints plus all their ancestors (parents come before children in a skeleton)."""
    needed = set()
    for j in np.asarray(joints).tolist():
        while j >= 0 and j not in needed:
            needed.add(j)
            j = int(parents[j])
    return sorted(needed)


def _tilt_quats(pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Quaternions of Rx(pitch) @ Rz(roll)."""
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack([cp * cr, sp * cr, -sp * sr, cp * sr], axis=-1)


def _joint_rotvecs(motion: Motion) -> np.ndarray:
    """(T, J-1, 3) rotation vectors of joints 1..J-1, continuous in time (no 2*pi jumps)."""
    q = continuous_quats(motion.rotations[:, 1:])
    # Keep the first frame in the w >= 0 hemisphere; continuity then follows the path.
    q = q * np.where(q[:1, :, :1] < 0, -1.0, 1.0)
    w = q[..., :1]
    v = q[..., 1:]
    sin_half = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sin_half, w)  # in (-2pi, 2pi): continuous across w = 0
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-300), 2.0)
    return v * scale

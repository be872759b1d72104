"""Skeleton, forward kinematics and the 15 HumanEva evaluation markers.

A skeleton is a tree of joints. Joint 0 is the root (pelvis). Each joint sits at the start of
its bone; leaf bones get an extra end-site joint (``<bone>_end``) at their tip. A joint's local
rotation is given in its own DOF frame, whose orientation in the rest pose is ``axes[j]`` (the
ASF ``axis`` line; identity for BVH), so its rotation relative to the parent is
``axes[j] @ R_local @ axes[j].T``. Forward kinematics:

    G_j   = G_parent(j) @ axes[j] @ R_j @ axes[j].T
    pos_j = pos_parent(j) + G_parent(j) @ offsets[j]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gpdmgraph.errors import MocapFormatError
from gpdmgraph.motion.rotations import quat_to_matrix

MARKER_NAMES: tuple[str, ...] = (
    "pelvis", "thorax", "head",
    "lshoulder", "lelbow", "lwrist", "rshoulder", "relbow", "rwrist",
    "lhip", "lknee", "lankle", "rhip", "rknee", "rankle",
)
"""HumanEva's 15 evaluation markers, in the order every marker array uses."""

LANDMARK_NAMES: tuple[str, ...] = MARKER_NAMES + ("neck", "lhand", "rhand", "ltoe", "rtoe")
"""The markers plus the points the renderer needs for a richer body (neck, hands, toes)."""

# Joint names of each landmark, per naming family (CMU/HDM05 ASF, cgspeed CMU BVH).
_LANDMARK_JOINTS: dict[str, dict[str, str]] = {
    "asf": {
        "pelvis": "root", "thorax": "lowerneck", "head": "head_end",
        "lshoulder": "lhumerus", "lelbow": "lradius", "lwrist": "lwrist",
        "rshoulder": "rhumerus", "relbow": "rradius", "rwrist": "rwrist",
        "lhip": "lfemur", "lknee": "ltibia", "lankle": "lfoot",
        "rhip": "rfemur", "rknee": "rtibia", "rankle": "rfoot",
        "neck": "head", "lhand": "lfingers", "rhand": "rfingers",
        "ltoe": "ltoes_end", "rtoe": "rtoes_end",
    },
    "bvh": {
        "pelvis": "Hips", "thorax": "lowerneck", "head": "Head_end",
        "lshoulder": "LeftShoulder", "lelbow": "LeftElbow", "lwrist": "LeftWrist",
        "rshoulder": "RightShoulder", "relbow": "RightElbow", "rwrist": "RightWrist",
        "lhip": "LeftHip", "lknee": "LeftKnee", "lankle": "LeftAnkle",
        "rhip": "RightHip", "rknee": "RightKnee", "rankle": "RightAnkle",
        "neck": "Head", "lhand": "LFingers", "rhand": "RFingers",
        "ltoe": "LeftToe_end", "rtoe": "RightToe_end",
    },
}


@dataclass(frozen=True)
class Skeleton:
    """Joint tree with rest offsets (mm) and DOF frames.

    Attributes:
        names: joint names; joint 0 is the root.
        parents: (J,) parent index of each joint, -1 for the root; parents come before children.
        offsets: (J, 3) joint position relative to its parent in the parent's rest frame, mm.
        axes: (J, 3, 3) orientation of each joint's DOF frame in the rest pose.
        dofs: per joint, its rotation channel names in file order (e.g. ("rx", "rz")).
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    axes: np.ndarray
    dofs: tuple[tuple[str, ...], ...]

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of a joint by name (KeyError-free: raises MocapFormatError naming it)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise MocapFormatError(f"skeleton has no joint named {name!r}") from None

    @property
    def depths(self) -> np.ndarray:
        """(J,) number of joints between each joint and the root (root = 0)."""
        depth = np.zeros(self.n_joints, dtype=int)
        for j in range(1, self.n_joints):
            depth[j] = depth[self.parents[j]] + 1
        return depth

    def to_arrays(self, prefix: str = "skeleton_") -> dict[str, np.ndarray]:
        """Plain arrays for an ``.npz`` file (no pickle)."""
        dof_text = ";".join(",".join(d) for d in self.dofs)
        return {
            prefix + "names": np.array(self.names, dtype=str),
            prefix + "parents": self.parents.astype(np.int64),
            prefix + "offsets": self.offsets,
            prefix + "axes": self.axes,
            prefix + "dofs": np.array(dof_text, dtype=str),
        }

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str = "skeleton_") -> Skeleton:
        dof_text = str(arrays[prefix + "dofs"])
        dofs = tuple(tuple(d for d in part.split(",") if d) for part in dof_text.split(";"))
        return cls(
            names=tuple(str(n) for n in arrays[prefix + "names"]),
            parents=np.asarray(arrays[prefix + "parents"], dtype=int),
            offsets=np.asarray(arrays[prefix + "offsets"], dtype=float),
            axes=np.asarray(arrays[prefix + "axes"], dtype=float),
            dofs=dofs,
        )


def global_rotations(skeleton: Skeleton, local: np.ndarray) -> np.ndarray:
    """World rotations (..., J, 3, 3) from local DOF-frame rotations (..., J, 3, 3)."""
    axes = skeleton.axes
    rel = axes @ local @ np.swapaxes(axes, -1, -2)
    out = np.empty_like(rel)
    out[..., 0, :, :] = rel[..., 0, :, :]
    for j in range(1, skeleton.n_joints):
        out[..., j, :, :] = out[..., skeleton.parents[j], :, :] @ rel[..., j, :, :]
    return out


def forward_kinematics_matrices(
    skeleton: Skeleton, root_positions: np.ndarray, local: np.ndarray
) -> np.ndarray:
    """Joint positions (..., J, 3) mm of root positions (..., 3) and local rotations (..., J, 3, 3).

    Vectorised over all leading axes (frames, particles); the only loop is over joints.
    """
    world = global_rotations(skeleton, local)
    positions = np.empty(local.shape[:-2] + (3,))
    positions[..., 0, :] = root_positions
    for j in range(1, skeleton.n_joints):
        p = skeleton.parents[j]
        positions[..., j, :] = positions[..., p, :] + world[..., p, :, :] @ skeleton.offsets[j]
    return positions


def forward_kinematics(
    skeleton: Skeleton, root_positions: np.ndarray, rotations: np.ndarray
) -> np.ndarray:
    """Joint positions (..., J, 3) mm from root positions (..., 3) and quaternions (..., J, 4)."""
    return forward_kinematics_matrices(skeleton, root_positions, quat_to_matrix(rotations))


def _family(skeleton: Skeleton) -> dict[str, str]:
    for family in _LANDMARK_JOINTS.values():
        if all(name in skeleton.names for name in family.values()):
            return family
    raise MocapFormatError(
        "skeleton does not have the joints of a CMU/HDM05 ASF or a CMU BVH, so the 15 "
        f"evaluation markers cannot be placed (joints: {', '.join(skeleton.names[:8])}, ...)"
    )


def landmark_indices(skeleton: Skeleton) -> np.ndarray:
    """(20,) joint index of each of LANDMARK_NAMES."""
    family = _family(skeleton)
    return np.array([skeleton.index(family[name]) for name in LANDMARK_NAMES])


def marker_indices(skeleton: Skeleton) -> np.ndarray:
    """(15,) joint index of each of MARKER_NAMES: ``markers = positions[..., idx, :]``."""
    return landmark_indices(skeleton)[: len(MARKER_NAMES)]


def marker_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Mean Euclidean distance (mm) over the 15 markers: (..., 15, 3) x (..., 15, 3) -> (...)."""
    return np.linalg.norm(np.asarray(estimate) - np.asarray(truth), axis=-1).mean(axis=-1)

"""Joint angles a coach reads off a tracked body, from the 15 evaluation markers (degrees).

* **knee, elbow flexion**: the 3D angle between the two segments meeting at the joint (thigh and
  shank, upper arm and forearm); 0 is a straight limb.
* **hip, shoulder flexion**: the signed angle in the body's sagittal plane between the trunk
  (thorax to pelvis, pointing down) and the thigh or upper arm; positive is forward (flexion),
  negative backward (extension). The sagittal plane is the one normal to the line through the
  two hips (for hips) or the two shoulders (for shoulders).

Every function works on many frames at once: markers (T, 15, 3) in, angles (T, 4, 2) out.
"""

from __future__ import annotations

import numpy as np

from gpdmgraph.motion.skeleton import MARKER_NAMES

JOINTS = ("hip", "knee", "shoulder", "elbow")
"""The rows of :func:`joint_angles`; its columns are left, right."""

_M = {name: i for i, name in enumerate(MARKER_NAMES)}
_UP = np.array([0.0, 1.0, 0.0])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _included(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (deg) between direction vectors a and b (..., 3)."""
    cos = np.clip(np.sum(_unit(a) * _unit(b), axis=-1), -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def _sagittal(limb: np.ndarray, down: np.ndarray, lateral: np.ndarray) -> np.ndarray:
    """Signed angle (deg) from ``down`` to ``limb`` about the left-pointing ``lateral`` axis,
    both projected onto the plane normal to it; forward of the trunk is positive."""
    n = _unit(lateral)
    limb_p = limb - np.sum(limb * n, axis=-1, keepdims=True) * n
    down_p = down - np.sum(down * n, axis=-1, keepdims=True) * n
    sin = np.sum(np.cross(limb_p, down_p) * n, axis=-1)
    cos = np.sum(limb_p * down_p, axis=-1)
    return np.degrees(np.arctan2(sin, cos))


def joint_angles(markers: np.ndarray) -> np.ndarray:
    """(T, 4, 2) angles in degrees: rows :data:`JOINTS`, columns (left, right)."""
    m = np.asarray(markers, dtype=np.float64).reshape(-1, 15, 3)
    p = {name: m[:, i] for name, i in _M.items()}
    down = p["pelvis"] - p["thorax"]
    hips_lateral = p["lhip"] - p["rhip"]
    shoulders_lateral = p["lshoulder"] - p["rshoulder"]
    out = np.empty((len(m), len(JOINTS), 2))
    for col, side in enumerate("lr"):
        hip, knee, ankle = p[side + "hip"], p[side + "knee"], p[side + "ankle"]
        shoulder, elbow, wrist = p[side + "shoulder"], p[side + "elbow"], p[side + "wrist"]
        out[:, 0, col] = _sagittal(knee - hip, down, hips_lateral)
        out[:, 1, col] = _included(knee - hip, ankle - knee)
        out[:, 2, col] = _sagittal(elbow - shoulder, down, shoulders_lateral)
        out[:, 3, col] = _included(elbow - shoulder, wrist - elbow)
    return out


def angles_table(estimate: np.ndarray, truth: np.ndarray | None) -> str:
    """A markdown table of one frame's angles (4, 2), with the truth's (4, 2) beside them."""
    head = "| joint | left | right |" + (" truth L | truth R |" if truth is not None else "")
    rule = "|---|---:|---:|" + ("---:|---:|" if truth is not None else "")
    rows = [head, rule]
    for j, name in enumerate(JOINTS):
        row = f"| {name} flexion | {estimate[j, 0]:.0f}° | {estimate[j, 1]:.0f}° |"
        if truth is not None:
            row += f" {truth[j, 0]:.0f}° | {truth[j, 1]:.0f}° |"
        rows.append(row)
    return "\n".join(rows)

"""Vectorised rotation helpers: quaternions (w, x, y, z), rotation matrices and rotation vectors.

Everything works on arrays of any leading shape, so forward kinematics and pose distances run over
whole sequences or particle sets in one call.
"""

from __future__ import annotations

import numpy as np

_AXES = {"x": 0, "y": 1, "z": 2}


def axis_rotation(axis: str, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about one coordinate axis by ``angle`` radians."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i = _AXES[axis.lower()]
    j, k = (i + 1) % 3, (i + 2) % 3
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    return out


def euler_to_matrix(angles: np.ndarray, axes: str) -> np.ndarray:
    """Product R_a1 @ R_a2 @ ... of axis rotations, angles (..., n) in radians, axes like 'zyx'."""
    angles = np.asarray(angles, dtype=float)
    out = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for n, axis in enumerate(axes):
        out = out @ axis_rotation(axis, angles[..., n])
    return out


def matrix_to_quat(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4), w >= 0, of rotation matrices (..., 3, 3) (Shepperd)."""
    m = np.asarray(matrix, dtype=float)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    diag = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2], trace], axis=1)
    choice = np.argmax(diag, axis=1)
    q = np.empty((m.shape[0], 4))
    # Case w largest.
    sel = choice == 3
    s = np.sqrt(1.0 + trace[sel]) * 2.0
    q[sel] = np.stack([0.25 * s, (m[sel, 2, 1] - m[sel, 1, 2]) / s,
                       (m[sel, 0, 2] - m[sel, 2, 0]) / s, (m[sel, 1, 0] - m[sel, 0, 1]) / s], 1)
    for i in range(3):
        sel = choice == i
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1.0 + m[sel, i, i] - m[sel, j, j] - m[sel, k, k]) * 2.0
        qi = np.empty((int(sel.sum()), 4))
        qi[:, 0] = (m[sel, k, j] - m[sel, j, k]) / s
        qi[:, 1 + i] = 0.25 * s
        qi[:, 1 + j] = (m[sel, j, i] + m[sel, i, j]) / s
        qi[:, 1 + k] = (m[sel, k, i] + m[sel, i, k]) / s
        q[sel] = qi
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(shape + (4,))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) (normalised first)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of quaternions (..., 4), broadcasting."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) (axis times angle in [0, pi]) of quaternions (..., 4)."""
    q = np.asarray(q, dtype=float)
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    v = q[..., 1:]
    sin_half = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(sin_half, q[..., 0])
    # angle / sin(angle/2) -> 2 as the angle -> 0.
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-300), 2.0)
    return v * scale[..., None]


def rotvec_to_quat(r: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) of rotation vectors (..., 3)."""
    r = np.asarray(r, dtype=float)
    angle = np.linalg.norm(r, axis=-1)
    half = 0.5 * angle
    # sin(half) / angle -> 1/2 as the angle -> 0.
    scale = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-300), 0.5)
    return np.concatenate([np.cos(half)[..., None], r * scale[..., None]], axis=-1)


def rotvec_to_matrix(r: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) by Rodrigues' formula."""
    r = np.asarray(r, dtype=float)
    theta2 = np.sum(r * r, axis=-1)
    theta = np.sqrt(theta2)
    small = theta2 < 1e-12
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    out = np.empty(r.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - b * (y * y + z * z)
    out[..., 0, 1] = -a * z + b * x * y
    out[..., 0, 2] = a * y + b * x * z
    out[..., 1, 0] = a * z + b * x * y
    out[..., 1, 1] = 1 - b * (x * x + z * z)
    out[..., 1, 2] = -a * x + b * y * z
    out[..., 2, 0] = -a * y + b * x * z
    out[..., 2, 1] = a * x + b * y * z
    out[..., 2, 2] = 1 - b * (x * x + y * y)
    return out



def turn_limbs(points: np.ndarray, limbs, eye: np.ndarray, degrees: float = 20.0) -> np.ndarray:
    """(2 L, N, 3): for each of L limbs ``(joint, moving indices)`` of points (N, 3), a copy
    with the moving points turned by +``degrees``, then one by -``degrees``, about the joint.

    The turn axis is at right angles to the limb (joint -> first moving point) in the plane of
    the limb and the line of sight from ``eye``, so the limb sweeps across the line of sight:
    the turn an image shows most (a turn in depth is what a single view cannot see). The copies
    keep the points' dtype.
    """
    points = np.asarray(points)
    out = []
    for joint, moved in limbs:
        limb = points[moved[0]] - points[joint]
        axis = np.cross(limb, np.cross(limb, points[joint] - eye))
        for sign in (1.0, -1.0):
            turned = points.copy()
            turn = rotvec_to_matrix(sign * np.radians(degrees) * axis / np.linalg.norm(axis))
            turned[moved] = (points[moved] - points[joint]) @ turn.T + points[joint]
            out.append(turned)
    return np.array(out)

def continuous_quats(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs along axis 0 (time) so each stays in the hemisphere of the last."""
    q = np.array(q, dtype=float)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return q

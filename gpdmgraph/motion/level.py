"""Level a capture whose floor is tilted: the feet's contacts lie on a plane that is not y = 0.

CMU's walking takes 07_01, 07_02 and 07_05 were captured on a floor that rises about 20 mm per
metre along the walk (the lowest ankle marker at each foot contact, fitted to a plane: 21.1,
19.4 and 19.8 mm/m, residual sd 2-5 mm). The renders stand the person on a level floor, so a
take's body floats higher and higher above it, and the model's latent spaces decode feet at
heights that depend on where in the room their frames were captured (45-106 mm): each mm of
feet too high is seen as about 3 mm nearer the camera. :func:`level_floor` rotates a motion
so that its contact plane is level.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gpdmgraph.motion.motion import Motion
from gpdmgraph.motion.rotations import matrix_to_quat, quat_multiply, rotvec_to_matrix
from gpdmgraph.motion.skeleton import marker_indices

ANKLE_MARKERS = (11, 14)
"""The left and right ankle among the 15 markers."""
MIN_SPAN_MM = 1000.0
"""A slope is fitted only along a direction in which the contacts span at least this much."""
MIN_EXPLAINED = 0.75
"""A take is levelled only when its plane explains at least this share of the variance of its
contacts' heights. CMU's walking takes: 0.89-0.99 (they agree on the tilt, 18.5-19.0 mm/m);
135_06: 0.82; HDM05's jogging clips, which run in circles and disagree on the tilt's direction:
0.35-0.67, so their slopes are not a floor's and they stay as captured."""


def floor_contacts(motion: Motion, window_s: float = 1.0 / 3.0) -> np.ndarray:
    """(N, 3) world points (x, y, z) mm: in each window of ``window_s`` the lowest ankle marker
    at its lowest frame (a foot standing on the floor)."""
    markers = motion.joint_positions()[:, marker_indices(motion.skeleton)]
    ankles = markers[:, list(ANKLE_MARKERS)]                     # (T, 2, 3)
    step = max(1, int(round(window_s * motion.fps)))
    points = []
    for start in range(0, motion.n_frames - step + 1, step):
        chunk = ankles[start:start + step]
        frame, foot = np.unravel_index(np.argmin(chunk[..., 1]), chunk.shape[:2])
        points.append(chunk[frame, foot])
    return np.asarray(points).reshape(-1, 3)


def floor_gradient(contacts: np.ndarray) -> np.ndarray:
    """(2,) d height / d (x, z) of the plane through contact points (N, 3); see
    :func:`floor_plane`."""
    return floor_plane(contacts)[0]


def floor_plane(contacts: np.ndarray) -> tuple[np.ndarray, float]:
    """The gradient (2,) d height / d (x, z) of the plane through contact points (N, 3), fitted
    by least squares along each principal direction of the contacts that spans ``MIN_SPAN_MM``
    (along a shorter one the slope is not measured and stays 0), and the share of the
    contacts' height variance it explains (0 when nothing is fitted)."""
    ground, height = contacts[:, [0, 2]], contacts[:, 1]
    if len(ground) < 3:
        return np.zeros(2), 0.0
    centred = ground - ground.mean(axis=0)
    _, _, directions = np.linalg.svd(centred, full_matrices=False)
    coords = centred @ directions.T
    wide = np.ptp(coords, axis=0) >= MIN_SPAN_MM
    if not np.any(wide):
        return np.zeros(2), 0.0
    design = np.column_stack([np.ones(len(ground)), coords[:, wide]])
    coef = np.linalg.lstsq(design, height, rcond=None)[0]
    residual = height - design @ coef
    explained = 1.0 - residual.var() / max(height.var(), 1e-12)
    return coef[1:] @ directions[wide], float(explained)


def level_floor(motion: Motion) -> Motion:
    """The motion rotated about the world origin so that its floor contacts' plane is level
    (normal along +y); the same motion when the contacts do not span ``MIN_SPAN_MM`` or the
    plane explains less than ``MIN_EXPLAINED`` of their heights."""
    (gx, gz), explained = floor_plane(floor_contacts(motion))
    if explained < MIN_EXPLAINED:
        return motion
    normal = np.array([-gx, 1.0, -gz]) / np.sqrt(1.0 + gx * gx + gz * gz)
    axis = np.cross(normal, [0.0, 1.0, 0.0])
    angle = np.arcsin(np.clip(np.linalg.norm(axis), 0.0, 1.0))
    if angle < 1e-9:
        return motion
    level = rotvec_to_matrix(axis / np.linalg.norm(axis) * angle)
    frame = motion.skeleton.axes[0]
    # G_root = A L_root A^T; L G_root = A (A^T L A) L_root A^T
    turn = matrix_to_quat(frame.T @ level @ frame)
    rotations = motion.rotations.copy()
    rotations[:, 0] = quat_multiply(np.broadcast_to(turn, rotations[:, 0].shape),
                                    rotations[:, 0])
    return replace(motion, root_positions=motion.root_positions @ level.T, rotations=rotations)

"""Forward kinematics of many pose vectors to a few joints, compiled: the mapping stage's markers.

:meth:`FeatureSpec.selected_positions <gpdmgraph.motion.features.FeatureSpec.selected_positions>`
plans the walk once per joint set (which joints lie on the way to the wanted ones, where each
one's rotation vector comes from); this kernel then runs it pose by pose with each pose's
rotations in a small scratch array. The numpy version over all poses at once made (P, 3, 3)
temporaries for every joint, a few dozen small array operations each: 4 ms for 1000 poses, of
which the arithmetic is a tenth. The arithmetic is the same as :func:`rotvec_to_matrix
<gpdmgraph.motion.rotations.rotvec_to_matrix>` and ``Ry(heading) Rx(pitch) Rz(roll)``, in
float64; products are summed in another order, so results agree to about 1e-12 mm (a test
keeps the numpy version as the reference). Compiled with numba on first use, cached on disk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np


@dataclass(frozen=True)
class KinematicPlan:
    """The joints on the way to some wanted joints, in parent-before-child order.

    Attributes:
        parent: (n,) slot (index into the plan) of each joint's parent, -1 for the root.
        offsets: (n, 3) rest offset of each joint from its parent (mm).
        rotation: (n,) slot of each joint's rotation among the rotating joints, -1 for joints
            without children in the plan (their rotation moves nothing wanted).
        columns: (R, 3) pose-vector column of each rotating joint's rotation-vector component,
            -1 where the component is not kept (then ``fill`` holds it).
        fill: (R, 3) values of the components that are not kept.
        axes: (R, 3, 3) each rotating joint's DOF frame (``axes @ R(r) @ axes.T = R(axes r)``).
        wanted: (m,) slot of each wanted joint, in the order asked for.
    """

    parent: np.ndarray
    offsets: np.ndarray
    rotation: np.ndarray
    columns: np.ndarray
    fill: np.ndarray
    axes: np.ndarray
    wanted: np.ndarray


@numba.njit(cache=True, nogil=True)
def _rodrigues(rx, ry, rz, out):
    """Rotation matrix of rotation vector (rx, ry, rz) into out (3, 3), as rotvec_to_matrix."""
    theta2 = rx * rx + ry * ry + rz * rz
    if theta2 < 1e-12:
        a = 1.0 - theta2 / 6.0
        b = 0.5 - theta2 / 24.0
    else:
        theta = np.sqrt(theta2)
        a = np.sin(theta) / theta
        b = (1.0 - np.cos(theta)) / theta2
    out[0, 0] = 1 - b * (ry * ry + rz * rz)
    out[0, 1] = -a * rz + b * rx * ry
    out[0, 2] = a * ry + b * rx * rz
    out[1, 0] = a * rz + b * rx * ry
    out[1, 1] = 1 - b * (rx * rx + rz * rz)
    out[1, 2] = -a * rx + b * ry * rz
    out[2, 0] = -a * ry + b * rx * rz
    out[2, 1] = a * rx + b * ry * rz
    out[2, 2] = 1 - b * (rx * rx + ry * ry)


@numba.njit(cache=True, nogil=True)
def planned_positions(X, ground, heading, parent, offsets, rotation, columns, fill, axes, wanted):
    """(P, m, 3) mm positions of the plan's wanted joints for pose vectors X (P, D) (the root
    terms last, as :mod:`gpdmgraph.motion.features` lays them out), ground (P, 2), heading (P,)."""
    n_poses, dim = X.shape
    n = parent.shape[0]
    out = np.empty((n_poses, wanted.shape[0], 3))
    world = np.empty((n, 3, 3))
    position = np.empty((n, 3))
    rel = np.empty((3, 3))
    for p in range(n_poses):
        # the root: Ry(heading) @ Rx(pitch) @ Rz(roll) at (x, height, z)
        ch, sh = np.cos(heading[p]), np.sin(heading[p])
        cp, sp = np.cos(X[p, dim - 5]), np.sin(X[p, dim - 5])
        cr, sr = np.cos(X[p, dim - 4]), np.sin(X[p, dim - 4])
        # Ry Rx = [[ch, sh sp, sh cp], [0, cp, -sp], [-sh, ch sp, ch cp]], then times Rz
        world[0, 0, 0] = ch * cr + sh * sp * sr
        world[0, 0, 1] = -ch * sr + sh * sp * cr
        world[0, 0, 2] = sh * cp
        world[0, 1, 0] = cp * sr
        world[0, 1, 1] = cp * cr
        world[0, 1, 2] = -sp
        world[0, 2, 0] = -sh * cr + ch * sp * sr
        world[0, 2, 1] = sh * sr + ch * sp * cr
        world[0, 2, 2] = ch * cp
        position[0, 0] = ground[p, 0]
        position[0, 1] = X[p, dim - 6]
        position[0, 2] = ground[p, 1]
        for j in range(1, n):
            q = parent[j]
            for a in range(3):
                position[j, a] = (position[q, a] + world[q, a, 0] * offsets[j, 0]
                                  + world[q, a, 1] * offsets[j, 1]
                                  + world[q, a, 2] * offsets[j, 2])
            r = rotation[j]
            if r < 0:
                continue
            v0 = fill[r, 0] if columns[r, 0] < 0 else X[p, columns[r, 0]]
            v1 = fill[r, 1] if columns[r, 1] < 0 else X[p, columns[r, 1]]
            v2 = fill[r, 2] if columns[r, 2] < 0 else X[p, columns[r, 2]]
            _rodrigues(axes[r, 0, 0] * v0 + axes[r, 0, 1] * v1 + axes[r, 0, 2] * v2,
                       axes[r, 1, 0] * v0 + axes[r, 1, 1] * v1 + axes[r, 1, 2] * v2,
                       axes[r, 2, 0] * v0 + axes[r, 2, 1] * v1 + axes[r, 2, 2] * v2, rel)
            for a in range(3):
                for b in range(3):
                    world[j, a, b] = (world[q, a, 0] * rel[0, b] + world[q, a, 1] * rel[1, b]
                                      + world[q, a, 2] * rel[2, b])
        for m in range(wanted.shape[0]):
            for a in range(3):
                out[p, m, a] = position[wanted[m], a]
    return out

"""Compiled kernels of the vehicle's kinematic chain, shared by the plant (`sitl._kernels`) and the autopilot's
nominal model (`autopilot.dynamics._kernels`): one definition of the forward kinematics of the free flyer + RZ
chain (docs/models.md §3)."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def chain_placements(q: np.ndarray, placement_rot: np.ndarray, placement_pos: np.ndarray, rot: np.ndarray,
                     pos: np.ndarray, local: np.ndarray) -> None:
    """Fill rot (n, 3, 3) body -> world, pos (n, 3) NED (m) and local (n, 3, 3) parent -> body rotation of every
    joint k > 0 (local[0] is not written), for the n = 1 + len(placement_rot) bodies at configuration q.

    oM_0 = (R(quat), p) with R as Eigen's toRotationMatrix; oM_k = oM_{k-1} · (placement_k · R_z(q_{6+k})), the
    placement (R_k, p_k) of joint k in its parent (pinocchio's forwardKinematics).
    """
    x, y, z, w = q[3], q[4], q[5], q[6]
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz, tyy, tyz, tzz = tx * x, ty * x, tz * x, ty * y, tz * y, tz * z
    rot[0, 0, 0], rot[0, 0, 1], rot[0, 0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
    rot[0, 1, 0], rot[0, 1, 1], rot[0, 1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
    rot[0, 2, 0], rot[0, 2, 1], rot[0, 2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)
    pos[0, 0], pos[0, 1], pos[0, 2] = q[0], q[1], q[2]
    for k in range(1, rot.shape[0]):
        c, s = math.cos(q[6 + k]), math.sin(q[6 + k])
        pr = placement_rot[k - 1]
        for i in range(3):  # placement rotation · R_z(q_k)
            local[k, i, 0] = pr[i, 0] * c + pr[i, 1] * s
            local[k, i, 1] = -pr[i, 0] * s + pr[i, 1] * c
            local[k, i, 2] = pr[i, 2]
        for i in range(3):
            for m in range(3):
                rot[k, i, m] = rot[k - 1, i, 0] * local[k, 0, m] + rot[k - 1, i, 1] * local[k, 1, m] \
                    + rot[k - 1, i, 2] * local[k, 2, m]
            pos[k, i] = pos[k - 1, i] + rot[k - 1, i, 0] * placement_pos[k - 1, 0] \
                + rot[k - 1, i, 1] * placement_pos[k - 1, 1] + rot[k - 1, i, 2] * placement_pos[k - 1, 2]

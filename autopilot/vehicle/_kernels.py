"""Compiled kernels of the vehicle's kinematic chain, shared by the plant (`sitl._kernels`) and the autopilot's
nominal model (`autopilot.dynamics._kernels`): one definition of the forward kinematics of the free flyer + RZ
chain (docs/models.md §3)."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _base_placement(q: np.ndarray, rot: np.ndarray, pos: np.ndarray) -> None:
    """rot[0], pos[0] = oM_0 = (R(quat), p) of the free flyer at q, R as Eigen's toRotationMatrix computes it."""
    x, y, z, w = q[3], q[4], q[5], q[6]
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz, tyy, tyz, tzz = tx * x, ty * x, tz * x, ty * y, tz * y, tz * z
    rot[0, 0, 0], rot[0, 0, 1], rot[0, 0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
    rot[0, 1, 0], rot[0, 1, 1], rot[0, 1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
    rot[0, 2, 0], rot[0, 2, 1], rot[0, 2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)
    pos[0, 0], pos[0, 1], pos[0, 2] = q[0], q[1], q[2]


@numba.njit(cache=True)
def chain_placements(q: np.ndarray, placement_rot: np.ndarray, placement_pos: np.ndarray, rot: np.ndarray,
                     pos: np.ndarray, local: np.ndarray) -> None:
    """Fill rot (n, 3, 3) body -> world, pos (n, 3) NED (m) and local (n, 3, 3) parent -> body rotation of every
    joint k > 0 (local[0] is not written), for the n = 1 + len(placement_rot) bodies at configuration q.

    oM_0 = (R(quat), p) with R as Eigen's toRotationMatrix; oM_k = oM_{k-1} · (placement_k · R_z(q_{6+k})), the
    placement (R_k, p_k) of joint k in its parent (pinocchio's forwardKinematics).
    """
    _base_placement(q, rot, pos)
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


@numba.njit(cache=True)
def _quaternion_of(r: np.ndarray, out: np.ndarray, at: int) -> None:
    """out[at:at + 4] = the unit quaternion x, y, z, w of rotation r (3, 3), as Eigen's Quaternion(Matrix3)."""
    t = r[0, 0] + (r[1, 1] + r[2, 2])  # Eigen's unrolled trace
    if t > 0.0:
        t = math.sqrt(t + 1.0)
        out[at + 3] = 0.5 * t
        t = 0.5 / t
        out[at] = (r[2, 1] - r[1, 2]) * t
        out[at + 1] = (r[0, 2] - r[2, 0]) * t
        out[at + 2] = (r[1, 0] - r[0, 1]) * t
    else:
        i = 0
        if r[1, 1] > r[0, 0]:
            i = 1
        if r[2, 2] > r[i, i]:
            i = 2
        j = (i + 1) % 3
        k = (j + 1) % 3
        t = math.sqrt(r[i, i] - r[j, j] - r[k, k] + 1.0)
        out[at + i] = 0.5 * t
        t = 0.5 / t
        out[at + 3] = (r[k, j] - r[j, k]) * t
        out[at + j] = (r[j, i] + r[i, j]) * t
        out[at + k] = (r[k, i] + r[i, k]) * t


@numba.njit(cache=True)
def _mul3(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a b (3 x 3), each entry summed left to right as Eigen's coefficient-based product."""
    for i in range(2):
        for m in range(3):
            out[i, m] = (a[i, 0] * b[0, m] + a[i, 1] * b[1, m]) + a[i, 2] * b[2, m]
    for m in range(3):
        out[2, m] = a[2, 0] * b[0, m] + (a[2, 1] * b[1, m] + a[2, 2] * b[2, m])


@numba.njit(cache=True)
def _compose(rot: np.ndarray, pos: np.ndarray, b_rot: np.ndarray, b_pos: np.ndarray, out_rot: np.ndarray,
             out_pos: np.ndarray) -> None:
    """(out_rot, out_pos) = (rot, pos) · (b_rot, b_pos) with pinocchio's SE3 product's rounding:
    p + (R p_b summed left to right)."""
    _mul3(rot, b_rot, out_rot)
    for i in range(2):
        out_pos[i] = pos[i] + ((rot[i, 0] * b_pos[0] + rot[i, 1] * b_pos[1]) + rot[i, 2] * b_pos[2])
    out_pos[2] = pos[2] + (rot[2, 0] * b_pos[0] + (rot[2, 1] * b_pos[1] + rot[2, 2] * b_pos[2]))


@numba.njit(cache=True)
def _end_effector_pose(q: np.ndarray, placement_rot: np.ndarray, placement_pos: np.ndarray, frame_rot: np.ndarray,
                       frame_pos: np.ndarray, rot: np.ndarray, pos: np.ndarray, local: np.ndarray,
                       out: np.ndarray, at: int) -> None:
    """out[at:at + 7] = [p_ned (3), quat x, y, z, w (4)] of the frame fixed at (frame_rot, frame_pos) in the
    chain's last body at configuration q; rot, pos, local as `chain_placements` fills them, but rounded exactly as
    pinocchio's forwardKinematics and updateFramePlacement (oM_k = oM_{k-1} · (placement_k · R_z(q_k)), the
    frame at oM_n · placement), so that the values are pinocchio's to the bit."""
    _base_placement(q, rot, pos)
    n = rot.shape[0] - 1
    for k in range(1, n + 1):
        c, s = math.cos(q[6 + k]), math.sin(q[6 + k])
        pr = placement_rot[k - 1]
        for i in range(3):  # placement rotation · R_z(q_k), as pinocchio's SE3 · TransformRevolute
            local[k, i, 0] = pr[i, 0] * c + pr[i, 1] * s
            local[k, i, 1] = pr[i, 1] * c - pr[i, 0] * s
            local[k, i, 2] = pr[i, 2]
        _compose(rot[k - 1], pos[k - 1], local[k], placement_pos[k - 1], rot[k], pos[k])
    r = np.empty((3, 3))
    p = np.empty(3)
    _compose(rot[n], pos[n], frame_rot, frame_pos, r, p)
    out[at], out[at + 1], out[at + 2] = p[0], p[1], p[2]
    _quaternion_of(r, out, at + 3)


@numba.njit(cache=True)
def end_effector_kinematics(q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, placement_rot: np.ndarray,
                            placement_pos: np.ndarray, frame_rot: np.ndarray, frame_pos: np.ndarray,
                            rot: np.ndarray, pos: np.ndarray, local: np.ndarray, out: np.ndarray,
                            base_rot: np.ndarray) -> None:
    """out (20,) = the pose [p_ned (3), quat x, y, z, w (4)] and twist [linear (3), angular (3); world NED axes, at
    the frame origin] at (q, v) of the frame fixed at (frame_rot, frame_pos) in the chain's last body, then its pose
    at configuration q_ref (7), to the bit as pinocchio's forwardKinematics, updateFramePlacement and
    getFrameVelocity(LOCAL_WORLD_ALIGNED) compute them (docs/models.md §3); base_rot (3, 3) = the base's rotation
    (body FRD -> NED) at q, as Eigen's toRotationMatrix. rot (n, 3, 3), pos (n, 3), local (n, 3, 3): scratch."""
    _end_effector_pose(q, placement_rot, placement_pos, frame_rot, frame_pos, rot, pos, local, out, 0)
    base_rot[:, :] = rot[0]
    lin = np.empty(3)
    ang = np.empty(3)
    u = np.empty(3)
    for i in range(3):
        lin[i], ang[i] = v[i], v[3 + i]  # the free flyer's body twist
    n = rot.shape[0] - 1
    for k in range(1, n + 1):  # v_k = (placement_k · R_z(q_k))^-1 · v_{k-1} + e_6 qdot_k (pinocchio's actInv)
        p, lr = placement_pos[k - 1], local[k]
        cx = lin[0] - (p[1] * ang[2] - p[2] * ang[1])
        cy = lin[1] - (p[2] * ang[0] - p[0] * ang[2])
        cz = lin[2] - (p[0] * ang[1] - p[1] * ang[0])
        for i in range(3):
            u[i] = (lr[0, i] * ang[0] + lr[1, i] * ang[1]) + lr[2, i] * ang[2]
        for i in range(3):
            lin[i] = (lr[0, i] * cx + lr[1, i] * cy) + lr[2, i] * cz
        ang[0], ang[1], ang[2] = u[0], u[1], u[2] + v[5 + k]
    # LOCAL_WORLD_ALIGNED at the frame origin: R_n (v_lin + w x p_frame), R_n w
    cx = lin[0] + (ang[1] * frame_pos[2] - ang[2] * frame_pos[1])
    cy = lin[1] + (ang[2] * frame_pos[0] - ang[0] * frame_pos[2])
    cz = lin[2] + (ang[0] * frame_pos[1] - ang[1] * frame_pos[0])
    for i in range(2):
        out[7 + i] = (rot[n, i, 0] * cx + rot[n, i, 1] * cy) + rot[n, i, 2] * cz
        out[10 + i] = (rot[n, i, 0] * ang[0] + rot[n, i, 1] * ang[1]) + rot[n, i, 2] * ang[2]
    out[9] = rot[n, 2, 0] * cx + (rot[n, 2, 1] * cy + rot[n, 2, 2] * cz)
    out[12] = rot[n, 2, 0] * ang[0] + (rot[n, 2, 1] * ang[1] + rot[n, 2, 2] * ang[2])
    _end_effector_pose(q_ref, placement_rot, placement_pos, frame_rot, frame_pos, rot, pos, local, out, 13)

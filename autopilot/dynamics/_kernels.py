"""Compiled kernels of the nominal model (`autopilot.dynamics.nominal`): plain float64 arrays in, preallocated out.

One pass per control step after pinocchio's algorithms: the bodies' placements from q (the model's forward
kinematics, docs/models.md §1), their LOCAL Jacobians and Jacobian rates from pinocchio's WORLD `data.J`, `data.dJ`,
and the medium's joint-space forces of docs/control.md (2.5) / docs/models.md (3.2) with the per-body constants and
formulas of `autopilot.vehicle.hydrodynamics`. Chain layout: joint 1 the free flyer (q[0:7], v[0:6]), joints 2..7
revolute about their z axis (q[7+i], v[6+i]), each the child of the previous one.
"""

from __future__ import annotations

import numba
import numpy as np

from autopilot.vehicle._kernels import chain_placements


@numba.njit(cache=True)
def _cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> tuple[float, float, float]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True)
def _world_to_local(world: np.ndarray, col: int, px: float, py: float, pz: float, rot: np.ndarray, k: int,
                    out: np.ndarray) -> None:
    """out[k, :, col] = oM_k⁻¹ · world[:, col]: a motion column in world axes at the origin moved to body k
    (origin p_k, rotation rot[k]) and expressed in its axes, [R_kᵀ (v − p_k × ω); R_kᵀ ω]."""
    wx, wy, wz = world[3, col], world[4, col], world[5, col]
    cx, cy, cz = _cross(px, py, pz, wx, wy, wz)
    lx, ly, lz = world[0, col] - cx, world[1, col] - cy, world[2, col] - cz
    for i in range(3):
        out[k, i, col] = rot[k, 0, i] * lx + rot[k, 1, i] * ly + rot[k, 2, i] * lz
        out[k, 3 + i, col] = rot[k, 0, i] * wx + rot[k, 1, i] * wy + rot[k, 2, i] * wz


@numba.njit(cache=True)
def body_kinematics(q: np.ndarray, v: np.ndarray, placement_rot: np.ndarray, placement_pos: np.ndarray,
                    jac_world: np.ndarray, djac_world: np.ndarray, rates: bool, rot: np.ndarray, pos: np.ndarray,
                    jac: np.ndarray, djac: np.ndarray) -> None:
    """Fill rot (n, 3, 3) body -> world, pos (n, 3) NED (m), jac (n, 6, nv) LOCAL J_j and, with `rates`, djac (n, 6, nv)
    LOCAL J̇_j of the n = 1 + len(placement_rot) bodies.

    Placements: oM_1 = (R(quat), p), oM_j = oM_{j-1} · (placement_j · R_z(q_j)) (pinocchio's forward kinematics;
    R(quat) as Eigen's toRotationMatrix). Jacobians: J_j = oM_j⁻¹ · J_world on the supporting columns (pinocchio's
    getJointJacobian, LOCAL) and J̇_j = oM_j⁻¹ · J̇_world − ν_j × (oM_j⁻¹ · J_world), ν_j = J_j ζ
    (getJointJacobianTimeVariation, LOCAL).
    """
    n, nv = jac.shape[0], jac.shape[2]
    chain_placements(q, placement_rot, placement_pos, rot, pos, np.empty((n, 3, 3)))
    nu = np.empty(6)
    jac[:] = 0.0
    if rates:
        djac[:] = 0.0
    for k in range(n):
        px, py, pz = pos[k, 0], pos[k, 1], pos[k, 2]
        for col in range(6 + k):  # the free flyer's and the supporting arm joints' columns
            _world_to_local(jac_world, col, px, py, pz, rot, k, jac)
        if rates:
            for i in range(6):
                acc = 0.0
                for col in range(nv):
                    acc += jac[k, i, col] * v[col]
                nu[i] = acc
            for col in range(6 + k):
                _world_to_local(djac_world, col, px, py, pz, rot, k, djac)
                # − ν × m for the motion m = J_j column: [ω × m_v + v × m_ω ; ω × m_ω]
                a0, a1, a2 = _cross(nu[3], nu[4], nu[5], jac[k, 0, col], jac[k, 1, col], jac[k, 2, col])
                b0, b1, b2 = _cross(nu[0], nu[1], nu[2], jac[k, 3, col], jac[k, 4, col], jac[k, 5, col])
                e0, e1, e2 = _cross(nu[3], nu[4], nu[5], jac[k, 3, col], jac[k, 4, col], jac[k, 5, col])
                djac[k, 0, col] -= a0 + b0
                djac[k, 1, col] -= a1 + b1
                djac[k, 2, col] -= a2 + b2
                djac[k, 3, col] -= e0
                djac[k, 4, col] -= e1
                djac[k, 5, col] -= e2


@numba.njit(cache=True)
def medium_forces(jac: np.ndarray, djac: np.ndarray, rot: np.ndarray, v: np.ndarray, v_s: np.ndarray,
                  a_s: np.ndarray, with_accel: bool, added: bool, current_world: np.ndarray, to_hydro: np.ndarray,
                  added_mass: np.ndarray, linear: np.ndarray, quadratic: np.ndarray, buoyancy_n: np.ndarray,
                  centre: np.ndarray, tau: np.ndarray) -> None:
    """tau += Σ_j J_jᵀ [M_A,j(J_j ζ̇_s + J̇_j ζ_s + [ω_j × R_jᵀv_c; 0]) + C_A,j(ν_r,j) ν_sr,j + D_j(ν_r,j) ν_sr,j
    − f_buoy,j] (docs/control.md (2.5), docs/models.md (3.2)); ν_r,j = J_j ζ − [R_jᵀ v_c; 0], ν_sr,j = J_j ζ_s −
    [R_jᵀ v_c; 0]; D diagonal in the hydro frame (`to_hydro`), C_A ν = ν ×* (M_A ν_r) (hydrodynamics.
    added_mass_coriolis), buoyancy ρgV up at the centre of buoyancy (hydrodynamics.buoyancy_wrenches). Without
    `with_accel` the M_A J_j ζ̇_s term is left out (it belongs in the mass matrix); without `added` every M_A term."""
    n, nv = jac.shape[0], jac.shape[2]
    nu_r, nu_sr, damped, acc, wrench, p = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    for k in range(n):
        fx = rot[k, 0, 0] * current_world[0] + rot[k, 1, 0] * current_world[1] + rot[k, 2, 0] * current_world[2]
        fy = rot[k, 0, 1] * current_world[0] + rot[k, 1, 1] * current_world[1] + rot[k, 2, 1] * current_world[2]
        fz = rot[k, 0, 2] * current_world[0] + rot[k, 1, 2] * current_world[1] + rot[k, 2, 2] * current_world[2]
        for i in range(6):
            a, b, c = 0.0, 0.0, 0.0
            for col in range(nv):
                a += jac[k, i, col] * v[col]
                b += jac[k, i, col] * v_s[col]
                if added:
                    c += djac[k, i, col] * v_s[col]
                    if with_accel:
                        c += jac[k, i, col] * a_s[col]
            nu_r[i], nu_sr[i], acc[i] = a, b, c
        nu_r[0] -= fx
        nu_r[1] -= fy
        nu_r[2] -= fz
        nu_sr[0] -= fx
        nu_sr[1] -= fy
        nu_sr[2] -= fz
        for i in range(6):
            a, b = 0.0, 0.0
            for m in range(6):
                a += to_hydro[k, i, m] * nu_r[m]
                b += to_hydro[k, i, m] * nu_sr[m]
            damped[i] = (linear[k, i] + quadratic[k, i] * abs(a)) * b  # D(ν_r) ν_sr, hydro frame
        for i in range(6):
            a = 0.0
            for m in range(6):
                a += to_hydro[k, m, i] * damped[m]
            wrench[i] = a
        if added:
            c0, c1, c2 = _cross(nu_r[3], nu_r[4], nu_r[5], fx, fy, fz)  # ω_j × R_jᵀ v_c
            acc[0] += c0
            acc[1] += c1
            acc[2] += c2
            for i in range(6):
                a = 0.0
                for m in range(6):
                    wrench[i] += added_mass[k, i, m] * acc[m]
                    a += added_mass[k, i, m] * nu_r[m]
                p[i] = a
            # ν_sr ×* p = [ω × p_lin ; v × p_lin + ω × p_ang]
            a0, a1, a2 = _cross(nu_sr[3], nu_sr[4], nu_sr[5], p[0], p[1], p[2])
            b0, b1, b2 = _cross(nu_sr[0], nu_sr[1], nu_sr[2], p[0], p[1], p[2])
            e0, e1, e2 = _cross(nu_sr[3], nu_sr[4], nu_sr[5], p[3], p[4], p[5])
            wrench[0] += a0
            wrench[1] += a1
            wrench[2] += a2
            wrench[3] += b0 + e0
            wrench[4] += b1 + e1
            wrench[5] += b2 + e2
        if buoyancy_n[k] != 0.0:
            f0, f1, f2 = -rot[k, 2, 0] * buoyancy_n[k], -rot[k, 2, 1] * buoyancy_n[k], -rot[k, 2, 2] * buoyancy_n[k]
            m0, m1, m2 = _cross(centre[k, 0], centre[k, 1], centre[k, 2], f0, f1, f2)
            wrench[0] -= f0
            wrench[1] -= f1
            wrench[2] -= f2
            wrench[3] -= m0
            wrench[4] -= m1
            wrench[5] -= m2
        for col in range(nv):
            a = 0.0
            for i in range(6):
                a += jac[k, i, col] * wrench[i]
            tau[col] += a


@numba.njit(cache=True)
def rigid_law(mass_upper: np.ndarray, coriolis: np.ndarray, gravity: np.ndarray, friction: np.ndarray,
              v_s: np.ndarray, a_s: np.ndarray, tau: np.ndarray) -> None:
    """tau = M ζ̇_s + C ζ_s + g + [0; F_v q̇_s] (docs/control.md (2.5)) with M from its upper triangle (pinocchio's
    crba fills only that)."""
    nv = tau.shape[0]
    na = friction.shape[0]
    for i in range(nv):
        acc = gravity[i]
        for j in range(nv):
            acc += (mass_upper[i, j] if i <= j else mass_upper[j, i]) * a_s[j] + coriolis[i, j] * v_s[j]
        if i >= nv - na:
            acc += friction[i - nv + na] * v_s[i]
        tau[i] = acc

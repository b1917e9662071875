"""Compiled kernels of the controllers: plain float64 arrays in, preallocated arrays out.

The 12-DOF error terms and laws of docs/control.md on Python-free scalars: the SMC's reference velocity and sliding
surface ((2.1)-(2.5)) and the PID's error and law (§4). Conventions as `autopilot.control.base`: q (13) =
[p_ned, quat x,y,z,w, q_arm], v (12) = [v_body, w_body, qdot]; the reference's v_d, a_d in the desired body frame.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _finite(arr: np.ndarray) -> bool:
    for x in arr:
        if not np.isfinite(x):
            return False
    return True


@numba.njit(cache=True)
def all_finite(q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray) -> bool:
    """True when every element of the five controller inputs is finite."""
    return _finite(q) and _finite(v) and _finite(q_d) and _finite(v_d) and _finite(a_d)


@numba.njit(cache=True)
def _rotation(q: np.ndarray, out: np.ndarray) -> None:
    """out = R (3, 3) body -> world of the unit quaternion q[3:7] (x, y, z, w), as `base.quat_to_matrix`."""
    x, y, z, w = q[3], q[4], q[5], q[6]
    out[0, 0], out[0, 1], out[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    out[1, 0], out[1, 1], out[1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    out[2, 0], out[2, 1], out[2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)


@numba.njit(cache=True)
def _quat_error(q: np.ndarray, q_d: np.ndarray, eps: np.ndarray) -> float:
    """η̃, and eps = ε̃, of Q̃ = Q⁻¹ ⊗ Q_d with η̃ ≥ 0 (docs/control.md (2.1)), as `base.quat_error`."""
    x1, y1, z1, w1 = -q[3], -q[4], -q[5], q[6]
    x2, y2, z2, w2 = q_d[3], q_d[4], q_d[5], q_d[6]
    eta = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    e0 = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    e1 = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    e2 = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    norm = np.sqrt(eta * eta + (e0 * e0 + e1 * e1 + e2 * e2))
    sign = 1.0 if eta >= 0.0 else -1.0
    eps[0], eps[1], eps[2] = sign * e0 / norm, sign * e1 / norm, sign * e2 / norm
    return sign * eta / norm


@numba.njit(cache=True)
def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    out[0], out[1], out[2] = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@numba.njit(cache=True)
def _matvec(m: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    for i in range(3):
        out[i] = m[i, 0] * x[0] + m[i, 1] * x[1] + m[i, 2] * x[2]


@numba.njit(cache=True)
def _tmatvec(m: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    for i in range(3):
        out[i] = m[0, i] * x[0] + m[1, i] * x[1] + m[2, i] * x[2]


@numba.njit(cache=True)
def reference_velocity(q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
                       lam: np.ndarray, v_s: np.ndarray, a_s: np.ndarray) -> None:
    """(ζ_s, ζ̇_s) of docs/control.md (2.1), (2.2), (2.4) into v_s, a_s (12,); lam = [Λ_p (3), Λ_o (3), Λ_q (6)] (1/s).
    Analytic, from the measured ζ only; the reference's world translation as `Reference.world_translation`."""
    rot, rot_d, rot_err = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    _rotation(q, rot)
    _rotation(q_d, rot_d)
    for i in range(3):  # R̃ = Rᵀ R_d: desired expressed in the current body frame
        for j in range(3):
            rot_err[i, j] = rot[0, i] * rot_d[0, j] + rot[1, i] * rot_d[1, j] + rot[2, i] * rot_d[2, j]
    eps, t1, t2, t3 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    eta = _quat_error(q, q_d, eps)
    pd_dot, pd_ddot, w_d_b, w_err = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    _matvec(rot_d, v_d[:3], pd_dot)
    _cross(v_d[3:6], v_d[:3], t1)
    for i in range(3):
        t1[i] += a_d[i]
    _matvec(rot_d, t1, pd_ddot)
    _matvec(rot_err, v_d[3:6], w_d_b)
    for i in range(3):
        w_err[i] = w_d_b[i] - v[3 + i]  # ω̃
        t1[i] = pd_dot[i] + lam[i] * (q_d[i] - q[i])
    _tmatvec(rot, t1, t2)
    for i in range(3):
        v_s[i] = t2[i]
        v_s[3 + i] = w_d_b[i] + lam[3 + i] * eps[i]
    for i in range(6):
        v_s[6 + i] = v_d[6 + i] + lam[6 + i] * (q_d[7 + i] - q[7 + i])
        a_s[6 + i] = a_d[6 + i] + lam[6 + i] * (v_d[6 + i] - v[6 + i])
    _matvec(rot, v[:3], t1)
    for i in range(3):
        t1[i] = pd_ddot[i] + lam[i] * (pd_dot[i] - t1[i])
    _tmatvec(rot, t1, t2)
    _cross(v[3:6], v_s[:3], t3)
    for i in range(3):
        a_s[i] = -t3[i] + t2[i]
    _cross(w_err, w_d_b, t1)
    _matvec(rot_err, a_d[3:6], t2)
    _cross(eps, w_err, t3)
    for i in range(3):
        a_s[3 + i] = t1[i] + t2[i] + lam[3 + i] * 0.5 * (eta * w_err[i] - t3[i])


@numba.njit(cache=True)
def smc_surface(q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray, gains: np.ndarray,
                vehicle: bool, terms: np.ndarray) -> bool:
    """The SMC's terms into terms (4, 12): ζ_s, ζ̇_s, s = ζ_s − ζ and the feedback K_D s + K_s sat(s/Φ) of
    docs/control.md (2.5). gains (5, 12): Λ, K_D, K_s, Φ, [K_P,hold; K_D,hold]. `vehicle`: the joints follow the
    reference rates in the feed-forward and a PD holds them (feedback rows 6.. = K_P,hold q̃ + K_D,hold (q̇_d − q̇)).
    Returns False, writing nothing, when an input is not finite (`all_finite`)."""
    if not all_finite(q, v, q_d, v_d, a_d):
        return False
    v_s, a_s = terms[0], terms[1]
    reference_velocity(q, v, q_d, v_d, a_d, gains[0], v_s, a_s)
    if vehicle:
        for i in range(6, 12):
            v_s[i], a_s[i] = v_d[i], a_d[i]
    for i in range(12):
        s = v_s[i] - v[i]
        terms[2, i] = s
        terms[3, i] = gains[1, i] * s + gains[2, i] * min(max(s / gains[3, i], -1.0), 1.0)
    if vehicle:
        for i in range(6):
            terms[3, 6 + i] = gains[4, i] * (q_d[7 + i] - q[7 + i]) + gains[4, 6 + i] * (v_d[6 + i] - v[6 + i])
    return True


@numba.njit(cache=True)
def pid_error(q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray, e: np.ndarray, e_dot: np.ndarray) -> None:
    """(e, ė) (12,) of docs/control.md §4 in body and joint coordinates: e = [Rᵀ η̃₁ ; 2 ε̃ ; q̃],
    ė = [Rᵀ η̇₁d − ν₁ ; R̃ ω_d − ν₂ ; q̇_d − q̇]."""
    rot, rot_d, rot_err = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    _rotation(q, rot)
    _rotation(q_d, rot_d)
    eps, t1, t2 = np.empty(3), np.empty(3), np.empty(3)
    _quat_error(q, q_d, eps)
    for i in range(3):
        t1[i] = q_d[i] - q[i]
    _tmatvec(rot, t1, t2)
    for i in range(3):
        e[i] = t2[i]
        e[3 + i] = 2.0 * eps[i]
    for i in range(6):
        e[6 + i] = q_d[7 + i] - q[7 + i]
        e_dot[6 + i] = v_d[6 + i] - v[6 + i]
    _matvec(rot_d, v_d[:3], t1)
    _tmatvec(rot, t1, t2)
    for i in range(3):
        for j in range(3):
            rot_err[i, j] = rot[0, i] * rot_d[0, j] + rot[1, i] * rot_d[1, j] + rot[2, i] * rot_d[2, j]
    _matvec(rot_err, v_d[3:6], t1)
    for i in range(3):
        e_dot[i] = t2[i] - v[i]
        e_dot[3 + i] = t1[i] - v[3 + i]


@numba.njit(cache=True)
def pid_law(q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray, gains: np.ndarray,
            step: float, integrate: bool, integral: np.ndarray, tau: np.ndarray) -> bool:
    """τ = K_p e + K_I ∫e + K_d ė (docs/control.md §4) into tau (12,); with `integrate` first ∫e += e·step (s),
    clamped to ±∫e_max. gains (4, 12): K_p, K_I, K_d, ∫e_max. Returns False, writing nothing, when an input is not
    finite (`all_finite`; a_d is only checked)."""
    if not all_finite(q, v, q_d, v_d, a_d):
        return False
    e, e_dot = np.empty(12), np.empty(12)
    pid_error(q, v, q_d, v_d, e, e_dot)
    for i in range(12):
        if integrate:
            integral[i] = min(max(integral[i] + e[i] * step, -gains[3, i]), gains[3, i])
        tau[i] = gains[0, i] * e[i] + gains[1, i] * integral[i] + gains[2, i] * e_dot[i]
    return True


@numba.njit(cache=True)
def planar_errors(q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
                  out: np.ndarray) -> None:
    """The drive mode's planar terms (docs/control.md §5) into out (10,): e_x, e_y (m, current body frame), ψ_d − ψ
    (rad, not wrapped), v_ref, a_ref (along the reference heading), r_ref, ṙ_ref (about world down), and the measured
    v, v_lat, r; ψ = atan2(R₁₀, R₀₀) as `angles.yaw_of_rotation`."""
    rot, rot_d = np.empty((3, 3)), np.empty((3, 3))
    _rotation(q, rot)
    _rotation(q_d, rot_d)
    t1, pd_dot, pd_ddot, v_world, w_world = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    _matvec(rot_d, v_d[:3], pd_dot)
    _cross(v_d[3:6], v_d[:3], t1)
    for i in range(3):
        t1[i] += a_d[i]
    _matvec(rot_d, t1, pd_ddot)
    psi, psi_d = np.arctan2(rot[1, 0], rot[0, 0]), np.arctan2(rot_d[1, 0], rot_d[0, 0])
    c, s = np.cos(psi), np.sin(psi)
    cd, sd = np.cos(psi_d), np.sin(psi_d)
    dx, dy = q_d[0] - q[0], q_d[1] - q[1]
    _matvec(rot, v[:3], v_world)
    _matvec(rot, v[3:6], w_world)
    out[0], out[1], out[2] = c * dx + s * dy, -s * dx + c * dy, psi_d - psi
    out[3], out[4] = cd * pd_dot[0] + sd * pd_dot[1], cd * pd_ddot[0] + sd * pd_ddot[1]
    out[5] = rot_d[2, 0] * v_d[3] + rot_d[2, 1] * v_d[4] + rot_d[2, 2] * v_d[5]
    out[6] = rot_d[2, 0] * a_d[3] + rot_d[2, 1] * a_d[4] + rot_d[2, 2] * a_d[5]
    out[7], out[8], out[9] = c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1], w_world[2]


@numba.njit(cache=True)
def wheel_speeds(accel: np.ndarray, wrench: np.ndarray, measured: np.ndarray, dt: float, restart: bool,
                 wheel_y: np.ndarray, split: np.ndarray, consts: np.ndarray, rates: np.ndarray,
                 speed: np.ndarray) -> bool:
    """`land.WheelRealisation.wheel_speeds` (docs/control.md §5) into speed (6,) rad/s; rates (2,) the nominal planar
    velocity (v_c, r_c), restarted from `measured` or integrated and kept within the margins; returns `saturated`.
    consts: margin_v (m/s), margin_r (rad/s), f_r N, ε_l (m/s), μ_x N, max friction use, v_sl (m/s), lead T (s),
    wheel radius (m), max wheel speed (rad/s)."""
    for i in range(2):
        if restart:
            rates[i] = measured[i]
        else:
            rates[i] = min(max(rates[i] + accel[i] * dt, measured[i] - consts[i]), measured[i] + consts[i])
    peak = 0.0
    for i in range(6):
        hub = rates[0] - rates[1] * wheel_y[i]
        force = (split[i, 0] * wrench[0] + split[i, 1] * wrench[1]) + consts[2] * np.tanh(hub / consts[3])
        use = min(max(force / consts[4], -consts[5]), consts[5])
        rolling = hub + consts[6] * np.arctanh(use) + consts[7] * (accel[0] - accel[1] * wheel_y[i])
        speed[i] = rolling / consts[8]
        peak = max(peak, abs(speed[i]))
    saturated = peak > consts[9]
    if saturated:
        for i in range(6):
            speed[i] *= consts[9] / peak
    return saturated


@numba.njit(cache=True)
def body_reference_velocity(q: np.ndarray, q_d: np.ndarray, v_d: np.ndarray, out: np.ndarray) -> None:
    """out (3,) = Rᵀ η̇₁d = Rᵀ R_d v_d: the reference's linear velocity in the current body frame (m/s)."""
    rot, rot_d, pd_dot = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    _rotation(q, rot)
    _rotation(q_d, rot_d)
    _matvec(rot_d, v_d[:3], pd_dot)
    _tmatvec(rot, pd_dot, out)

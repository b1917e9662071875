"""Compiled kernels of the IK's per-step small-matrix algebra (docs/ik.md §2–§4), on plain float64 arrays.

pinocchio gives the Jacobians, frame placements and SE(3) logarithms; these kernels do what follows from
them in one call each, so that a step costs a few kernel calls instead of ~40 numpy calls on 6- and 12-element
arrays. The 6x6 systems are solved by LU with partial pivoting (as LAPACK's dgesv, rounding aside).

The entry points carry explicit signatures (any array layout: pinocchio's matrices are Fortran-ordered), so they
are compiled, or loaded from numba's cache, when this module is imported: at the autopilot's start, not at the
first IK step in the middle of a mission.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _lu_factor(a: np.ndarray, piv: np.ndarray) -> bool:
    """In-place LU with partial pivoting of the square a (row swaps in piv); False when a is singular."""
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big, p = abs(a[i, k]), i
        if big == 0.0:
            return False
        piv[k] = p
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
        for i in range(k + 1, n):
            a[i, k] /= a[k, k]
            f = a[i, k]
            for j in range(k + 1, n):
                a[i, j] -= f * a[k, j]
    return True


@numba.njit(cache=True)
def _lu_solve(lu: np.ndarray, piv: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """x of A x = b from `_lu_factor`'s (lu, piv); x may be b."""
    n = lu.shape[0]
    for i in range(n):
        x[i] = b[i]
    for k in range(n):
        p = piv[k]
        if p != k:
            x[k], x[p] = x[p], x[k]
    for i in range(n):
        s = x[i]
        for j in range(i):
            s -= lu[i, j] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= lu[i, j] * x[j]
        x[i] = s / lu[i, i]


# rows of the `limits` array (IkModel.kernel_limits): joint limits, the criterion's clamp, span^2, posture (rad)
Q_MIN, Q_MAX, LOWER, UPPER, SPAN2, POSTURE = range(6)


@numba.njit("void(float64[:], float64[:, :], float64[:])", cache=True)
def limit_gradient_into(q_arm: np.ndarray, limits: np.ndarray, out: np.ndarray) -> None:
    """dH/dq of the Chan-Dubey criterion (docs/ik.md (3.2)) into out, q clamped to [LOWER, UPPER] (rad)."""
    for i in range(q_arm.size):
        q_min, q_max = limits[Q_MIN, i], limits[Q_MAX, i]
        q = min(max(q_arm[i], limits[LOWER, i]), limits[UPPER, i])
        out[i] = limits[SPAN2, i] * (2 * q - q_max - q_min) / (4 * (q_max - q) ** 2 * (q - q_min) ** 2)


@numba.njit("boolean(float64[:, :], float64[:], float64[:], float64[:], float64[:], float64[:, :], float64, float64,"
            " float64[:])", cache=True)
def wpi_zeta(jac: np.ndarray, v: np.ndarray, q: np.ndarray, grad_prev: np.ndarray, w_vehicle_inv: np.ndarray,
             limits: np.ndarray, damping: float, posture_gain: float, zeta: np.ndarray) -> bool:
    """Stage 1 (docs/ik.md (2.1), (3.3)) at configuration q (13; the arm joints last): zeta (12) = J_W^# v with the
    joint-limit weights, plus the null-space posture term (I - J_W^# J) z, z = [0; k (posture - q)], when
    posture_gain k > 0; updates grad_prev (6) to |dH/dq|. `w_vehicle_inv`: W_v^-1 (6; zeros lock the vehicle);
    `limits`: IkModel.kernel_limits. False (zeta untouched) when J W^-1 J' + lambda I is singular."""
    m, nv = jac.shape
    n_arm = grad_prev.size
    n_vehicle = nv - n_arm
    q_arm = q[q.size - n_arm:]
    g = np.empty(n_arm)
    limit_gradient_into(q_arm, limits, g)
    w_inv = np.empty(nv)
    for j in range(n_vehicle):
        w_inv[j] = w_vehicle_inv[j]
    for i in range(n_arm):
        gi = abs(g[i])
        w_inv[n_vehicle + i] = 1.0 / (1.0 + gi if gi - grad_prev[i] >= 0.0 else 1.0)
        grad_prev[i] = gi
    jw = np.empty((m, nv))
    for r in range(m):
        for j in range(nv):
            jw[r, j] = jac[r, j] * w_inv[j]
    gram = np.empty((m, m))
    for r in range(m):
        for c in range(m):
            s = 0.0
            for j in range(nv):
                s += jw[r, j] * jac[c, j]
            gram[r, c] = s
        gram[r, r] += damping
    piv = np.empty(m, np.int64)
    if not _lu_factor(gram, piv):
        return False
    y = np.empty(m)
    _lu_solve(gram, piv, v, y)
    z = np.zeros(nv)
    if posture_gain > 0.0:  # zeta += z - J_W^# (J z)
        for i in range(n_arm):
            z[n_vehicle + i] = posture_gain * (limits[POSTURE, i] - q_arm[i])
        jz = np.empty(m)
        for r in range(m):
            s = 0.0
            for j in range(nv):
                s += jac[r, j] * z[j]
            jz[r] = s
        _lu_solve(gram, piv, jz, jz)
        for r in range(m):
            y[r] -= jz[r]
    for j in range(nv):
        s = 0.0
        for r in range(m):
            s += jw[r, j] * y[r]
        zeta[j] = s + z[j]
    return True


@numba.njit("boolean(float64[:, :], float64[:, :], float64[:], float64, float64[:], float64[:], boolean)",
            cache=True)
def newton_arm_step(jlog: np.ndarray, jac: np.ndarray, e: np.ndarray, max_step_rad: float, q: np.ndarray,
                    dq: np.ndarray, solved: bool) -> bool:
    """One Newton step of stage 2 (docs/ik.md (4.1)): dq = (Jlog6 J_arm)^-1 e unless `solved` (dq given), scaled
    to at most max_step_rad per joint, added to the arm joints q[-6:]. False (q untouched) when the matrix is
    singular (the caller then passes a least-squares dq with solved=True)."""
    n = dq.size
    off = jac.shape[1] - n
    if not solved:
        a = np.empty((n, n))
        for r in range(n):
            for c in range(n):
                s = 0.0
                for k in range(jlog.shape[1]):
                    s += jlog[r, k] * jac[k, off + c]
                a[r, c] = s
        piv = np.empty(n, np.int64)
        if not _lu_factor(a, piv):
            return False
        _lu_solve(a, piv, e, dq)
    step = 0.0
    for i in range(n):
        step = max(step, abs(dq[i]))
    if step > max_step_rad:  # keep Newton near the stage-1 branch
        for i in range(n):
            dq[i] *= max_step_rad / step
    qn = q.size - n
    for i in range(n):
        q[qn + i] += dq[i]
    return True

"""Energy-optimal bevel angles: a slow outer loop that turns the bevels for least shaft power (docs/allocation.md §6).

PX4-style split kept: the effectiveness (`compute_effectiveness`) and the thrust allocator (`QpAllocator`) are
untouched; this loop only chooses the bevel *targets* of FLY (rotors) or SWIM (thrusters). Every `period_steps`
control steps it linearises, about the measured bevels beta and the low-pass filtered demanded wrench tau, the
shaft power of the exact thrusts T = B(beta)^-1 tau (6.1)-(6.2) and the authority margin rows (6.3), and solves
one small QP (6.5) on OSQP (warm-started) for the bevel step: least linearised power, the margin of control
authority kept in every direction, the step within the servo rate and the bevels within the role's range (6.4).
The caller creeps the commands towards the target (a unit turned more than 2 deg away gives no thrust).
A singular B, an infeasible linearisation or non-finite input keep the last target (logged once per episode).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from autopilot.allocation.effectiveness import Role, compute_effectiveness, is_rotor, role_moment_constant
from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.description import DrivesDescription

log = logging.getLogger(__name__)

N_UNITS = 6
N_WRENCH = 6
WHEEL_BAND_RAD = math.radians(10.0)  # |beta - pi| below this is a WHEEL (docs/drives.md §2)
ROTOR_WHEEL_CLEARANCE_RAD = math.radians(20.0)  # a rotor's bevel stays this far outside the WHEEL band
MAX_CONDITION = 1e4  # cond(B) above this counts as singular: (6.1) is not trusted, the bevels stay
UNBOUNDED = 1e30  # OSQP_INFTY
FEASIBLE_RESIDUAL = 0.05  # OSQP at max_iter, primal residual below this (N; the step is clipped to its box): taken
QP_TOLERANCE = 1e-4  # OSQP eps_abs = eps_rel: each step is one of many, re-linearised the next outer step
QP_MAX_ITER = 200  # OSQP iterations per outer step (p99 cost); a feasible point at the cap is taken (FEASIBLE_RESIDUAL)
SLACK_CURVATURE = 1e2  # W/N^2 on the margin slack of (6.5): keeps the QP strictly convex and well scaled
MIN_POWER_W = 1.0  # the power under rho of (6.5): a floor (a thruster at rest draws nothing)


@dataclass(frozen=True)
class BevelRange:
    """Admissible bevel angles (rad) of a role, one interval [lower, upper] on the unwrapped angle."""

    lower_rad: float
    upper_rad: float

    def contains(self, beta_rad: np.ndarray, tol: float = 1e-9) -> bool:
        b = np.asarray(beta_rad, dtype=float)
        return bool(np.all((b >= self.lower_rad - tol) & (b <= self.upper_rad + tol)))


def role_bevel_range(role: Role) -> BevelRange:
    """(6.4): a rotor keeps |beta - pi| >= WHEEL_BAND_RAD + ROTOR_WHEEL_CLEARANCE_RAD (beta in [-150, 150] deg, so
    it never crosses the wheel band, the servo turning the short way); a thruster (hub in the water) is a thruster
    at any angle: the whole turn [-pi, pi] (the loop never wraps it through pi)."""
    if is_rotor(role):
        edge = math.pi - WHEEL_BAND_RAD - ROTOR_WHEEL_CLEARANCE_RAD
        return BevelRange(-edge, edge)
    return BevelRange(-math.pi, math.pi)


@dataclass(frozen=True)
class BevelOptimizerSettings:
    """Outer-loop settings; margins are the `CA_BEVEL_MRG_F` / `CA_BEVEL_MRG_M` parameters."""

    margin_force_n: float = 1.5  # authority kept along +-Fx, +-Fy, +-Fz (N) ...
    margin_moment_nm: float = 0.5  # ... and +-Mx, +-My, +-Mz (N m): the fixed FLY bevels' smallest at hover
    period_steps: int = 5  # control steps per outer step
    wrench_time_constant_s: float = 0.5  # low-pass of the demanded wrench (its mean and its variance)
    spread_sigmas: float = 2.5  # (6.9): the margin covers this many standard deviations of the wrench about its mean
    step_weight: float = 9.0  # rho / P of (6.5), rad^-2: the proximal term of the step, relative to the power now
    slack_weight: float = 1e4  # W/N of margin violated: (6.5) stays feasible, violation first

    def margins(self) -> np.ndarray:
        """(6,) required authority per wrench axis [N, N, N, N m, N m, N m]."""
        return np.r_[np.full(3, self.margin_force_n), np.full(3, self.margin_moment_nm)]


def shaft_power_coefficient(drives: DrivesDescription, role: Role) -> float:
    """c of P = c |T|^1.5 (W N^-1.5): shaft power Q w with Q = kappa T and |T| = k w^2 (docs/drives.md (3.1))."""
    k = drives.rotor_thrust_coefficient if is_rotor(role) else drives.water_thrust_coefficient
    return role_moment_constant(drives, role) / math.sqrt(k)


def shaft_power_w(drives: DrivesDescription, role: Role, thrust_n: np.ndarray) -> float:
    """(6.2) the nominal shaft power (W) of the thrusts (N): sum_i c |T_i|^1.5."""
    t = np.abs(np.asarray(thrust_n, dtype=float))
    return float(shaft_power_coefficient(drives, role) * np.sum(t * np.sqrt(t)))


def effectiveness_derivative(drives: DrivesDescription, beta_rad: np.ndarray, kappa: float,
                             effectiveness: np.ndarray | None = None) -> np.ndarray:
    """(6.6) dB/dbeta: column j = d b_j / d beta_j (6, 6), exact from three evaluations of (1.1); `effectiveness`
    is B(beta) when the caller has it."""
    beta = np.asarray(beta_rad, dtype=float)
    b = compute_effectiveness(drives, beta, kappa) if effectiveness is None else effectiveness
    quarter = compute_effectiveness(drives, beta + 0.5 * math.pi, kappa)
    half = compute_effectiveness(drives, beta + math.pi, kappa)
    return quarter - 0.5 * (b + half)


def authority(effectiveness: np.ndarray, thrust_n: np.ndarray, thrust_min_n: np.ndarray,
              thrust_max_n: np.ndarray) -> np.ndarray:
    """(6.3) (2, 6): the largest extra wrench along +e_k (row 0) and -e_k (row 1) with the rest held, the thrusts
    T + m B^-1 (+-e_k) within the bounds; 0 where T itself is out of bounds, inf when no bound limits it."""
    b_inv = np.linalg.inv(effectiveness)
    t = np.asarray(thrust_n, dtype=float)[:, None]
    up = (np.asarray(thrust_max_n, dtype=float)[:, None] - t)
    down = (t - np.asarray(thrust_min_n, dtype=float)[:, None])
    out = np.empty((2, N_WRENCH))
    with np.errstate(divide="ignore"):
        for row, sign in enumerate((1.0, -1.0)):
            d = sign * b_inv  # dT per unit of extra wrench along sign e_k, column k
            room = np.where(d > 0, up / d, np.where(d < 0, down / -d, np.inf))
            out[row] = np.maximum(np.min(room, axis=0), 0.0)
    return out


class BevelOptimizer:
    """The outer loop of one role (see the module docstring); `update` each control step, `reset` on a new episode."""

    def __init__(self, drives: DrivesDescription, role: Role, dt_s: float,
                 settings: BevelOptimizerSettings | None = None) -> None:
        self.drives = drives
        self.role = role
        self.dt_s = dt_s
        self.range = role_bevel_range(role)
        self._kappa = role_moment_constant(drives, role)
        self._c = shaft_power_coefficient(drives, role)
        self._solver: osqp.OSQP | None = None
        self._a_rows = 2 * N_UNITS * N_WRENCH + N_UNITS + 1  # margin rows, the step box, the slack
        self.configure(settings or BevelOptimizerSettings())
        self.reset()

    def configure(self, settings: BevelOptimizerSettings) -> None:
        """New settings (margins, weights); the solver is rebuilt at the next outer step."""
        non_negative = (settings.wrench_time_constant_s, settings.spread_sigmas, settings.margin_force_n,
                        settings.margin_moment_nm, settings.slack_weight)
        if settings.period_steps < 1 or not settings.step_weight > 0 or not all(x >= 0 for x in non_negative) \
                or not all(math.isfinite(x) for x in (settings.step_weight, *non_negative)):
            raise ValueError(f"bevel optimiser settings out of range: {settings}")
        self.settings = settings
        self._margins = settings.margins()
        self._step_max = self.drives.servo_rate_rad_s * settings.period_steps * self.dt_s  # (6.4) the servo's slew
        self._alpha = 1.0 if settings.wrench_time_constant_s == 0 else \
            1.0 - math.exp(-self.dt_s / settings.wrench_time_constant_s)
        self._solver = None

    def reset(self) -> None:
        """Forget the filtered wrench, the target and the warm start (a new episode: arming, a domain change)."""
        self._wrench: np.ndarray | None = None
        self._wrench_var = np.zeros(N_WRENCH)
        self.last_margins = self._margins.copy()
        self.target_rad: np.ndarray | None = None
        self._countdown = 0
        self._warned: set[str] = set()
        self.last_status = "reset"
        self.last_power_w = math.nan
        self.last_margin_slack = math.nan

    def update(self, measured_bevel_rad: np.ndarray, wrench: np.ndarray, thrust_min_n: np.ndarray,
               thrust_max_n: np.ndarray) -> np.ndarray:
        """The bevel target (rad, (6,), wrapped) for this control step: an outer step every `period_steps` calls,
        else the last target. `wrench` is the demanded [F; M] (FRD, N and N m)."""
        beta = np.asarray(measured_bevel_rad, dtype=float)
        tau = np.asarray(wrench, dtype=float)
        if beta.shape != (N_UNITS,) or tau.shape != (N_WRENCH,) or not (np.isfinite(beta).all()
                                                                         and np.isfinite(tau).all()):
            self._warn_once("input", "bevel optimiser: non-finite or mis-shaped input; keeping the last target")
            return self._hold(beta)
        if self._wrench is None:
            self._wrench, self._wrench_var = tau.copy(), np.zeros(N_WRENCH)
        else:  # (6.9) exponentially weighted mean and variance
            deviation = tau - self._wrench
            self._wrench = self._wrench + self._alpha * deviation
            self._wrench_var = (1.0 - self._alpha) * (self._wrench_var + self._alpha * deviation * deviation)
        if self.target_rad is not None and self._countdown > 0:
            self._countdown -= 1
            return self.target_rad
        self._countdown = self.settings.period_steps - 1
        step = self._outer_step(wrap_angle(beta), np.asarray(thrust_min_n, float), np.asarray(thrust_max_n, float))
        if step is None:
            return self._hold(beta)
        self.target_rad = wrap_angle(wrap_angle(beta) + step)
        return self.target_rad

    def _hold(self, beta: np.ndarray) -> np.ndarray:
        """The last target, or (none yet) the measured bevels when finite, so nothing moves."""
        if self.target_rad is None and beta.shape == (N_UNITS,) and np.isfinite(beta).all():
            self.target_rad = wrap_angle(beta)
        return self.target_rad if self.target_rad is not None else np.zeros(N_UNITS)

    def _warn_once(self, key: str, text: str) -> None:
        self.last_status = key
        if key not in self._warned:
            self._warned.add(key)
            log.warning(text)

    def _outer_step(self, beta: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
        """One linearisation and QP (6.5): the bevel step (rad), or None (singular B, solver failure)."""
        b = compute_effectiveness(self.drives, beta, self._kappa)
        singular_values = np.linalg.svd(b, compute_uv=False)
        if not singular_values[-1] * MAX_CONDITION > singular_values[0]:  # also NaN
            self._warn_once("singular", "bevel optimiser: B(beta) singular; the bevels stay")
            return None
        b_inv = np.linalg.inv(b)
        t = b_inv @ self._wrench  # (6.1)
        u = b_inv @ effectiveness_derivative(self.drives, beta, self._kappa, b)  # column j: B^-1 db_j/dbeta_j
        dt_db = -u * t[None, :]  # (6.7) dT_i/dbeta_j
        dp_dt = 1.5 * self._c * np.sign(t) * np.sqrt(np.abs(t))
        grad = dp_dt @ dt_db  # (6.8) dP/dbeta
        self.last_power_w = float(self._c * np.sum(np.abs(t) ** 1.5))
        # (6.3) rows per unit i and axis k: hi_i - T_i - m_k |B^-1_ik| >= 0 and T_i - m_k |B^-1_ik| - lo_i >= 0
        d_inv = -np.einsum("ij,jk->ikj", u, b_inv)  # d B^-1_ik / d beta_j
        margins = np.maximum(self._margins, self.settings.spread_sigmas * np.sqrt(self._wrench_var))  # (6.9)
        self.last_margins = margins
        reach = margins[None, :] * np.abs(b_inv)  # (i, k)
        d_reach = margins[None, :, None] * np.sign(b_inv)[:, :, None] * d_inv  # (i, k, j)
        g_up = (hi - t)[:, None] - reach
        g_down = (t - lo)[:, None] - reach
        j_up = -dt_db[:, None, :] - d_reach
        j_down = dt_db[:, None, :] - d_reach
        g = np.concatenate((g_up.ravel(), g_down.ravel()))
        jac = np.concatenate((j_up.reshape(-1, N_UNITS), j_down.reshape(-1, N_UNITS)))
        box_lo = np.maximum(-self._step_max, self.range.lower_rad - beta)
        box_hi = np.minimum(self._step_max, self.range.upper_rad - beta)
        if np.any(box_lo > box_hi):  # a measured bevel outside the range (a transition's end): back into it
            box_lo = np.minimum(box_lo, box_hi)
            box_hi = np.maximum(box_lo, box_hi)
        a = np.zeros((self._a_rows, N_UNITS + 1))
        n_margin = g.size
        a[:n_margin, :N_UNITS] = jac
        a[:n_margin, N_UNITS] = 1.0
        a[n_margin:n_margin + N_UNITS, :N_UNITS] = np.eye(N_UNITS)
        a[-1, N_UNITS] = 1.0
        reach_in_box = np.abs(jac).sum(axis=1) * self._step_max  # |J dbeta| at most this within the step box
        lower = np.concatenate((np.where(g > reach_in_box, -UNBOUNDED, -g), box_lo, [0.0]))
        upper = np.concatenate((np.full(n_margin, UNBOUNDED), box_hi, [UNBOUNDED]))
        rho = self.settings.step_weight * max(self.last_power_w, MIN_POWER_W)  # (6.5) W/rad^2
        q = np.r_[grad, self.settings.slack_weight] / rho  # (6.5) over rho: O(1) numbers
        x = self._solve(q, a, lower, upper, SLACK_CURVATURE / rho)
        if x is None:
            return None
        self.last_margin_slack = float(x[N_UNITS])
        self.last_status = "solved"
        return np.clip(x[:N_UNITS], box_lo, box_hi)

    def _solve(self, q: np.ndarray, a: np.ndarray, lower: np.ndarray, upper: np.ndarray,
               slack_curvature: float) -> np.ndarray | None:
        """(6.5) on OSQP; A is stored with its full pattern (explicit zeros) so `update(Ax=)` keeps it."""
        values = a.ravel(order="F")
        if self._solver is None:
            n_rows, n_cols = a.shape
            indices = np.tile(np.arange(n_rows), n_cols)
            a_csc = sp.csc_matrix((values, indices, np.arange(0, n_rows * (n_cols + 1), n_rows)), shape=a.shape)
            p = sp.diags(np.r_[np.ones(N_UNITS), slack_curvature], format="csc")
            self._solver = osqp.OSQP()
            self._solver.setup(p, q, a_csc, lower, upper, verbose=False, warm_starting=True, polishing=False,
                               eps_abs=QP_TOLERANCE, eps_rel=QP_TOLERANCE, max_iter=QP_MAX_ITER)
        else:
            self._solver.update(q=q, l=lower, u=upper, Ax=values, Px=np.r_[np.ones(N_UNITS), slack_curvature])
        res = self._solver.solve(raise_error=False)
        self.last_iterations = res.info.iter
        status = osqp.SolverStatus(res.info.status_val)
        feasible = status in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE) or (
            status == osqp.SolverStatus.OSQP_MAX_ITER_REACHED and res.info.prim_res <= FEASIBLE_RESIDUAL)
        if not feasible or res.x is None or not np.isfinite(res.x).all():
            self._warn_once("solver", f"bevel optimiser: OSQP {res.info.status}; the bevels stay")
            return None
        return np.asarray(res.x, dtype=float)

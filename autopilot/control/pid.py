"""PID baseline (docs/control.md §4, the paper's eq. 21) with anti-windup.

τ = K_p e + K_I ∫e + K_d ė, e = [Rᵀ η̃₁ ; 2 ε̃ ; q̃] (body and joint coordinates, so τ is directly a body
wrench + joint torques), ė = [Rᵀ η̇₁d − ν₁ ; R̃ ω_d − ν₂ ; q̇_d − q̇]. Gains scale with the inertia as the
SMC's do: K_p = G ω², K_d = 2 ζ_d ω G, K_I = k_i ω K_p with G = diag(M̂(q0)).

No model feed-forward by default (the paper's plain PID: gravity and buoyancy are left to the integral);
`gravity_feedforward=True` adds the nominal ĝ(q) (gravity minus buoyancy of the nominal model).
Anti-windup: each ∫e component is clamped so that |K_I ∫e| stays below the nominal static load at q0
(weight minus buoyancy, its moment, the joints' gravity torques) plus a margin for the disturbances,
and integration stops while the allocator reports saturation (`saturated=True`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.control import _kernels
from autopilot.control.base import ControlOutput, Reference, finite_state
from autopilot.dynamics.nominal import NominalModel, inertia_diagonal, static_load
from autopilot.estimation.base import StateEstimate
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S


def _vec(value, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


@dataclass(frozen=True)
class PidParams:
    """PID parameters; per-row vectors are 12 long ([force x3, moment x3, joints x6]) or scalars."""

    # ω per row (1/s), matched to the SMC's Λ (position 4, attitude 8, joints 8). With 4 on attitude and
    # joints the plain PID hovering in air has a slow unstable mode (linearised eigenvalue +0.08 ± 1.2j 1/s).
    bandwidth_rad_s: float | tuple[float, ...] = (4.0,) * 3 + (8.0,) * 9
    damping_ratio: float = 1.0  # ζ_d
    integral_ratio: float = 0.2  # k_i: K_I = k_i ω K_p
    # anti-windup: |K_I ∫e| ≤ ‖ĝ(q0)‖ (per block: force, moment; per joint) + integral_margin (N, N m)
    integral_margin: tuple[float, ...] = (30.0, 30.0, 30.0, 2.0, 2.0, 2.0, 2.0, 2.0, 1.0, 0.2, 0.2, 0.2)
    gravity_feedforward: bool = False
    dt_s: float = DEFAULT_CONTROL_PERIOD_S  # nominal control period (used when the time stamps do not advance sensibly)


@dataclass
class PidData:
    """Integrator state."""

    integral: np.ndarray  # ∫e (12,): m s, rad s
    last_t: float | None = None


def pid_error(reference: Reference, estimate: StateEstimate) -> tuple[np.ndarray, np.ndarray]:
    """(e, ė) in body and joint coordinates (docs/control.md §4; `_kernels.pid_error`)."""
    e, e_dot = np.empty(12), np.empty(12)
    _kernels.pid_error(estimate.q, estimate.v, reference.q, reference.v, e, e_dot)
    return e, e_dot


class PidController:
    """PID with anti-windup; owns its integrator state."""

    def __init__(self, nominal: NominalModel, q0: np.ndarray, params: PidParams | None = None):
        self.nominal = nominal
        self.params = params or PidParams()
        p = self.params
        self.gain_scale = inertia_diagonal(nominal, np.asarray(q0, float))
        w = _vec(p.bandwidth_rad_s, 12)
        self.k_p = self.gain_scale * w * w
        self.k_d = self.gain_scale * 2.0 * p.damping_ratio * w
        self.k_i = p.integral_ratio * w * self.k_p
        self._nominal_data = nominal.create_data()
        static = static_load(nominal, self._nominal_data, np.asarray(q0, float))
        load = np.r_[np.full(3, np.linalg.norm(static[:3])), np.full(3, np.linalg.norm(static[3:6])),
                     np.abs(static[6:])]
        self.integral_limit = load + _vec(p.integral_margin, 12)  # N, N m
        self.integral_max = self.integral_limit / self.k_i
        self._gains = np.vstack((self.k_p, self.k_i, self.k_d, self.integral_max))  # rows of `_kernels.pid_law`
        self.state = PidData(np.zeros(12))
        self._last = ControlOutput(np.zeros(6), np.zeros(6))

    def reset(self) -> None:
        self.state = PidData(np.zeros(12))
        self._last = ControlOutput(np.zeros(6), np.zeros(6))

    def _step_s(self, t: float) -> float:
        last = self.state.last_t
        if last is None:
            return 0.0
        step = t - last
        return step if 0.0 < step <= 5.0 * self.params.dt_s else self.params.dt_s

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput:
        """τ = K_p e + K_I ∫e + K_d ė (+ ĝ if configured); ∫e frozen while `saturated`."""
        tau = np.empty(12)
        if not _kernels.pid_law(estimate.q, estimate.v, reference.q, reference.v, reference.a, self._gains,
                                self._step_s(estimate.t), not saturated, self.state.integral, tau):  # ∫e in place
            finite_state(estimate, reference)  # logs the non-finite input
            return self._last
        self.state.last_t = estimate.t
        if self.params.gravity_feedforward:
            tau += static_load(self.nominal, self._nominal_data, estimate.q)
        self._last = ControlOutput(tau[:6], tau[6:])
        return self._last

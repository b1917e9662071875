"""PID controllers (docs/control.md §4): the paper's plain PID (eq. 21, `pid-plain`) and the fair PID (`pid`).

Both: τ_fb = K_p e + K_I ∫e + K_d ė, e = [Rᵀ η̃₁ ; 2 ε̃ ; q̃] (body and joint coordinates, so τ is directly a body
wrench + joint torques), ė = [Rᵀ η̇₁d − ν₁ ; R̃ ω_d − ν₂ ; q̇_d − q̇] (the reference velocity is in the D term).
Anti-windup: each ∫e component is clamped to a documented |K_I ∫e| limit, and integration stops while the allocator
reports saturation (`saturated=True`). The integral restarts at zero on `reset` (the commander resets the stack at
arming and at every domain entry).

- `PidParams` (the paper's plain PID, docs/control.md (4.1)): K_p = G ω², K_d = 2 ζ_d ω G, K_I = k_i ω K_p with
  G = diag(M̂(q0)) and hand-set ω; no model feed-forward by default (gravity and buoyancy are left to the integral,
  whose limit is therefore the static load plus a margin); `gravity_feedforward=True` adds ĝ(q).
- `MatchedPidParams` (the fair PID, docs/control.md (4.2)-(4.4)): K_p, K_d equal the linear loop of an SMC inside its
  boundary layer row by row (`matched_gains`: same natural frequency and damping), K_I puts the integral corner a
  decade below the loop's slowest closed-loop pole, the model feed-forward τ_ff = M̂ ζ̇_d + Ĉ ζ_d + D̂ ζ_d + ĝ is the
  SMC's nominal terms on the reference (no Λ), and the integral limit is the SMC's disturbance bound K_s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.control import _kernels
from autopilot.control.base import ControlOutput, Reference, finite_state
from autopilot.control.smc import SmcController, SmcParams, reference_velocity
from autopilot.dynamics.nominal import NominalModel, inertia_diagonal, law_terms, static_load
from autopilot.estimation.base import StateEstimate
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S

NO_LAMBDA = (np.zeros(3), np.zeros(3), np.zeros(6))  # Λ = 0 (read only): `reference_velocity` gives ζ_d, ζ̇_d


def _vec(value, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


@dataclass(frozen=True)
class PidParams:
    """The paper's plain PID (`pid-plain`); per-row vectors: 12 long ([force x3, moment x3, joints x6]) or scalars."""

    # ω per row (1/s), the paper set-up's hand choice (position 4, attitude 8, joints 8; not a bandwidth match to the
    # SMC: see `matched_gains`). With 4 on attitude and joints the plain PID hovering in air has a slow unstable mode
    # (linearised eigenvalue +0.08 ± 1.2j 1/s).
    bandwidth_rad_s: float | tuple[float, ...] = (4.0,) * 3 + (8.0,) * 9
    damping_ratio: float = 1.0  # ζ_d
    integral_ratio: float = 0.2  # k_i: K_I = k_i ω K_p
    # anti-windup: |K_I ∫e| ≤ ‖ĝ(q0)‖ (per block: force, moment; per joint) + integral_margin (N, N m)
    integral_margin: tuple[float, ...] = (30.0, 30.0, 30.0, 2.0, 2.0, 2.0, 2.0, 2.0, 1.0, 0.2, 0.2, 0.2)
    gravity_feedforward: bool = False
    dt_s: float = DEFAULT_CONTROL_PERIOD_S  # nominal control period (used when the time stamps do not advance sensibly)


@dataclass(frozen=True)
class MatchedPidParams:
    """The fair PID (`pid`): gains matched to `smc` in `smc_mode` (docs/control.md (4.3)), model feed-forward."""

    smc: SmcParams  # the SMC of the same domain, whose linear loop the PID matches (its dt_s is the control period)
    smc_mode: str  # that SMC's mode: "vehicle" (FLY, arm held) or "full" (SWIM)
    integral_ratio: float = 0.1  # ω_I / ω_dom: K_I = ratio ω_dom K_p, the integral corner a decade below the loop's
    # slowest closed-loop pole ω_dom (`slowest_pole`)

    @property
    def dt_s(self) -> float:
        return self.smc.dt_s


@dataclass(frozen=True)
class PidGains:
    """Per-row gains (12,): K_p (N/m, N m/rad), K_I (K_p per s), K_d (N s/m, N m s/rad), limit of |K_I ∫e| (N, N m)."""

    k_p: np.ndarray
    k_i: np.ndarray
    k_d: np.ndarray
    integral_limit: np.ndarray


def plain_gains(nominal: NominalModel, q0: np.ndarray, p: PidParams) -> PidGains:
    """docs/control.md (4.1): K_p = G ω², K_d = 2 ζ_d ω G, K_I = k_i ω K_p; limit = the static load at q0 + margin."""
    gain_scale = inertia_diagonal(nominal, q0)
    w = _vec(p.bandwidth_rad_s, 12)
    k_p = gain_scale * w * w
    static = static_load(nominal, nominal.create_data(), q0)
    load = np.r_[np.full(3, np.linalg.norm(static[:3])), np.full(3, np.linalg.norm(static[3:6])), np.abs(static[6:])]
    return PidGains(k_p, p.integral_ratio * w * k_p, gain_scale * 2.0 * p.damping_ratio * w,
                    load + _vec(p.integral_margin, 12))


def linear_damping(nominal: NominalModel, q0: np.ndarray, current_ned_m_s: np.ndarray) -> np.ndarray:
    """diag D̂ (12,) at rest (N s/m, N m s/rad): `law_terms` at ζ = 0 is ĝ + D̂ ζ_s, linear in ζ_s."""
    data, zero = nominal.create_data(), np.zeros(12)
    rest = law_terms(nominal, data, q0, zero, zero, zero, current_ned_m_s)
    return np.array([law_terms(nominal, data, q0, zero, unit, zero, current_ned_m_s)[i] - rest[i]
                     for i, unit in enumerate(np.eye(12))])


def smc_linear_loop(nominal: NominalModel, q0: np.ndarray, smc: SmcParams, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(K_p, K_d) (12,) of the SMC's law inside its boundary layer in the PID's error coordinates (docs/control.md
    (4.3)): per row s = ė + Λ_e e and K = K_D + K_s/Φ give τ_fb = (K + D̂) Λ_e e + (G Λ_e + K) ė (D̂ζ_s adds D̂ Λ_e e);
    Λ_e = Λ_p, Λ_o/2 (e is 2ε̃, ζ_s uses Λ_o ε̃), Λ_q; in "vehicle" mode the joints are the SMC's hold PD. Read from an
    `SmcController`, the one definition of Λ, K_D, K_s and Φ."""
    ctrl = SmcController(nominal, q0, smc, mode)
    lam_e = np.concatenate((ctrl.lambda_p, 0.5 * ctrl.lambda_o, ctrl.lambda_q))
    stiffness = ctrl.k_d + ctrl.k_s / ctrl.phi  # K_s/Φ = 0 on rows without a switching term (Φ = ∞)
    damping = linear_damping(nominal, q0, np.asarray(smc.current_ned_m_s, float))
    k_p, k_d = (stiffness + damping) * lam_e, ctrl.gain_scale * lam_e + stiffness
    if mode == "vehicle":
        k_p[6:], k_d[6:] = ctrl.hold_kp, ctrl.hold_kd
    return k_p, k_d


def slowest_pole(gain_scale: np.ndarray, k_p: np.ndarray, k_d: np.ndarray) -> np.ndarray:
    """|Re| of the slower root of G s² + K_d s + K_p per row (1/s): the PD loop's dominant closed-loop pole."""
    disc = np.sqrt(np.maximum(k_d * k_d - 4.0 * gain_scale * k_p, 0.0))
    return (k_d - disc) / (2.0 * gain_scale)


def matched_gains(nominal: NominalModel, q0: np.ndarray, p: MatchedPidParams) -> PidGains:
    """docs/control.md (4.3), (4.4): K_p, K_d of `smc_linear_loop` (so ω_n = √(K_p/G), ζ = K_d/(2√(K_p G)) equal the
    SMC's), K_I = r ω_dom K_p with ω_dom the PD loop's slowest pole (`slowest_pole`, = Λ_e where the SMC has a switching
    term) and r = `integral_ratio`; |K_I ∫e| ≤ the SMC's disturbance bound K_s."""
    k_p, k_d = smc_linear_loop(nominal, q0, p.smc, p.smc_mode)
    omega_dom = slowest_pole(inertia_diagonal(nominal, q0), k_p, k_d)
    return PidGains(k_p, p.integral_ratio * omega_dom * k_p, k_d, _vec(p.smc.k_s, 12))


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
    """PID with anti-windup; owns its integrator state. `params`: `PidParams` (plain, the default) or
    `MatchedPidParams` (fair)."""

    def __init__(self, nominal: NominalModel, q0: np.ndarray, params: PidParams | MatchedPidParams | None = None):
        self.nominal = nominal
        self.params = params or PidParams()
        q0 = np.asarray(q0, float)
        self.gain_scale = inertia_diagonal(nominal, q0)
        self.matched = isinstance(self.params, MatchedPidParams)  # the fair PID
        gains = matched_gains(nominal, q0, self.params) if self.matched else plain_gains(nominal, q0, self.params)
        self._current = np.asarray(self.params.smc.current_ned_m_s, float) if self.matched else np.zeros(3)
        self.k_p, self.k_i, self.k_d, self.integral_limit = gains.k_p, gains.k_i, gains.k_d, gains.integral_limit
        self.integral_max = np.divide(self.integral_limit, self.k_i, out=np.full(12, np.inf), where=self.k_i > 0.0)
        self._gains = np.vstack((self.k_p, self.k_i, self.k_d, self.integral_max))  # rows of `_kernels.pid_law`
        self._nominal_data = nominal.create_data()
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

    def feedforward(self, reference: Reference, estimate: StateEstimate) -> np.ndarray | None:
        """The model feed-forward (12,) N, N m, or None: ĝ(q) (plain with `gravity_feedforward`); fair: the SMC's
        nominal terms on the reference, M̂ ζ̇_d + Ĉ ζ_d + D̂ ζ_d + ĝ (docs/control.md (4.2))."""
        if self.matched:
            v_d, a_d = reference_velocity(reference, estimate, *NO_LAMBDA)
            return law_terms(self.nominal, self._nominal_data, estimate.q, estimate.v, v_d, a_d, self._current)
        if self.params.gravity_feedforward:
            return static_load(self.nominal, self._nominal_data, estimate.q)
        return None

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput:
        """τ = K_p e + K_I ∫e + K_d ė (+ the feed-forward); ∫e frozen while `saturated`."""
        tau = np.empty(12)
        if not _kernels.pid_law(estimate.q, estimate.v, reference.q, reference.v, reference.a, self._gains,
                                self._step_s(estimate.t), not saturated, self.state.integral, tau):  # ∫e in place
            finite_state(estimate, reference)  # logs the non-finite input
            return self._last
        self.state.last_t = estimate.t
        ff = self.feedforward(reference, estimate)
        if ff is not None:
            tau += ff
        self._last = ControlOutput(tau[:6], tau[6:])
        return self._last

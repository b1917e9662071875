"""Sliding-mode dynamic controller over the vehicle + arm (MATH.md §6 C1-C5; the paper's eqs. 10-12).

τ_c = M̂ ζ̇_s + Ĉ ζ_s + D̂ ζ_s + ĝ + K_D s + K_s sat(s/Φ), s = ζ_s − ζ, with the nominal model of
`autopilot.dynamics.nominal` for the medium. Gains scale with the inertia: K_D = k_d G, G = diag(M̂(q0))
(tuning lesson 1). Modes: "full" (12 DOF, water) and "vehicle" (6 vehicle DOFs; the arm is held at the
reference's joint angles by a stiff PD on top of the nominal feed-forward — land/air with the arm locked).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from autopilot.control.base import (
    ControlOutput,
    Reference,
    StateEstimate,
    cross3,
    finite_state,
    quat_error,
    quat_to_matrix,
)
from autopilot.dynamics.nominal import NominalData, NominalModel, inertia_diagonal, law_terms

log = logging.getLogger(__name__)

SMC_MODES = ("full", "vehicle")


def _vec(value, n: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    return arr


@dataclass(frozen=True)
class SmcParams:
    """SMC parameters (MATH.md §6 C8 values by default; units per row: m, rad, joint rad)."""

    lambda_p: float | tuple[float, ...] = 4.0  # Λ_p (1/s), position error -> reference velocity
    lambda_o: float | tuple[float, ...] = 4.0  # Λ_o (1/s), attitude ε̃ -> reference angular rate
    lambda_q: float | tuple[float, ...] = 4.0  # Λ_q (1/s), joint error -> reference joint rate
    k_d: float = 5.0  # K_D = k_d G (1/s)
    # switching gain K_s (N, N m) >= the disturbance bound |Δ_i| (§6 C6); water: current drag ~22 N (lesson 3)
    k_s: tuple[float, ...] = (30.0, 30.0, 30.0, 2.0, 2.0, 2.0, 0.5, 1.0, 0.3, 0.03, 0.03, 0.01)
    phi: tuple[float, ...] | None = None  # boundary layer Φ (m/s, rad/s); None: Φ = dt K_s / (layer_ratio G)
    layer_ratio: float = 0.8  # dt·K_s/(Φ G) when Φ is derived: the thinnest layer the sample rate allows
    joint_hold_bandwidth_rad_s: float = 20.0  # "vehicle" mode: joint PD ω_n (K_P = G ω², K_D = 2 G ω)
    current_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)  # fluid velocity the model assumes
    dt_s: float = 0.008  # control period, for the dt·K_s/(Φ G) ≲ 1 check


AIR_K_S = (12.0, 12.0, 12.0, 1.0, 1.0, 1.0, 0.5, 1.0, 0.3, 0.03, 0.03, 0.01)  # 20 % weight mismatch ~9 N


def smc_params_for(medium: str, **overrides) -> SmcParams:
    """Default parameters for a medium: water as §6 C8; air with K_s from the weight-mismatch bound."""
    base = {"air": {"k_s": AIR_K_S}, "water": {}}[medium]
    return SmcParams(**{**base, **overrides})


@dataclass
class SmcTerms:
    """Last evaluation, for logging and tests: ζ_s, ζ̇_s, s and the nominal part of τ (all (12,))."""

    v_s: np.ndarray = field(default_factory=lambda: np.zeros(12))
    a_s: np.ndarray = field(default_factory=lambda: np.zeros(12))
    s: np.ndarray = field(default_factory=lambda: np.zeros(12))
    tau_model: np.ndarray = field(default_factory=lambda: np.zeros(12))


def reference_velocity(reference: Reference, estimate: StateEstimate, lambda_p: np.ndarray, lambda_o: np.ndarray,
                       lambda_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ζ_s, ζ̇_s) of MATH.md §6 C1, C2, C4 (analytic; uses the measured ζ only)."""
    q, v = estimate.q, estimate.v
    rot = quat_to_matrix(q[3:7])
    rot_d, pd_dot, pd_ddot = reference.world_translation()
    rot_err = rot.T @ rot_d  # R̃: desired expressed in the current body frame
    eta, eps = quat_error(q[3:7], reference.q[3:7])
    w_d, w_d_dot = reference.v[3:6], reference.a[3:6]
    nu1, nu2 = v[:3], v[3:6]
    p_err = reference.q[:3] - q[:3]
    w_d_b = rot_err @ w_d
    w_err = w_d_b - nu2  # ω̃
    v_s = np.empty(12)
    a_s = np.empty(12)
    v_s[:3] = rot.T @ (pd_dot + lambda_p * p_err)
    v_s[3:6] = w_d_b + lambda_o * eps
    v_s[6:] = reference.v[6:] + lambda_q * (reference.q[7:] - q[7:])
    a_s[:3] = -cross3(nu2, v_s[:3]) + rot.T @ (pd_ddot + lambda_p * (pd_dot - rot @ nu1))
    a_s[3:6] = cross3(w_err, w_d_b) + rot_err @ w_d_dot + lambda_o * 0.5 * (eta * w_err - cross3(eps, w_err))
    a_s[6:] = reference.a[6:] + lambda_q * (reference.v[6:] - v[6:])
    return v_s, a_s


class SmcController:
    """SMC on a nominal model; owns its NominalData (one controller per thread)."""

    def __init__(self, nominal: NominalModel, q0: np.ndarray, params: SmcParams | None = None, mode: str = "full"):
        if mode not in SMC_MODES:
            raise ValueError(f"mode must be one of {SMC_MODES}, got {mode!r}")
        self.nominal = nominal
        self.params = params or SmcParams()
        self.mode = mode
        self.data: NominalData = nominal.create_data()
        p = self.params
        self.gain_scale = inertia_diagonal(nominal, np.asarray(q0, float))  # G (kg, kg m^2)
        self.lambda_p, self.lambda_o, self.lambda_q = _vec(p.lambda_p, 3), _vec(p.lambda_o, 3), _vec(p.lambda_q, 6)
        self.k_d = p.k_d * self.gain_scale
        self.k_s = _vec(p.k_s, 12)
        self.phi = p.dt_s * self.k_s / (p.layer_ratio * self.gain_scale) if p.phi is None else _vec(p.phi, 12)
        self.current = np.asarray(p.current_ned_m_s, float)
        w = p.joint_hold_bandwidth_rad_s
        self.hold_kp = self.gain_scale[6:] * w * w
        self.hold_kd = self.gain_scale[6:] * 2.0 * w
        ratio = p.dt_s * self.k_s / (self.phi * self.gain_scale)
        rows = np.arange(6) if mode == "vehicle" else np.arange(12)
        if np.any(ratio[rows] > 1.5):
            log.warning("dt*K_s/(Phi*G) up to %.2f (> 1.5, rows %s): the boundary layer may chatter or diverge",
                        ratio[rows].max(), rows[ratio[rows] > 1.5].tolist())
        self.terms = SmcTerms()
        self._last = ControlOutput(np.zeros(6), np.zeros(6))

    def reset(self) -> None:
        self.terms = SmcTerms()
        self._last = ControlOutput(np.zeros(6), np.zeros(6))

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput:
        """τ_c (MATH.md §6 C5) split into the body wrench and the joint torques. `saturated` is not used (SMC)."""
        if not finite_state(estimate, reference):
            return self._last
        v_s, a_s = reference_velocity(reference, estimate, self.lambda_p, self.lambda_o, self.lambda_q)
        if self.mode == "vehicle":  # joints: follow the reference rates exactly in the feed-forward
            v_s[6:] = reference.v[6:]
            a_s[6:] = reference.a[6:]
        tau_model = law_terms(self.nominal, self.data, estimate.q, estimate.v, v_s, a_s, self.current)
        s = v_s - estimate.v
        tau = tau_model + self.k_d * s + self.k_s * np.clip(s / self.phi, -1.0, 1.0)
        if self.mode == "vehicle":
            q_err = reference.q[7:] - estimate.q[7:]
            tau[6:] = tau_model[6:] + self.hold_kp * q_err + self.hold_kd * (reference.v[6:] - estimate.v[6:])
        self.terms = SmcTerms(v_s, a_s, s, tau_model)
        self._last = ControlOutput(tau[:6].copy(), tau[6:].copy())
        return self._last

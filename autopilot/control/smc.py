"""Sliding-mode dynamic controller over the vehicle + arm (docs/control.md (2.1)-(2.5); the paper's eqs. 10-12).

τ_c = M̂ ζ̇_s + Ĉ ζ_s + D̂ ζ_s + ĝ + K_D s + K_s sat(s/Φ), s = ζ_s − ζ, with the nominal model of
`autopilot.dynamics.nominal` for the medium. Gains scale with the inertia: K_D = k_d G, G = diag(M̂(q0))
(tuning lesson 1); Φ is the thinnest layer the control period allows for the coupled inertia.
Modes: "full" (12 DOF, water) and "vehicle" (6 vehicle DOFs; the arm is held at the reference's joint
angles by a stiff PD on top of the nominal feed-forward — land/air with the arm locked).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from autopilot.control import _kernels
from autopilot.control.base import ControlOutput, Reference, finite_state
from autopilot.dynamics.nominal import NominalData, NominalModel, inertia_diagonal, law_terms, mass_and_bias
from autopilot.estimation.base import StateEstimate

log = logging.getLogger(__name__)

SMC_MODES = ("full", "vehicle")


# switching gain K_s (N, N m; rows 3 force, 3 moment, 6 joints) per medium
WATER_K_S = (30.0, 30.0, 30.0, 2.0, 2.0, 2.0, 0.5, 1.0, 0.3, 0.03, 0.03, 0.01)  # §6 C8; current drag ~22 N
AIR_K_S = (12.0, 12.0, 12.0, 1.0, 1.0, 1.0, 0.5, 1.0, 0.3, 0.03, 0.03, 0.01)  # 20 % weight mismatch ~9 N


def _vec(value, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


@dataclass(frozen=True)
class SmcParams:
    """SMC parameters. K_s and K_D as in docs/control.md §3 (joint K_s raised to the measured |Δ| bounds); Λ and Φ
    differ from that set-up: Λ = (4, 8, 8) 1/s and Φ derived from the sample rate (`boundary_layer`). Rows: 3 force,
    3 moment, 6 joints. `dt_s` (the control period, s) has no default: the boundary layer Φ is derived from it, so
    a wrong period would silently mis-tune the controller."""

    lambda_p: float | tuple[float, ...] = 4.0  # Λ_p (1/s), position error -> reference velocity
    lambda_o: float | tuple[float, ...] = 8.0  # Λ_o (1/s), attitude ε̃ -> reference angular rate
    lambda_q: float | tuple[float, ...] = 8.0  # Λ_q (1/s), joint error -> reference joint rate
    k_d: float = 5.0  # K_D = k_d G (1/s)
    # switching gain K_s (N, N m) >= the disturbance bound |Δ_i| (docs/control.md (2.6)); water: current drag ~22 N (§3
    # lesson 3)
    k_s: tuple[float, ...] = WATER_K_S
    phi: tuple[float, ...] | None = None  # boundary layer Φ (m/s, rad/s); None: derived, see `boundary_layer`
    # discrete loop gain of the boundary layer's fastest mode, dt·λ_max(M̂⁻¹(K_s/Φ + K_D)) (< 2 stable, ≤ 1 no
    # sign alternation): the coupled form of tuning lesson 1, dt·K_s/(Φ M_ii) ≲ 1
    layer_ratio: float = 1.0
    joint_hold_bandwidth_rad_s: float = 20.0  # "vehicle" mode: joint PD ω_n (K_P = G ω², K_D = 2 G ω)
    current_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)  # fluid velocity the model assumes
    dt_s: float = field(kw_only=True)  # control period (s), for the boundary layer


def smc_params_for(medium: str, *, dt_s: float, **overrides) -> SmcParams:
    """Default parameters for a medium at control period `dt_s` (s): water as docs/control.md §3; air with K_s from the
    weight-mismatch bound."""
    base = {"air": {"k_s": AIR_K_S}, "water": {}}[medium]
    return SmcParams(**{**base, **overrides}, dt_s=dt_s)


@dataclass
class SmcTerms:
    """Last evaluation, for logging and tests: ζ_s, ζ̇_s, s and the nominal part of τ (all (12,)); the controller
    rewrites them in place each step."""

    v_s: np.ndarray = field(default_factory=lambda: np.zeros(12))
    a_s: np.ndarray = field(default_factory=lambda: np.zeros(12))
    s: np.ndarray = field(default_factory=lambda: np.zeros(12))
    tau_model: np.ndarray = field(default_factory=lambda: np.zeros(12))


def reference_velocity(reference: Reference, estimate: StateEstimate, lambda_p: np.ndarray, lambda_o: np.ndarray,
                       lambda_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ζ_s, ζ̇_s) of docs/control.md (2.1), (2.2), (2.4) (analytic; uses the measured ζ only; `_kernels.
    reference_velocity`)."""
    v_s, a_s = np.empty(12), np.empty(12)
    _kernels.reference_velocity(estimate.q, estimate.v, reference.q, reference.v, reference.a,
                                np.concatenate((lambda_p, lambda_o, lambda_q)), v_s, a_s)
    return v_s, a_s


def _loop_gain(mass_inv: np.ndarray, stiffness: np.ndarray, dt: float) -> float:
    """dt·λ_max(M⁻¹ diag(stiffness)): per-step gain of the fastest mode of M ṡ = −diag(stiffness) s."""
    return float(dt * np.max(np.linalg.eigvals(mass_inv * stiffness[None, :]).real))


def boundary_layer(mass: np.ndarray, k_s: np.ndarray, k_lin: np.ndarray, rows: np.ndarray, dt: float,
                   ratio: float) -> np.ndarray:
    """Φ (12,) of the thinnest boundary layer the sample rate allows.

    Inside the layer the switching term is a stiffness K_s/Φ; with the arm the DOFs are strongly coupled
    (λ_max(M̂⁻¹ diag M̂) ≈ 3.6 for this vehicle), so a per-row rule dt·K_s/(Φ M_ii) = 0.8 makes a fast
    mode alternate in sign (chattering). Here K_s/Φ = α G_eff with the effective inertia each DOF sees
    when the others are free, G_eff = 1/diag(M̂⁻¹), and α set so that the whole linear loop
    M̂ ṡ = −(α G_eff + K_lin) s has dt·λ_max = `ratio`. `rows`: the DOFs with a switching term.
    """
    mass_inv = np.linalg.inv(mass)
    g_eff = np.zeros(12)
    g_eff[rows] = 1.0 / np.diag(mass_inv)[rows]
    lo, hi = 0.0, 4.0 * ratio / dt
    if _loop_gain(mass_inv, k_lin, dt) >= ratio:
        raise ValueError("K_D alone exceeds the boundary-layer loop gain; lower k_d or raise layer_ratio")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _loop_gain(mass_inv, mid * g_eff + k_lin, dt) < ratio else (lo, mid)
    phi = np.full(12, np.inf)
    phi[rows] = k_s[rows] / (lo * g_eff[rows])
    return phi


class SmcController:
    """SMC on a nominal model; owns its NominalData (one controller per thread)."""

    def __init__(self, nominal: NominalModel, q0: np.ndarray, params: SmcParams, mode: str = "full"):
        if mode not in SMC_MODES:
            raise ValueError(f"mode must be one of {SMC_MODES}, got {mode!r}")
        self.nominal = nominal
        self.params = params
        self.mode = mode
        self.data: NominalData = nominal.create_data()
        p = self.params
        self.gain_scale = inertia_diagonal(nominal, np.asarray(q0, float))  # G (kg, kg m^2)
        self.lambda_p, self.lambda_o, self.lambda_q = _vec(p.lambda_p, 3), _vec(p.lambda_o, 3), _vec(p.lambda_q, 6)
        self.k_d = p.k_d * self.gain_scale
        self.k_s = _vec(p.k_s, 12)
        self.current = np.asarray(p.current_ned_m_s, float)
        w = p.joint_hold_bandwidth_rad_s
        self.hold_kp = self.gain_scale[6:] * w * w
        self.hold_kd = self.gain_scale[6:] * 2.0 * w
        rows = np.arange(6) if mode == "vehicle" else np.arange(12)
        k_lin = self.k_d.copy()
        if mode == "vehicle":
            k_lin[6:] = self.hold_kd
        mass, _ = mass_and_bias(nominal, self.data, np.asarray(q0, float), np.zeros(12), np.zeros(3))
        if p.phi is None:
            self.phi = boundary_layer(mass, self.k_s, k_lin, rows, p.dt_s, p.layer_ratio)
        else:
            self.phi = _vec(p.phi, 12)
            if mode == "vehicle":
                self.phi[6:] = np.inf
        stiffness = k_lin + self.k_s / self.phi
        self.loop_gain = _loop_gain(np.linalg.inv(mass), stiffness, p.dt_s)
        if self.loop_gain > 1.5:
            log.warning("boundary-layer loop gain dt*lambda_max(M^-1 (K_s/Phi + K_D)) = %.2f (> 1.5): expect "
                        "chattering or divergence at dt = %.4f s", self.loop_gain, p.dt_s)
        hold = np.concatenate((self.hold_kp, self.hold_kd))
        # Λ, K_D, K_s, Φ and the joint hold's K_P | K_D, rows of `_kernels.smc_surface`
        self._gains = np.vstack((np.concatenate((self.lambda_p, self.lambda_o, self.lambda_q)), self.k_d, self.k_s,
                                 self.phi, hold))
        self._surface = np.zeros((4, 12))  # ζ_s, ζ̇_s, s, K_D s + K_s sat(s/Φ)
        self.reset()

    def reset(self) -> None:
        self._surface[:] = 0.0
        self.terms = SmcTerms(*self._surface[:3], np.zeros(12))
        self._last = ControlOutput(np.zeros(6), np.zeros(6))

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput:
        """τ_c (docs/control.md (2.5)) split into the body wrench and the joint torques. `saturated` is not used
        (SMC)."""
        surface = self._surface
        # vehicle mode: the joints follow the reference rates exactly in the feed-forward, a stiff PD holds them
        if not _kernels.smc_surface(estimate.q, estimate.v, reference.q, reference.v, reference.a, self._gains,
                                    self.mode == "vehicle", surface):
            finite_state(estimate, reference)  # logs the non-finite input
            return self._last
        tau_model = law_terms(self.nominal, self.data, estimate.q, estimate.v, surface[0], surface[1], self.current)
        self.terms.tau_model = tau_model
        tau = tau_model + surface[3]
        self._last = ControlOutput(tau[:6], tau[6:])
        return self._last

"""Drive (land) mode fair PID (`pid` on land; docs/control.md (5.5)-(5.7)): the land SMC's nominal model terms on the
reference, its linear loop inside the boundary layer, its own cross-track fold, an integral a decade below.

Errors (docs/control.md (5.1)) e = [e_x, e_h], e_h = e_ψ + c e_y with c = v_ref k_y / k_ψ: the Kanayama law (5.2)
linearised, r_s = r_ref + k_ψ (e_ψ + (v_ref k_y / k_ψ) e_y), so the PID steers to the heading the SMC steers to
(a speed-scheduled look-ahead of 1/c; no cross-track steering at rest, where a skid-steer cannot correct it).
ė = [v_d − v, r_ref − r + c ė_y + ċ e_y], ė_y = v_ref sin e_ψ − r e_x, with ζ_d = [v_d, r_ref] = `kanayama_velocity`
at zero gains (the reference velocity along the current heading).

    α   = ζ̇_d + G⁻¹ (K_p e + K_I ∫e + K_d ė)                              (desired [v̇, ṙ], G = [m̂, Î_z])
    τ   = [m̂ α_v − m̂ r v_y,  Î_z α_r + M̂_scrub(r_ref)]                    (the planar wrench)

the SMC's (5.3) with ζ_s replaced by ζ_d (no Λ, no switching term); the rolling resistance is fed forward by the shared
`land.WheelRealisation` for both laws. Gains (`matched_land_gains`): per channel [forward, heading] the SMC's loop
inside its layer, K = (k_D G + k_s/Φ)/G, Λ = [k_x, k_ψ]: K_p = G K Λ, K_d = G (Λ + K) (same ω_n and ζ);
K_I = r ω_dom K_p with ω_dom the channel's slowest pole; |K_I ∫e| ≤ k_s, ∫e frozen while the allocator or the
wheels saturate, restarted at zero on `reset` (domain entry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.control.base import ControlOutput, Reference, finite_state
from autopilot.control.land import elapsed_s, kanayama_velocity, planar_errors
from autopilot.control.land_smc import LandSmcController, LandSmcParams
from autopilot.control.pid import slowest_pole
from autopilot.dynamics.nominal import NominalModel
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.description import DrivesDescription


@dataclass(frozen=True)
class FairLandPidParams:
    """The land SMC matched (its gains, control period, tyre model and arm hold) and the integral corner ratio."""

    smc: LandSmcParams = field(default_factory=LandSmcParams)
    integral_ratio: float = 0.1  # ω_I / ω_dom: K_I = ratio ω_dom K_p, a decade below the channel's slowest pole


@dataclass(frozen=True)
class LandPidGains:
    """Per channel [forward, heading] (2,): K_p (N/m, N m/rad), K_I (K_p per s), K_d (N s/m, N m s/rad), the limit
    of |K_I ∫e| (N, N m)."""

    k_p: np.ndarray
    k_i: np.ndarray
    k_d: np.ndarray
    integral_limit: np.ndarray


def matched_land_gains(smc: LandSmcController, integral_ratio: float) -> LandPidGains:
    """docs/control.md (5.6), (5.7) from a `LandSmcController` (the one definition of k_x, k_ψ, k_D, k_s and Φ):
    inside the layer s_i = ė_i + Λ_i e_i and the SMC's feedback is K_i s_i, K_i = k_D G_i + k_s,i/Φ_i, so
    K_p = K Λ, K_d = G Λ + K; K_I = r ω_dom K_p; |K_I ∫e| ≤ k_s."""
    lam = np.array([smc.params.k_x, smc.params.k_psi])
    stiffness = smc.k_d + smc.k_s / smc.phi
    k_p, k_d = stiffness * lam, smc.inertia * lam + stiffness
    omega_dom = slowest_pole(smc.inertia, k_p, k_d)
    return LandPidGains(k_p, integral_ratio * omega_dom * k_p, k_d, smc.k_s.copy())


class FairLandPidController:
    """Planar fair PID (forward force, yaw moment) with the land SMC's realisation, arm hold and anti-windup."""

    def __init__(self, nominal: NominalModel, drives: DrivesDescription, q0: np.ndarray,
                 params: FairLandPidParams | None = None):
        self.params = p = params or FairLandPidParams()
        smc = LandSmcController(nominal, drives, q0, p.smc)  # the matched law: its gains, wheels and arm hold
        self.gains = matched_land_gains(smc, p.integral_ratio)
        self.inertia, self.wheels, self.arm = smc.inertia, smc.wheels, smc.arm
        g = self.gains
        self.integral_max = np.divide(g.integral_limit, g.k_i, out=np.full(2, np.inf), where=g.k_i > 0.0)  # m s, rad s
        self._fold = p.smc.k_y / p.smc.k_psi  # c / v_ref (s/m²)
        self._floats = (self.inertia.tolist(), g.k_p.tolist(), g.k_i.tolist(), g.k_d.tolist(),
                        self.integral_max.tolist())  # the same as Python floats, for `compute`
        self.integral = np.zeros(2)
        self._last_t: float | None = None
        self._last = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6))

    def reset(self) -> None:
        self.wheels.reset()
        self.integral = np.zeros(2)
        self._last_t = None
        self._last = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6))

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput:
        """Wheel speeds, the planar wrench [F_x, 0, 0, 0, 0, M_z] and the arm hold; ∫e frozen while `saturated` or
        the wheels saturate."""
        if not finite_state(estimate, reference):
            return self._last
        e = planar_errors(reference, estimate)
        rates, accel = kanayama_velocity(e, 0.0, 0.0, 0.0)  # ζ_d, ζ̇_d
        (v_d, r_d), (a_v, a_r) = rates.tolist(), accel.tolist()
        fold, fold_dot = self._fold * e.v_ref, self._fold * e.a_ref
        de_y = e.v_ref * math.sin(e.e_psi) - e.r * e.e_x
        err = (e.e_x, e.e_psi + fold * e.e_y)
        err_dot = (v_d - e.v, r_d - e.r + fold * de_y + fold_dot * e.e_y)
        dt = elapsed_s(self._last_t, estimate.t, self.params.smc.dt_s)
        self._last_t = estimate.t
        (m, i_z), k_p, k_i, k_d, i_max = self._floats
        integral = self.integral.tolist()
        if not (saturated or self.wheels.saturated):
            integral = [min(max(integral[i] + err[i] * dt, -i_max[i]), i_max[i]) for i in range(2)]
            self.integral = np.array(integral)
        fb = [k_p[i] * err[i] + k_i[i] * integral[i] + k_d[i] * err_dot[i] for i in range(2)]
        alpha_v, alpha_r = a_v + fb[0] / m, a_r + fb[1] / i_z
        planar = np.array([m * alpha_v - m * e.r * e.v_lat, i_z * alpha_r + self.wheels.scrub_moment(r_d)])
        speeds = self.wheels.wheel_speeds(np.array([alpha_v, alpha_r]), planar, np.array([e.v, e.r]), dt)
        wrench = np.zeros(6)
        wrench[0], wrench[5] = planar
        self._last = ControlOutput(wrench, self.arm.torque(reference, estimate), speeds)
        return self._last

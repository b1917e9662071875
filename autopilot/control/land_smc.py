"""Drive (land) mode sliding-mode controller on the planar skid-steer dynamics (docs/control.md §5, §2).

Planar model (docs/drives.md (4.4)): M_p = diag(m, m, I_z) from the nominal inertia diagonal, m(v̇ − r v_y) = Σ F_xi,
I_z ṙ = Σ (x_i F_yi − y_i F_xi). The vehicle is nonholonomic (no lateral actuation), so the sliding surface lives
on the two actuated channels, forward speed and yaw rate, with the *Kanayama tracking law as the virtual reference
velocity* ζ_s = [v_s, r_s] (`land.kanayama_velocity`, Kanayama et al. 1990): the kinematic-to-dynamic backstepping
of Fierro & Lewis (J. Robotic Systems 14(3), 1997), made a sliding-mode law in the form of the paper's eq. 12 as in
Yang & Kim (IEEE T-RA 15(3), 1999):

    s = ζ_s − ζ = [v_s − v, r_s − r]
    F_x = m̂ (v̇_s − r v_y)        + k_D m̂ s_v  + k_s,v sat(s_v / Φ_v)
    M_z = Î_z ṙ_s + M̂_scrub(r_s) + k_D Î_z s_r + k_s,r sat(s_r / Φ_r)

M̂_scrub is the nominal lateral tyre friction's resistance to a turn at the reference rate (the D̂ ζ_s term of
docs/control.md (2.5)). With V = ½ sᵀ M_p s the reaching argument of docs/control.md (2.6) holds channel-wise for |Δ_i|
< k_s,i; on s = 0 the errors follow the Kanayama closed loop, which is asymptotically stable for v_ref > 0 with Lyapunov
function ½(e_x² + e_y²) + (1 − cos e_ψ)/k_y (Kanayama et al. 1990). Φ from a fixed layer rate: k_s/(G Φ) = `layer_rate`
(docs/control.md §3 tuning lesson 1, scaled with the inertia). The wheels are speed-controlled: `land.WheelRealisation`
turns the desired acceleration M̂_p⁻¹ [F_x, M_z − M̂_scrub] and the wrench into wheel speed set-points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.control.base import ControlOutput, Reference, finite_state
from autopilot.control.land import (
    ArmHold,
    TyreParams,
    WheelRealisation,
    elapsed_s,
    kanayama_velocity,
    planar_errors,
)
from autopilot.dynamics.nominal import NominalModel, inertia_diagonal
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.description import DrivesDescription
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S


@dataclass(frozen=True)
class LandSmcParams:
    """Virtual reference (Kanayama) gains, SMC gains per channel [forward, yaw] and the realisation's tyre model."""

    k_x: float = 4.0  # 1/s: along-track error -> v_s (Λ_p of the 12-DOF law)
    k_y: float = 32.0  # 1/m^2: cross-track error -> r_s (times v_ref); with k_psi: λ = −2, −4 1/s at 0.5 m/s
    k_psi: float = 6.0  # 1/s: heading error -> r_s
    k_d: float = 10.0  # K_D = k_d G (1/s)
    k_s: tuple[float, float] = (1.5, 0.3)  # switching gains (N, N m) >= |Δ|: rolling resistance ~0.9 N, 20 % mass
    layer_rate: float = 10.0  # k_s/(G Φ) (1/s): stiffness inside the boundary layer; dt(k_d + rate) = 0.16
    joint_hold_bandwidth_rad_s: float = 20.0
    dt_s: float = DEFAULT_CONTROL_PERIOD_S  # nominal control period (s): elapsed-time fallback, wheel lead
    tyre: TyreParams = field(default_factory=TyreParams)


class LandSmcController:
    """Planar SMC (forward + yaw channels) with skid-steer wheel speed outputs; arm held at the reference."""

    def __init__(self, nominal: NominalModel, drives: DrivesDescription, q0: np.ndarray,
                 params: LandSmcParams | None = None):
        self.params = p = params or LandSmcParams()
        gains = inertia_diagonal(nominal, np.asarray(q0, float))
        self.inertia = gains[[0, 5]]  # m̂, Î_z (kg, kg m^2)
        self.k_d = p.k_d * self.inertia
        self.k_s = np.asarray(p.k_s, float)
        self.phi = self.k_s / (self.inertia * p.layer_rate)  # m/s, rad/s
        (self._m, self._i_z), self._k_d, self._k_s, self._phi = (  # the same as Python floats, for `compute`
            self.inertia.tolist(), self.k_d.tolist(), self.k_s.tolist(), self.phi.tolist())
        gravity = float(np.linalg.norm(nominal.pin_model.gravity.linear))
        self.wheels = WheelRealisation(drives, float(self.inertia[0]), gravity, p.dt_s, p.tyre)
        self.arm = ArmHold(nominal, gains, p.joint_hold_bandwidth_rad_s)
        self.s = np.zeros(2)
        self._last_t: float | None = None
        self._last = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6))

    def reset(self) -> None:
        self.wheels.reset()
        self.s = np.zeros(2)
        self._last_t = None
        self._last = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6))

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput:
        """Wheel speeds and the planar wrench [F_x, 0, 0, 0, 0, M_z]; `saturated` is not used (SMC)."""
        if not finite_state(estimate, reference):
            return self._last
        p = self.params
        e = planar_errors(reference, estimate)
        rates, accel = kanayama_velocity(e, p.k_x, p.k_y, p.k_psi)
        measured = np.array([e.v, e.r])
        self.s = rates - measured
        # desired [v̇, ṙ] (ζ̇_s + M̂_p⁻¹(K_D s + K_s sat(s/Φ))), then the wrench: Coriolis and scrub terms added
        (s_v, s_r), (a_v, a_r) = self.s.tolist(), accel.tolist()
        alpha_v = a_v + (self._k_d[0] * s_v + self._k_s[0] * min(max(s_v / self._phi[0], -1.0), 1.0)) / self._m
        alpha_r = a_r + (self._k_d[1] * s_r + self._k_s[1] * min(max(s_r / self._phi[1], -1.0), 1.0)) / self._i_z
        alpha = np.array([alpha_v, alpha_r])
        planar = np.array([self._m * alpha_v - self._m * e.r * e.v_lat,
                           self._i_z * alpha_r + self.wheels.scrub_moment(float(rates[1]))])
        dt = elapsed_s(self._last_t, estimate.t, p.dt_s)
        self._last_t = estimate.t
        speeds = self.wheels.wheel_speeds(alpha, planar, measured, dt)
        wrench = np.zeros(6)
        wrench[0], wrench[5] = planar
        self._last = ControlOutput(wrench, self.arm.torque(reference, estimate), speeds)
        return self._last

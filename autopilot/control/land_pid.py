"""Drive (land) mode `pid-plain`: the paper's PID on the planar body-frame errors (docs/control.md (5.4), its eq. 21;
§4). The fair land PID (`pid`) is `land_pid_fair.FairLandPidController`.

e = [e_x, e_h] with e_x the along-track error in the current body frame and e_h = e_ψ + k_lat e_y the heading
error plus the body-frame cross-track error (the skid-steer cannot push sideways, so the lateral row of eq. 21 is
folded into the yaw row, a look-ahead of 1/k_lat metres); ė from the body-frame velocity errors
ė_x = v_ref,x − v, ė_y = v_ref,y − v_y, ė_ψ = r_ref − r (the reference velocity in the current body frame, as
`pid.pid_error`). τ = [F_x, M_z] = K_p e + K_I ∫e + K_d ė with the inertia-scaled gains of `pid.PidController`
(K_p = G ω², K_d = 2 ζ ω G, K_I = k_i ω K_p, G = [m̂, Î_z]); no model feed-forward (the paper's plain PID).
Anti-windup: |K_I ∫e| ≤ the nominal rolling resistance f_r m̂ g (its yaw moment) + a margin, and the integral is
frozen while the wheels or the allocator saturate. The wrench goes to the wheels through the same
`land.WheelRealisation` as the SMC's (α = M̂_p⁻¹ τ), so the two laws differ only in the control law.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.control import _kernels
from autopilot.control.base import ControlOutput, Reference, finite_state
from autopilot.control.land import ArmHold, TyreParams, WheelRealisation, elapsed_s, planar_errors
from autopilot.dynamics.nominal import NominalModel, inertia_diagonal
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.description import DrivesDescription
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S


@dataclass(frozen=True)
class LandPidParams:
    """Bandwidths matched to the land SMC's k_x, k_ψ (forward 4, heading 8 1/s); rows [forward, yaw]."""

    bandwidth_rad_s: tuple[float, float] = (4.0, 8.0)
    damping_ratio: float = 1.0
    integral_ratio: float = 0.2  # k_i
    k_lat: float = 2.0  # 1/m: cross-track error into the heading error
    integral_margin: tuple[float, float] = (1.0, 0.2)  # N, N m on top of the rolling resistance load
    joint_hold_bandwidth_rad_s: float = 20.0
    dt_s: float = DEFAULT_CONTROL_PERIOD_S  # nominal control period (s): elapsed-time fallback, wheel lead
    tyre: TyreParams = field(default_factory=TyreParams)


class LandPidController:
    """Planar PID (forward force, yaw moment) with anti-windup and skid-steer wheel speed outputs."""

    def __init__(self, nominal: NominalModel, drives: DrivesDescription, q0: np.ndarray,
                 params: LandPidParams | None = None):
        self.params = p = params or LandPidParams()
        gains = inertia_diagonal(nominal, np.asarray(q0, float))
        self.inertia = gains[[0, 5]]
        w = np.asarray(p.bandwidth_rad_s, float)
        self.k_p = self.inertia * w * w
        self.k_d = self.inertia * 2.0 * p.damping_ratio * w
        self.k_i = p.integral_ratio * w * self.k_p
        gravity = float(np.linalg.norm(nominal.pin_model.gravity.linear))
        self.wheels = WheelRealisation(drives, float(self.inertia[0]), gravity, p.dt_s, p.tyre)
        rolling = drives.rolling_resistance * self.inertia[0] * gravity
        load = np.array([rolling, rolling * float(np.max(np.abs(drives.unit_positions_m()[:, 1])))])
        self.integral_max = (load + np.asarray(p.integral_margin, float)) / self.k_i
        self._gains = (self.k_p.tolist(), self.k_i.tolist(), self.k_d.tolist(), self.integral_max.tolist())  # floats
        self._inertia = self.inertia.tolist()
        self.arm = ArmHold(nominal, gains, p.joint_hold_bandwidth_rad_s)
        self.integral = np.zeros(2)
        self._last_t: float | None = None
        self._last = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6))

    def reset(self) -> None:
        self.wheels.reset()
        self.integral = np.zeros(2)
        self._last_t = None
        self._last = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6))

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput:
        """τ = K_p e + K_I ∫e + K_d ė -> wheel speeds; ∫e frozen while `saturated` or the wheels saturate."""
        if not finite_state(estimate, reference):
            return self._last
        p = self.params
        e = planar_errors(reference, estimate)
        v_ref_body = np.empty(3)
        _kernels.body_reference_velocity(estimate.q, reference.q, reference.v, v_ref_body)
        v_ref_x, v_ref_y, _ = v_ref_body.tolist()
        v_x, v_y = estimate.v[:2].tolist()
        err = (e.e_x, e.e_psi + p.k_lat * e.e_y)
        err_dot = (v_ref_x - v_x, e.r_ref - e.r + p.k_lat * (v_ref_y - v_y))
        dt = elapsed_s(self._last_t, estimate.t, p.dt_s)
        self._last_t = estimate.t
        k_p, k_i, k_d, i_max = self._gains
        integral = self.integral.tolist()
        if not (saturated or self.wheels.saturated):
            integral = [min(max(integral[i] + err[i] * dt, -i_max[i]), i_max[i]) for i in range(2)]
            self.integral = np.array(integral)
        planar = [k_p[i] * err[i] + k_i[i] * integral[i] + k_d[i] * err_dot[i] for i in range(2)]
        speeds = self.wheels.wheel_speeds(np.array([planar[0] / self._inertia[0], planar[1] / self._inertia[1]]),
                                          np.array(planar), np.array([e.v, e.r]), dt)
        wrench = np.zeros(6)
        wrench[0], wrench[5] = planar
        self._last = ControlOutput(wrench, self.arm.torque(reference, estimate), speeds)
        return self._last

"""Drive (land) mode: x, y, ψ tracking with skid-steer wheel speed set-points (MATH.md §4.3).

The wheels are speed-controlled (the plant's wheel channel is a forward rolling speed set-point
u·wheel_max_speed, positive = rolling towards body +x), so the land controller works at the velocity
level: a Kanayama-type tracking law (Kanayama et al. 1990) turns the planar pose error into a body
forward speed v and yaw rate r, and rigid planar kinematics give each wheel's rolling speed
v_i = v − χ r y_i (χ ≥ 1: effective track widening of a skid-steer turn). z, roll and pitch are held by
the ground; the arm is locked at the reference's joint angles by a joint PD with the nominal gravity
feed-forward. The reported planar wrench is the effort the commanded velocity change asks of the planar
model M_p = diag(m, m, I_z) (for logging and allocation checks; the wheels take the speeds).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.control.base import ControlOutput, Reference, StateEstimate, finite_state, quat_to_matrix
from autopilot.dynamics.nominal import NominalModel, inertia_diagonal, law_terms
from autopilot.vehicle.description import DrivesDescription


def yaw_of(rotation: np.ndarray) -> float:
    """Heading ψ (rad) of a body->NED rotation: angle of the body x axis projected on the horizontal."""
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def wrap_angle(angle: float) -> float:
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


@dataclass(frozen=True)
class LandParams:
    """Tracking gains (Kanayama form) and skid-steer constants."""

    k_x: float = 2.0  # 1/s: along-track error -> forward speed
    k_y: float = 16.0  # 1/m^2: cross-track error -> yaw rate (times the reference speed)
    k_psi: float = 3.0  # 1/s: heading error -> yaw rate
    track_slip_factor: float = 1.0  # χ
    speed_response_rad_s: float = 10.0  # assumed wheel speed-loop bandwidth, for the reported planar wrench
    joint_hold_bandwidth_rad_s: float = 20.0


class LandController:
    """Skid-steer tracking of (x, y, ψ); outputs per-unit forward wheel speeds (rad/s)."""

    def __init__(self, nominal: NominalModel, drives: DrivesDescription, q0: np.ndarray,
                 params: LandParams | None = None):
        self.nominal = nominal
        self.params = params or LandParams()
        self.wheel_y_m = drives.unit_positions_m()[:, 1]
        self.wheel_radius_m = drives.wheel_radius_m
        self.wheel_max_speed_rad_s = drives.wheel_max_speed_rad_s
        gains = inertia_diagonal(nominal, np.asarray(q0, float))
        self.planar_inertia = gains[[0, 1, 5]]  # m, m, I_z (kg, kg m^2)
        w = self.params.joint_hold_bandwidth_rad_s
        self.hold_kp, self.hold_kd = gains[6:] * w * w, gains[6:] * 2.0 * w
        self._nominal_data = nominal.create_data()
        self._last = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6))

    def reset(self) -> None:
        self._last = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6))

    def body_rates(self, reference: Reference, estimate: StateEstimate) -> tuple[float, float]:
        """Commanded forward speed v (m/s) and yaw rate r (rad/s) from the planar tracking law."""
        p = self.params
        rot = quat_to_matrix(estimate.q[3:7])
        rot_d, pd_dot, _ = reference.world_translation()
        psi, psi_d = yaw_of(rot), yaw_of(rot_d)
        c, s = np.cos(psi), np.sin(psi)
        dx, dy = reference.q[0] - estimate.q[0], reference.q[1] - estimate.q[1]
        e_x, e_y = c * dx + s * dy, -s * dx + c * dy
        e_psi = wrap_angle(psi_d - psi)
        v_ref = float(np.cos(psi_d) * pd_dot[0] + np.sin(psi_d) * pd_dot[1])  # along the desired heading
        r_ref = float((rot_d @ reference.v[3:6])[2])  # yaw rate about world down
        v = v_ref * np.cos(e_psi) + p.k_x * e_x
        r = r_ref + v_ref * p.k_y * e_y + p.k_psi * np.sin(e_psi)
        return float(v), float(r)

    def wheel_speeds(self, v: float, r: float) -> np.ndarray:
        """Forward rolling speeds (rad/s) of the six units, clamped to ±wheel_max_speed, scaled together."""
        rolling = (v - self.params.track_slip_factor * r * self.wheel_y_m) / self.wheel_radius_m
        peak = np.max(np.abs(rolling))
        if peak > self.wheel_max_speed_rad_s:
            rolling *= self.wheel_max_speed_rad_s / peak  # keep the turn radius, lower the speed
        return rolling

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput:
        if not finite_state(estimate, reference):
            return self._last
        v, r = self.body_rates(reference, estimate)
        wheels = self.wheel_speeds(v, r)
        k = self.params.speed_response_rad_s
        wrench = np.zeros(6)
        wrench[0] = self.planar_inertia[0] * k * (v - estimate.v[0])
        wrench[5] = self.planar_inertia[2] * k * (r - estimate.v[5])
        zero = np.zeros(12)
        hold = law_terms(self.nominal, self._nominal_data, estimate.q, zero, zero, zero, np.zeros(3))[6:]
        hold += self.hold_kp * (reference.q[7:] - estimate.q[7:]) + self.hold_kd * (reference.v[6:] - estimate.v[6:])
        self._last = ControlOutput(wrench, hold, wheels)
        return self._last

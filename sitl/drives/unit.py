"""The six bevel-variant drive units: role from bevel and medium, motor setpoints, medium-scaled thrust.

Role of a unit (`DriveRole`, the dialect's AVVMS_DRIVE_ROLE): TRANSITION while its servo is still turning
towards the command (motor stopped), THRUSTER when more than half submerged, WHEEL when its axle is
lateral (β within WHEEL_TOLERANCE_RAD of π), ROTOR otherwise. Thrust and drag torque blend the air
rotor (T = k_f ω|ω|, Q = κ T) and the water propeller (T = k_w ω|ω|) by the unit's submerged fraction
(docs/drives.md §3), and the attainable speed blends between the two maxima (the load of the water
limits the motor). The wrench of unit i on the body is [a_i T_i ; r_i x a_i T_i + s_i Q_i a_i]
(docs/drives.md §1) plus the RotorS rotor drag -|ω| k_rd v_⊥ in air.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.description import DrivesDescription
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.hydrodynamics import cross
from sitl.drives.motor import MotorLag
from sitl.drives.servo import BevelServo

TRANSITION_TOLERANCE_RAD = np.deg2rad(2.0)  # servo error above which the unit is "in transition"
WHEEL_TOLERANCE_RAD = np.deg2rad(10.0)
THRUSTER_FRACTION = 0.5
MOTOR_EFFICIENCY = 0.7  # shaft power / electrical power, for the battery estimate [assume]


@dataclass(frozen=True)
class UnitLoads:
    thrust_n: np.ndarray  # (6,) along each unit axis
    wrench_body: np.ndarray  # (6,) total [force; moment] on the body (FRD, about the base origin)
    shaft_power_w: np.ndarray  # (6,) |Q w| of propellers/rotors


@dataclass(frozen=True)
class DriveUnits:
    """Constants of the six units, built from the drives description; the state lives in PlantData."""

    drives: DrivesDescription
    positions_m: np.ndarray  # (6, 3) FRD unit centres
    spin: np.ndarray  # (6,)
    bevel_azimuth_rad: np.ndarray  # (6,)
    servo: BevelServo
    motor: MotorLag

    @classmethod
    def from_description(cls, drives: DrivesDescription) -> DriveUnits:
        return cls(drives, drives.unit_positions_m(), np.array([u.spin for u in drives.units], dtype=float),
                   np.array([u.bevel_azimuth_rad for u in drives.units]), BevelServo(drives.servo_rate_rad_s),
                   MotorLag(drives.motor_time_constant_s))

    def axes_frd(self, beta_rad: np.ndarray) -> np.ndarray:
        """(6, 3) unit thrust axes (FRD): geometry.bevel_axis_frd vectorised (docs/drives.md §1)."""
        g = self.drives.bevel_inclination_rad
        cg, sg = np.cos(g), np.sin(g)
        cb, sb = np.cos(beta_rad), np.sin(beta_rad)
        lx, ly, lz = (1.0 - cb) * cg * sg, -sb * sg, cb + (1.0 - cb) * cg * cg
        ca, sa = np.cos(self.bevel_azimuth_rad), np.sin(self.bevel_azimuth_rad)
        out = np.empty((len(beta_rad), 3))
        out[:, 0], out[:, 1], out[:, 2] = ca * lx - sa * ly, sa * lx + ca * ly, -lz
        return out

    def roles(self, beta_rad: np.ndarray, beta_cmd_rad: np.ndarray, submerged: np.ndarray) -> np.ndarray:
        """(6,) role per unit (`DriveRole` values as int64)."""
        moving = np.abs(wrap_angle(beta_cmd_rad - beta_rad)) > TRANSITION_TOLERANCE_RAD
        wheel = np.abs(wrap_angle(beta_rad - np.pi)) < WHEEL_TOLERANCE_RAD
        role = np.where(submerged > THRUSTER_FRACTION, DriveRole.THRUSTER,
                        np.where(wheel, DriveRole.WHEEL, DriveRole.ROTOR))
        return np.where(moving, DriveRole.TRANSITION, role).astype(np.int64)

    def speed_setpoints(self, motor_cmd: np.ndarray, roles: np.ndarray) -> np.ndarray:
        """(6,) motor speed setpoints (rad/s) from the normalized command, by role."""
        d = self.drives
        rotor = np.clip(motor_cmd, 0.0, 1.0) * d.rotor_max_speed_rad_s
        thruster = motor_cmd * d.water_max_speed_rad_s
        wheel = motor_cmd * d.wheel_max_speed_rad_s
        return np.where(roles == DriveRole.ROTOR, rotor, np.where(roles == DriveRole.THRUSTER, thruster,
                                                             np.where(roles == DriveRole.WHEEL, wheel, 0.0)))

    def speed_limits(self, roles: np.ndarray, submerged: np.ndarray) -> np.ndarray:
        """(6,) attainable motor speed (rad/s): the wheel limit in wheel role, else air/water blended."""
        d = self.drives
        prop = (1.0 - submerged) * d.rotor_max_speed_rad_s + submerged * d.water_max_speed_rad_s
        return np.where(roles == DriveRole.WHEEL, d.wheel_max_speed_rad_s, prop)

    def loads(self, axes: np.ndarray, speed: np.ndarray, roles: np.ndarray, submerged: np.ndarray,
              twist_body: np.ndarray, air_velocity_body: np.ndarray) -> UnitLoads:
        """Propeller/rotor thrust, drag torque and rotor drag of all units on the body.

        `axes` = unit axes (6, 3) FRD (`axes_frd`), `twist_body` = base [v; w] (FRD), `air_velocity_body` = wind
        in FRD (m/s). Wheel-role units make no
        thrust (their motor turns the wheel; see contact.py for the tyre forces).
        """
        d = self.drives
        dry = 1.0 - submerged
        w2 = np.where(roles == DriveRole.WHEEL, 0.0, speed * np.abs(speed))
        thrust = (dry * d.rotor_thrust_coefficient + submerged * d.water_thrust_coefficient) * w2
        torque = (dry * d.rotor_thrust_coefficient * d.rotor_moment_constant_m
                  + submerged * d.water_thrust_coefficient * d.water_moment_constant_m) * w2
        force = axes * thrust[:, None]
        # RotorS rotor drag on the airspeed perpendicular to the axis (docs/drives.md §3)
        drag = np.where(roles == DriveRole.WHEEL, 0.0, d.rotor_drag_coefficient * dry * np.abs(speed))
        if np.count_nonzero(drag):
            v_hub = twist_body[:3] + cross(twist_body[3:], self.positions_m) - air_velocity_body
            force = force - drag[:, None] * (v_hub - (v_hub * axes).sum(axis=1)[:, None] * axes)
        moment = cross(self.positions_m, force) + (self.spin * torque)[:, None] * axes
        wrench = np.concatenate([force.sum(axis=0), moment.sum(axis=0)])
        return UnitLoads(thrust, wrench, np.abs(torque * speed))

    def targets(self, beta_rad: np.ndarray, beta_cmd_rad: np.ndarray, motor_cmd: np.ndarray,
                submerged: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(role, motor speed setpoint, motor speed limit) per unit for the current bevels and medium."""
        roles = self.roles(beta_rad, beta_cmd_rad, submerged)
        return roles, self.speed_setpoints(motor_cmd, roles), self.speed_limits(roles, submerged)

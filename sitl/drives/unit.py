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

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.description import DrivesDescription
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.hydrodynamics import skew
from sitl.drives.motor import MotorLag
from sitl.drives.servo import BevelServo

TRANSITION_TOLERANCE_RAD = np.deg2rad(2.0)  # servo error above which the unit is "in transition"
WHEEL_TOLERANCE_RAD = np.deg2rad(10.0)
THRUSTER_FRACTION = 0.5
_TRANSITION, _ROTOR, _WHEEL, _THRUSTER = (int(r) for r in (DriveRole.TRANSITION, DriveRole.ROTOR, DriveRole.WHEEL,
                                                           DriveRole.THRUSTER))


def wrench_map(points_m: np.ndarray, moment_scale: float = 1.0) -> np.ndarray:
    """(6, 21) map of [force f_i at point r_i (i = 0..5); moment m] to the wrench [sum f_i; sum r_i x f_i + c m]
    about the origin (c = `moment_scale`; any frame, the same for all)."""
    out = np.zeros((6, 21))
    out[:3, :18] = np.tile(np.eye(3), len(points_m))
    out[3:, :18] = np.concatenate([skew(r) for r in points_m], axis=1)
    out[3:, 18:] = moment_scale * np.eye(3)
    return out


@dataclass(frozen=True)
class UnitCoefficients:
    """Per-unit constants of the six drive units (each (6,)): the description's shared value times a drawn factor
    in a perturbed plant (docs/parameters.md §5), the shared value itself otherwise."""

    rotor_thrust_coefficient: np.ndarray  # k_f (N s²)
    water_thrust_coefficient: np.ndarray  # k_w (N s²)
    rotor_moment_constant_m: np.ndarray  # κ_air (m)
    water_moment_constant_m: np.ndarray  # κ_water (m)
    servo_rate_rad_s: np.ndarray
    motor_time_constant_s: np.ndarray

    @classmethod
    def scaled(cls, drives: DrivesDescription, factors: dict[str, np.ndarray] | None = None) -> UnitCoefficients:
        """The description's values, each field times `factors[field]` (6,) where given."""
        factors = factors or {}
        return cls(*(float(getattr(drives, f.name)) * np.asarray(factors.get(f.name, np.ones(6)), dtype=float)
                     for f in dataclasses.fields(cls)))

    def packed(self) -> np.ndarray:
        """(6, 6) rows in field order, the kernels' `unit_params` (the field names are sitl._kernels.UNIT_PARAMS)."""
        return np.stack([getattr(self, f.name) for f in dataclasses.fields(self)]).astype(float)


@dataclass(frozen=True)
class UnitLoads:
    thrust_n: np.ndarray  # (6,) along each unit axis
    wrench_body: np.ndarray  # (6,) total [force; moment] on the body (FRD, about the base origin)


@dataclass(frozen=True)
class DriveUnits:
    """Constants of the six units, built from the drives description and the per-unit coefficients; the state
    lives in PlantData."""

    drives: DrivesDescription
    coefficients: UnitCoefficients
    positions_m: np.ndarray  # (6, 3) FRD unit centres
    spin: np.ndarray  # (6,)
    bevel_azimuth_rad: np.ndarray  # (6,)
    servo: BevelServo
    motor: MotorLag
    # built once: map [force of unit i at its centre (i = 0..5); pure moment] -> body wrench (6, 21); cos and
    # sin of the bevel inclination and of the unit azimuths (axes_frd)
    _wrench_map: np.ndarray = field(init=False, repr=False, compare=False)
    _bevel_trig: tuple[float, float, np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_wrench_map", wrench_map(self.positions_m))
        g = self.drives.bevel_inclination_rad
        object.__setattr__(self, "_bevel_trig", (np.cos(g), np.sin(g), np.cos(self.bevel_azimuth_rad),
                                                 np.sin(self.bevel_azimuth_rad)))

    @classmethod
    def from_description(cls, drives: DrivesDescription,
                         coefficients: UnitCoefficients | None = None) -> DriveUnits:
        """The units of `drives` with `coefficients` per unit (None: the description's shared values)."""
        c = coefficients or UnitCoefficients.scaled(drives)
        return cls(drives, c, drives.unit_positions_m(), np.array([u.spin for u in drives.units], dtype=float),
                   np.array([u.bevel_azimuth_rad for u in drives.units]), BevelServo(c.servo_rate_rad_s),
                   MotorLag(c.motor_time_constant_s))

    def axes_frd(self, beta_rad: np.ndarray) -> np.ndarray:
        """(6, 3) unit thrust axes (FRD): geometry.bevel_axis_frd vectorised (docs/drives.md §1)."""
        cg, sg, ca, sa = self._bevel_trig
        cb, sb = np.cos(beta_rad), np.sin(beta_rad)
        lx, ly, lz = (1.0 - cb) * cg * sg, -sb * sg, cb + (1.0 - cb) * cg * cg
        out = np.empty((len(beta_rad), 3))
        out[:, 0], out[:, 1], out[:, 2] = ca * lx - sa * ly, sa * lx + ca * ly, -lz
        return out

    def roles(self, beta_rad: np.ndarray, beta_cmd_rad: np.ndarray, submerged: np.ndarray) -> np.ndarray:
        """(6,) role per unit (`DriveRole` values as int64)."""
        out = []
        for beta, cmd, sub in zip(beta_rad.tolist(), beta_cmd_rad.tolist(), submerged.tolist()):
            if abs(wrap_angle(cmd - beta)) > TRANSITION_TOLERANCE_RAD:
                out.append(_TRANSITION)
            elif sub > THRUSTER_FRACTION:
                out.append(_THRUSTER)
            else:
                out.append(_WHEEL if abs(wrap_angle(beta - math.pi)) < WHEEL_TOLERANCE_RAD else _ROTOR)
        return np.array(out, dtype=np.int64)

    def speed_setpoints(self, motor_cmd: np.ndarray, roles: np.ndarray) -> np.ndarray:
        """(6,) motor speed setpoints (rad/s) from the normalized command, by role."""
        d = self.drives
        out = []
        for u, role in zip(motor_cmd.tolist(), roles.tolist()):
            if role == _ROTOR:
                out.append(min(max(u, 0.0), 1.0) * d.rotor_max_speed_rad_s)
            elif role == _THRUSTER:
                out.append(u * d.water_max_speed_rad_s)
            else:
                out.append(u * d.wheel_max_speed_rad_s if role == _WHEEL else 0.0)
        return np.array(out)

    def speed_limits(self, roles: np.ndarray, submerged: np.ndarray) -> np.ndarray:
        """(6,) attainable motor speed (rad/s): the wheel limit in wheel role, else air/water blended."""
        d = self.drives
        return np.array([d.wheel_max_speed_rad_s if role == _WHEEL
                         else (1.0 - sub) * d.rotor_max_speed_rad_s + sub * d.water_max_speed_rad_s
                         for role, sub in zip(roles.tolist(), submerged.tolist())])

    def loads(self, axes: np.ndarray, speed: np.ndarray, roles: np.ndarray, submerged: np.ndarray,
              twist_body: np.ndarray, air_velocity_body: np.ndarray) -> UnitLoads:
        """Propeller/rotor thrust, drag torque and rotor drag of all units on the body.

        `axes` = unit axes (6, 3) FRD (`axes_frd`), `twist_body` = base [v; w] (FRD), `air_velocity_body` = wind
        in FRD (m/s). Wheel-role units make no thrust (their motor turns the wheel; see contact.py for the tyre
        forces). Scalar code per propeller/rotor unit, one matrix product for the wrench.
        """
        role_list = roles.tolist()
        if role_list.count(_WHEEL) == 6:
            return UnitLoads(np.zeros(6), np.zeros(6))
        d, c = self.drives, self.coefficients
        v, w = twist_body[:3].tolist(), twist_body[3:6].tolist()
        air = air_velocity_body.tolist()
        thrust = [0.0] * 6
        forces = [0.0] * 21  # force of unit i (FRD) at its centre, then the sum of the reaction torques s_i Q_i a_i
        for i, (role, omega, sub, (a_x, a_y, a_z), (r_x, r_y, r_z), spin, k_air, k_water, q_air, q_water) in \
                enumerate(zip(role_list, speed.tolist(), submerged.tolist(), axes.tolist(), self.positions_m.tolist(),
                              self.spin.tolist(), c.rotor_thrust_coefficient.tolist(),
                              c.water_thrust_coefficient.tolist(), c.rotor_moment_constant_m.tolist(),
                              c.water_moment_constant_m.tolist())):
            if role == _WHEEL:
                continue
            dry = 1.0 - sub
            w2 = omega * abs(omega)
            t = (dry * k_air + sub * k_water) * w2  # thrust and drag torque, docs/drives.md (3.1)
            q = (dry * k_air * q_air + sub * k_water * q_water) * w2
            thrust[i] = t
            f_x, f_y, f_z = a_x * t, a_y * t, a_z * t
            drag = d.rotor_drag_coefficient * dry * abs(omega)
            if drag:  # RotorS rotor drag on the airspeed perpendicular to the axis, docs/drives.md (3.3)
                h_x = v[0] + (w[1] * r_z - w[2] * r_y) - air[0]  # v + w x r - v_air
                h_y = v[1] + (w[2] * r_x - w[0] * r_z) - air[1]
                h_z = v[2] + (w[0] * r_y - w[1] * r_x) - air[2]
                along = h_x * a_x + h_y * a_y + h_z * a_z
                f_x -= drag * (h_x - along * a_x)
                f_y -= drag * (h_y - along * a_y)
                f_z -= drag * (h_z - along * a_z)
            forces[3 * i], forces[3 * i + 1], forces[3 * i + 2] = f_x, f_y, f_z
            sq = spin * q  # reaction torque s_i Q_i a_i, docs/drives.md (1.2)
            forces[18] += sq * a_x
            forces[19] += sq * a_y
            forces[20] += sq * a_z
        return UnitLoads(np.array(thrust), self._wrench_map.dot(np.array(forces)))

    def targets(self, beta_rad: np.ndarray, beta_cmd_rad: np.ndarray, motor_cmd: np.ndarray,
                submerged: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(role, motor speed setpoint, motor speed limit) per unit for the current bevels and medium."""
        roles = self.roles(beta_rad, beta_cmd_rad, submerged)
        return roles, self.speed_setpoints(motor_cmd, roles), self.speed_limits(roles, submerged)


"""The plant's electrical power: what each consumer draws from the battery, in W (docs/power.md).

One small class per consumer, built once from the vehicle description and the plant's per-unit coefficients, each
evaluated on the step's drive and joint state (Python floats over the six units: no numpy per-call cost):

- `PropulsionPower`: rotors in air and thrusters in water by momentum theory with a figure of merit, a partly
  submerged unit blended by its submerged fraction, over the motor and ESC efficiencies (docs/power.md (1.1)-(1.4));
- `WheelPower`: |torque x speed| of the wheel motors over the same chain (1.5);
- `JointPower`: |torque x rate| of the arm's joint motors over their efficiency (1.6);
- `ServoPower`: each bevel servo's holding or moving draw (1.7).

The avionics' base load is the battery's `sitl.battery.BatteryModel.idle_power_w` (1.8): the battery adds it, so it
has one definition. `PowerConstants` holds the constants with their sources. Deterministic: no randomness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.vehicle.description import DrivesDescription, EnvironmentDescription
from autopilot.vehicle.domains import DriveRole
from sitl.drives.unit import UnitCoefficients

_WHEEL = int(DriveRole.WHEEL)


@dataclass(frozen=True)
class PowerConstants:
    """Constants of the power model (docs/power.md §2 gives the sources and the cross-checks).

    rotor_prop_diameter_m: the AscTec Neo 11's 11-inch propeller, twice RotorS's `radius_rotor` 0.1397 m
    (rotors_description/urdf/neo11.xacro, whence the rotor coefficients); thruster_prop_diameter_m: the Blue
    Robotics T200's 76 mm propeller (its published technical details);
    rotor_figure_of_merit: small rotors reach 0.5-0.65 (Leishman 2006, §2.8; JAHS 55 025001); 0.55 is also what
    the plant's own k_f and kappa_r imply (docs/power.md (3.1): 0.549); thruster_figure_of_merit: fitted to the
    T200's published full-throttle power at 12 V (docs/power.md (3.2)); drive_motor_efficiency, esc_efficiency:
    a small outrunner brushless motor and its ESC near their design point [assume, docs/power.md §2];
    joint_motor_efficiency: a geared arm-joint servo motor [assume]; servo_hold_w, servo_moving_w: one bevel servo
    holding its angle under the unit's load, and slewing [assume]."""

    rotor_prop_diameter_m: float = 2 * 0.1397
    thruster_prop_diameter_m: float = 0.076
    rotor_figure_of_merit: float = 0.55
    thruster_figure_of_merit: float = 0.47
    drive_motor_efficiency: float = 0.80
    esc_efficiency: float = 0.95
    joint_motor_efficiency: float = 0.70
    servo_hold_w: float = 1.0
    servo_moving_w: float = 8.0

    def __post_init__(self) -> None:
        for name in ("rotor_prop_diameter_m", "thruster_prop_diameter_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"power {name} must be a finite number > 0, got {value}")
        for name in ("rotor_figure_of_merit", "thruster_figure_of_merit", "drive_motor_efficiency", "esc_efficiency",
                     "joint_motor_efficiency"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 < value <= 1):
                raise ValueError(f"power {name} must be in (0, 1], got {value}")
        for name in ("servo_hold_w", "servo_moving_w"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"power {name} must be finite and >= 0, got {value}")

    @property
    def drive_chain_efficiency(self) -> float:
        """Shaft power / electrical power of a drive unit's motor with its ESC (docs/power.md (1.3))."""
        return self.drive_motor_efficiency * self.esc_efficiency


def disc_area_m2(diameter_m: float) -> float:
    """Area (m^2) of a propeller disc of `diameter_m`."""
    return math.pi * diameter_m * diameter_m / 4.0


@dataclass(frozen=True)
class PropulsionPower:
    """Electrical power of the six units' propellers: per unit P = [(1 - s) c_air + s c_water] |w|^3
    (docs/power.md (1.4)), c the unit's coefficient in each medium (W s^3), with its own figure of merit (1.2)."""

    air_w_s3: tuple[float, ...]  # c_air per unit: k_f^1.5 / (FM_r sqrt(2 rho_air A_r) eta), W s^3
    water_w_s3: tuple[float, ...]  # c_water per unit

    @classmethod
    def build(cls, drives: DrivesDescription, environment: EnvironmentDescription, units: UnitCoefficients,
              constants: PowerConstants) -> PropulsionPower:
        """The coefficients of each unit from its drawn k and kappa (`units`) about the description's (`drives`)."""
        eta = constants.drive_chain_efficiency

        def coefficients(k: list[float], kappa: list[float], k_nominal: float, kappa_nominal: float,
                         figure_of_merit: float, density: float, diameter: float) -> tuple[float, ...]:
            root = math.sqrt(2.0 * density * disc_area_m2(diameter))
            return tuple(k_i ** 1.5 / (unit_figure_of_merit(figure_of_merit, k_i, kappa_i, k_nominal, kappa_nominal)
                                       * root * eta) for k_i, kappa_i in zip(k, kappa, strict=True))

        return cls(coefficients(units.rotor_thrust_coefficient.tolist(), units.rotor_moment_constant_m.tolist(),
                                drives.rotor_thrust_coefficient, drives.rotor_moment_constant_m,
                                constants.rotor_figure_of_merit, environment.air_density_kg_m3,
                                constants.rotor_prop_diameter_m),
                   coefficients(units.water_thrust_coefficient.tolist(), units.water_moment_constant_m.tolist(),
                                drives.water_thrust_coefficient, drives.water_moment_constant_m,
                                constants.thruster_figure_of_merit, environment.water_density_kg_m3,
                                constants.thruster_prop_diameter_m))

    def electrical_w(self, roles: list[int], speeds: list[float], submerged: list[float]) -> float:
        """Sum over the units not in wheel role of (1.4) at motor speed `speeds` (rad/s) and submerged fraction
        `submerged` (0..1); a wheel-role unit's motor turns its wheel (`WheelPower`)."""
        total = 0.0
        for role, omega, sub, c_air, c_water in zip(roles, speeds, submerged, self.air_w_s3, self.water_w_s3,
                                                    strict=True):
            if role != _WHEEL:
                total += ((1.0 - sub) * c_air + sub * c_water) * abs(omega) ** 3
        return total


def unit_figure_of_merit(figure_of_merit: float, k: float, kappa: float, k_nominal: float,
                         kappa_nominal: float) -> float:
    """A unit's figure of merit: the documented one scaled as the unit's drawn thrust coefficient `k` and moment
    constant `kappa` scale the torque model's (docs/power.md (1.2)); the nominal unit keeps `figure_of_merit`."""
    return figure_of_merit * math.sqrt(k / k_nominal) * kappa_nominal / kappa


@dataclass(frozen=True)
class WheelPower:
    """Electrical power of the wheel motors: sum |tau w| / eta over the units (docs/power.md (1.5)); the tyre's
    rolling resistance is in the torque the motors give (docs/drives.md (4.2))."""

    efficiency: float

    def electrical_w(self, wheel_torque_n_m: list[float], speeds: list[float]) -> float:
        return _sum_abs_products(wheel_torque_n_m, speeds) / self.efficiency


@dataclass(frozen=True)
class JointPower:
    """Electrical power of the arm's joint motors: sum |tau q_dot| / eta_j (docs/power.md (1.6))."""

    efficiency: float

    def electrical_w(self, joint_torque_n_m: list[float], joint_rate_rad_s: list[float]) -> float:
        return _sum_abs_products(joint_torque_n_m, joint_rate_rad_s) / self.efficiency


@dataclass(frozen=True)
class ServoPower:
    """Electrical power of the six bevel servos: each its moving draw while its angle changed over the step, else
    its holding draw (docs/power.md (1.7))."""

    hold_w: float
    moving_w: float

    def electrical_w(self, beta_before_rad: list[float], beta_rad: list[float]) -> float:
        moving = sum(before != after for before, after in zip(beta_before_rad, beta_rad, strict=True))
        return moving * self.moving_w + (len(beta_rad) - moving) * self.hold_w


@dataclass(frozen=True)
class PowerModel:
    """Every actuator's electrical power (W), the sum docs/power.md (1.9) less the avionics' base load (which the
    battery adds, `sitl.battery.BatteryModel.idle_power_w`)."""

    propulsion: PropulsionPower
    wheels: WheelPower
    joints: JointPower
    servos: ServoPower

    @classmethod
    def build(cls, drives: DrivesDescription, environment: EnvironmentDescription, units: UnitCoefficients,
              constants: PowerConstants | None = None) -> PowerModel:
        """The model of a plant with the unit coefficients `units` (`constants` None: the documented ones)."""
        c = constants or PowerConstants()
        return cls(PropulsionPower.build(drives, environment, units, c), WheelPower(c.drive_chain_efficiency),
                   JointPower(c.joint_motor_efficiency), ServoPower(c.servo_hold_w, c.servo_moving_w))

    def electrical_w(self, roles: list[int], speeds: list[float], submerged: list[float],
                     wheel_torque_n_m: list[float], joint_torque_n_m: list[float], joint_rate_rad_s: list[float],
                     beta_before_rad: list[float], beta_rad: list[float]) -> float:
        """The actuators' electrical power (W) of one step: unit roles, motor speeds (rad/s) and submerged fractions,
        wheel torques (N m), joint torques (N m) and rates (rad/s), bevel angles before and after the step (rad)."""
        return (self.propulsion.electrical_w(roles, speeds, submerged)
                + self.wheels.electrical_w(wheel_torque_n_m, speeds)
                + self.joints.electrical_w(joint_torque_n_m, joint_rate_rad_s)
                + self.servos.electrical_w(beta_before_rad, beta_rad))


def _sum_abs_products(a: list[float], b: list[float]) -> float:
    """sum_i |a_i b_i| of two short float lists, added left to right from 0.0."""
    total = 0.0
    for x, y in zip(a, b, strict=True):
        total += abs(x * y)
    return total

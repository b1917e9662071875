"""In-air restart (PX4's): an autopilot that starts while its vehicle flies takes it over, armed, in HOLD.

Decided once, from the sensors alone, at the first estimate after the start (docs/crash_safety.md §1): the bevel
encoders' drive roles say FLY (every unit a rotor), the ESC speeds of those rotors lift at least `min_lift_fraction`
of the weight (the autopilot before the restart was flying them: PX4 reads the same "was armed" fact from its IO
co-processor's FMU_ARMED flag), the estimated height of the lowest drive unit above the world's ground is at least
`min_height_m`, and the hull is out of the water. Until that first estimate (the EKF waits for three IMU frames and a
GPS fix, <= 0.1 s of vehicle time) `held_actuators` answers the plant with what the sensors say the actuators are
doing: the measured rotor speeds as motor commands and the measured bevel angles as bevel commands, so the
vehicle keeps its lift instead of falling with the motors off. The parameter COM_INAIR_RST = 0 turns it off
(then the autopilot starts disarmed, as before).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from autopilot.estimation.base import VehicleEstimate
from autopilot.estimation.detectors import collective_up_n
from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.worlds import WorldGeometry
from mav_bridge.hil import DriveState

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class InAirLimits:
    """What "in the air" needs at boot: rotor lift (fraction of the weight) and height of the lowest unit (m)."""

    min_lift_fraction: float = 0.5
    min_height_m: float = 0.3


@dataclass(frozen=True)
class InAirVerdict:
    """The boot decision: `in_air`, and the figures it was made on (lift / weight, height above ground in m)."""

    in_air: bool
    lift_fraction: float
    height_m: float
    reason: str


def rotors_only(role: tuple[int, ...]) -> bool:
    """Every unit's measured role is ROTOR (the bevel encoders say FLY)."""
    return all(int(r) == DriveRole.ROTOR for r in role)


def rotor_lift_fraction(desc: VehicleDescription, bevel_rad: np.ndarray, speed_rad_s: np.ndarray,
                        role: tuple[int, ...]) -> float:
    """Body-up thrust of the measured rotor speeds (T = k_f w^2, docs/drives.md §3) at the measured bevels, over
    the weight."""
    speed = np.asarray(speed_rad_s, dtype=float)
    thrust = desc.drives.rotor_thrust_coefficient * speed * np.abs(speed)
    weight_n = desc.total_mass_kg * desc.environment.gravity_m_s2
    return collective_up_n(desc, np.asarray(bevel_rad, dtype=float), tuple(int(r) for r in role), thrust) / weight_n


def held_actuators(desc: VehicleDescription, drives: DriveState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(motor, bevel, joint torque) that keep what the actuators measure: rotor speeds as normalised commands
    (speed / rotor_max_speed, the plant's rotor set-point rule), the bevels where they are, no joint torque."""
    speed = np.asarray(drives.motor_speed_rad_s, dtype=float)
    rotor = np.array([int(r) == DriveRole.ROTOR for r in drives.role])
    motor = np.where(rotor, np.clip(speed / desc.drives.rotor_max_speed_rad_s, 0.0, 1.0), 0.0)
    return motor, np.array(drives.bevel_rad, dtype=float), np.zeros(len(desc.arm.links))


class InAirRestart:
    """The boot-time decision of one autopilot start (`pending` until the first estimate has been judged)."""

    def __init__(self, desc: VehicleDescription, world: WorldGeometry, enabled: bool,
                 limits: InAirLimits = InAirLimits()):
        self.desc = desc
        self.world = world
        self.limits = limits
        self.pending = enabled
        self._drives: DriveState | None = None
        positions = desc.drives.unit_positions_m()
        self._lowest_unit_m = float(positions[:, 2].max()) + desc.drives.wheel_radius_m  # FRD z of the unit bottoms

    def bridge(self, drives: DriveState | None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The answer to a frame that has no estimate yet: `held_actuators` while the rotors lift the vehicle
        (in FLY), else None (the caller's idle answer)."""
        if not self.pending:
            return None
        if drives is not None:
            self._drives = drives
        d = self._drives
        if d is None or not rotors_only(d.role):
            return None
        if rotor_lift_fraction(self.desc, d.bevel_rad, d.motor_speed_rad_s, d.role) < self.limits.min_lift_fraction:
            return None
        return held_actuators(self.desc, d)

    def height_above_ground_m(self, est: VehicleEstimate) -> float:
        """Estimated height (m) of the lowest drive unit above the world's ground profile under the body origin
        (level attitude assumed: the margin is larger than the tilt's effect)."""
        x, z = float(est.position_ned[0]), float(est.position_ned[2])
        ground_z = float(np.interp(x, self.world.ground_x_m, self.world.ground_z_m))
        return ground_z - (z + self._lowest_unit_m)

    def ground_point_ned(self, est: VehicleEstimate) -> tuple[float, float, float]:
        """Where the body origin would be resting on the ground under the vehicle (NED, m): the new home."""
        x, y = float(est.position_ned[0]), float(est.position_ned[1])
        return x, y, float(np.interp(x, self.world.ground_x_m, self.world.ground_z_m)) - self._lowest_unit_m

    def decide(self, est: VehicleEstimate) -> InAirVerdict:
        """Judge the first estimate: its encoder, ESC and position readings (once: `pending` is False afterwards)."""
        self.pending = False
        height = self.height_above_ground_m(est)
        if not rotors_only(est.role):
            return InAirVerdict(False, 0.0, height, "drive units not all rotors (not FLY)")
        lift = rotor_lift_fraction(self.desc, est.bevel_rad, est.motor_speed_rad_s, est.role)
        if lift < self.limits.min_lift_fraction:
            reason = f"rotors lift {lift:.0%} of the weight (< {self.limits.min_lift_fraction:.0%})"
        elif height < self.limits.min_height_m:
            reason = f"{height:.2f} m above the ground (< {self.limits.min_height_m:g} m)"
        elif est.submerged_fraction > 0.0:
            reason = "on the water"
        else:
            return InAirVerdict(True, lift, height, "in the air")
        return InAirVerdict(False, lift, height, reason)

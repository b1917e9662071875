"""The estimates and the `Estimator` interface: one HIL sensor frame in, one `VehicleEstimate` out.

Vehicle time comes from the plant's sensor stamps. `StateEstimate` is what the controllers read; `VehicleEstimate`
adds the drive units, the land / water detectors' decisions, GPS, battery and the filter's health that modes,
navigation and the GCS read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from mav_bridge.hil import BatteryStatus, SensorFrame


@dataclass(frozen=True)
class StateEstimate:
    """Estimated state: q (13), v (12) as pinocchio (LOCAL body velocities), t in s (vehicle time)."""

    q: np.ndarray
    v: np.ndarray
    t: float = 0.0


MOTOR, SERVO = "motor", "servo"  # drive-unit parts (instance 1..6)
GYRO, ACCEL, MAG, BARO, GPS, DVL = "gyro", "accel", "mag", "baro", "gps", "dvl"  # sensors (instance 1)
NAV_SENSORS = (GYRO, ACCEL, MAG, BARO, GPS, DVL)


@dataclass(frozen=True)
class Failure:
    """A failure the detector found from the sensors (docs/faults.md §2): `part` (MOTOR, SERVO or a sensor name),
    `instance` (drive unit 1..6, sensors 1), vehicle time `t_s` (s) of the detection and the evidence (`reason`)."""

    part: str
    instance: int
    t_s: float
    reason: str

    @property
    def name(self) -> str:
        """"motor 3", "gps"."""
        return f"{self.part} {self.instance}" if self.part in (MOTOR, SERVO) else self.part


@dataclass(frozen=True)
class EstimatorStatus:
    """The filter's health (ESTIMATOR_STATUS content and what SYS_STATUS / pre-arm checks read).

    converged: attitude, velocity and position are all valid (MAVSDK's local/global position ok follow it);
    flags: MAVLink ESTIMATOR_STATUS_FLAGS bits; *_ratio: innovation test ratios (innovation^2 / gate, > 1 =
    rejected) of the last update per source; *_std: 1-sigma of the position (m, NED), velocity (m/s, NED) and
    attitude error (rad, about NED axes); rejected: frames / measurements rejected so far, by reason; failures:
    the failed parts the detector found, in the order found (latched).
    """

    converged: bool
    flags: int = 0
    vel_ratio: float = 0.0
    pos_horiz_ratio: float = 0.0
    pos_vert_ratio: float = 0.0
    mag_ratio: float = 0.0
    hagl_ratio: float = 0.0
    pos_std_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vel_std_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    att_std_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rejected: tuple[tuple[str, int], ...] = ()
    failures: tuple[Failure, ...] = ()

    @property
    def pos_horiz_accuracy_m(self) -> float:
        return float(np.hypot(self.pos_std_m[0], self.pos_std_m[1]))

    @property
    def pos_vert_accuracy_m(self) -> float:
        return float(self.pos_std_m[2])


@dataclass(frozen=True)
class VehicleEstimate:
    """Estimated vehicle state.

    state: pinocchio q (13: p_ned, quat x,y,z,w, q_arm) and v (12: v_body FRD, w_body, qdot), t (s).
    bevel_rad, motor_speed_rad_s, role: measured drive-unit states (bevel encoders, ESC telemetry);
    ground_contact: the land detector says the vehicle rests on the ground; submerged_fraction: the water
    detector's hull fraction below the surface (0..1); joint_effort_n_m: applied joint torques;
    gps_fix: a 3-D GPS fix this step (or the last); specific_force_frd: bias-corrected accelerometer (m/s^2);
    battery: the plant's last BATTERY_STATUS (None until one arrived); status: the filter's health.
    """

    state: StateEstimate
    bevel_rad: np.ndarray
    motor_speed_rad_s: np.ndarray
    role: tuple[int, ...]
    ground_contact: bool
    submerged_fraction: float
    joint_effort_n_m: np.ndarray
    gps_fix: bool
    specific_force_frd: np.ndarray
    battery: BatteryStatus | None = None
    status: EstimatorStatus = EstimatorStatus(converged=True)

    @property
    def t(self) -> float:
        return self.state.t

    @property
    def position_ned(self) -> np.ndarray:
        return self.state.q[:3]

    @property
    def in_contact(self) -> bool:
        return self.ground_contact


class Estimator(Protocol):
    """Sensor fusion stage. `update` returns None until it has a valid estimate (e.g. before the first frame).

    `name` is what report.json and ESTIMATOR_STATUS name ("ekf", "truth"). `command_applied` tells the
    estimator what the controller commanded for the frame just estimated (per-unit thrust in N, drive roles),
    which the land and water detectors compare with the measured response, and the motor channels and bevel
    commands sent, which the failure detector compares with the ESC speeds and bevel encoders (docs/faults.md)."""

    name: str

    def update(self, frame: SensorFrame) -> VehicleEstimate | None: ...

    def command_applied(self, thrust_n: np.ndarray, motor: np.ndarray | None = None,
                        bevel_rad: np.ndarray | None = None) -> None: ...

    def reset(self) -> None: ...

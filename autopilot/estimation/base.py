"""The estimates and the `Estimator` interface: one HIL sensor frame in, one `VehicleEstimate` out.

Vehicle time comes from the plant's sensor stamps. `StateEstimate` is what the controllers read; `VehicleEstimate`
adds the drive units, contact, submersion, GPS and battery that modes, navigation and the GCS read.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mav_bridge.hil import BatteryStatus, SensorFrame


@dataclass(frozen=True)
class StateEstimate:
    """Estimated state: q (13), v (12) as pinocchio (LOCAL body velocities), t in s (vehicle time)."""

    q: np.ndarray
    v: np.ndarray
    t: float = 0.0


@dataclass(frozen=True)
class VehicleEstimate:
    """Estimated vehicle state.

    state: pinocchio q (13: p_ned, quat x,y,z,w, q_arm) and v (12: v_body FRD, w_body, qdot), t (s).
    bevel_rad, motor_speed_rad_s, role: measured drive-unit states; contact_mask: units touching ground;
    submerged_fraction: hull below the water surface (0..1); gps_fix: a 3-D GPS fix this step (or the last);
    battery: the plant's last BATTERY_STATUS (None until one arrived).
    """

    state: StateEstimate
    bevel_rad: np.ndarray
    motor_speed_rad_s: np.ndarray
    role: tuple[int, ...]
    contact_mask: int
    normal_force_n: np.ndarray
    submerged_fraction: float
    joint_effort_n_m: np.ndarray
    gps_fix: bool
    specific_force_frd: np.ndarray
    battery: BatteryStatus | None = None

    @property
    def t(self) -> float:
        return self.state.t

    @property
    def position_ned(self) -> np.ndarray:
        return self.state.q[:3]

    @property
    def in_contact(self) -> bool:
        return self.contact_mask != 0


class Estimator(Protocol):
    """Sensor fusion stage. `update` returns None until it has a valid estimate (e.g. before the first frame)."""

    def update(self, frame: SensorFrame) -> VehicleEstimate | None: ...

    def reset(self) -> None: ...

"""Navigation-sensor failure detection from the sensor stream (docs/faults.md §2.3).

- Timeout: no HIL_GPS (GPS) or no DVL message (VISION_POSITION_DELTA) for `timeout_s` after one was heard, a
  HIL_SENSOR group (gyro, accel, mag, baro) missing from `fields_updated` for `imu_timeout_s`; cleared when the
  data come back (the receiver re-acquires, as PX4 takes a GPS back).
- Stuck: gyro, accel, magnetometer or pressure bit-identical from frame to frame for `stuck_s` (every one of them
  carries white noise far above the wire's float32 resolution, so a real sensor never repeats itself; a sensor
  that is off reads 0, which repeats too).
- Garbage: a sensor jumping from one sample to the next by more than its `*_jump` bound in more than half of the
  frames of `jump_window_s` (no motion of this vehicle moves a reading like that). The EKF's innovation gate alone
  would not tell garbage from a disturbance: a magnetic disturbance fails the mag gate for seconds and is rightly
  only gated (docs/estimation.md §7), and no aiding measures the IMU directly.
Stuck and garbage failures are latched; the EKF then leaves the sensor out (`EkfFrameFilter.excluded`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.estimation.base import ACCEL, BARO, DVL, GPS, GYRO, MAG, Failure
from mav_bridge.hil import FIELDS_ACCEL, FIELDS_BARO, FIELDS_GYRO, FIELDS_MAG, SensorFrame

FIELD_GROUPS = {GYRO: FIELDS_GYRO, ACCEL: FIELDS_ACCEL, MAG: FIELDS_MAG, BARO: FIELDS_BARO}
"""The HIL_SENSOR fields_updated bits of each sensor in it."""


@dataclass(frozen=True)
class SensorHealthParams:
    """Thresholds (docs/faults.md §2.3 gives the reasoning from the sensor figures)."""

    timeout_s: float = 0.5  # ~5 periods of the 10.4 Hz GPS and DVL
    imu_timeout_s: float = 0.05  # 6 frames of the 125 Hz HIL_SENSOR
    stuck_s: float = 0.2  # 25 frames at 125 Hz
    jump_window_s: float = 0.25
    accel_jump_m_s2: float = 5.0  # per-sample noise 0.045 m/s^2 (4e-3 m/s^2/sqrt(Hz) at 125 Hz)
    gyro_jump_rad_s: float = 1.0  # per-sample noise 2.1e-3 rad/s (1.87e-4 rad/s/sqrt(Hz) at 125 Hz)
    mag_jump_gauss: float = 0.1  # noise 0.002 gauss; a 5 rad/s turn moves the 0.48 gauss field 0.02 gauss a frame
    baro_jump_pa: float = 500.0  # noise 2 Pa; a 1 m/s dive changes the pressure by 80 Pa a frame


_NO_DATA = "no data"
_IMU_GROUPS = (GYRO, ACCEL, MAG, BARO)  # the order of the per-group arrays below
_GROUP_START = np.array([0, 3, 6, 9])  # where each group starts in the 10 HIL_SENSOR values (`_imu_values`)


def _imu_values(frame: SensorFrame) -> np.ndarray:
    """gyro (3), accel (3), mag (3), pressure (1) of the frame's HIL_SENSOR, in `_IMU_GROUPS` order."""
    imu = frame.imu
    return np.concatenate((imu.gyro_frd, imu.accel_frd, imu.mag_frd_gauss, (imu.abs_pressure_pa,)))


class SensorHealth:
    """Per-frame sensor checks (`check_frame`, before the filter step): three array operations and a few scalar
    ones per frame, the per-sensor rules only when a counter trips."""

    def __init__(self, control_period_s: float, params: SensorHealthParams | None = None):
        p = self.params = params or SensorHealthParams()
        self._frames_window = max(2, round(p.jump_window_s / control_period_s))
        self._jump_bound = (p.gyro_jump_rad_s, p.accel_jump_m_s2, p.mag_jump_gauss, p.baro_jump_pa)
        self._all_bits = sum(FIELD_GROUPS.values())
        self.reset()

    def reset(self) -> None:
        self.failed: dict[str, Failure] = {}
        self._last_heard: dict[str, float] = {}
        self._prev: np.ndarray | None = None  # the last frame's `_imu_values`
        groups = len(_IMU_GROUPS)
        self._same_since: list[float | None] = [None] * groups  # vehicle time a group's values began to repeat
        self._jumps = [[False] * groups for _ in range(self._frames_window)]  # ring of the frames' jumps per group
        self._jump_count = [0] * groups  # jumps in the ring per group
        self._ring = 0

    def check_frame(self, frame: SensorFrame, t_s: float) -> tuple[list[Failure], list[Failure]]:
        """(failures found, failures cleared) by this frame's timeouts, repeats and jumps."""
        found: list[Failure] = []
        cleared: list[Failure] = []
        p, updated = self.params, frame.imu.fields_updated
        self._heard(GPS, frame.gps is not None, t_s, p.timeout_s, found, cleared)
        self._heard(DVL, frame.dvl is not None, t_s, p.timeout_s, found, cleared)
        if updated & self._all_bits != self._all_bits or self._last_heard.keys() & FIELD_GROUPS.keys():
            for sensor, bits in FIELD_GROUPS.items():
                self._heard(sensor, updated & bits == bits, t_s, p.imu_timeout_s, found, cleared)
        values = _imu_values(frame)
        prev, self._prev = self._prev, values
        if prev is None or values.shape != prev.shape:
            return found, cleared
        change = np.maximum.reduceat(np.abs(values - prev), _GROUP_START).tolist()  # per group; NaN: a change
        ring, k, n = self._jumps, self._ring, self._frames_window
        self._ring = (k + 1) % n
        trips = False
        for i, (delta, bound) in enumerate(zip(change, self._jump_bound)):
            since = self._same_since[i]
            if delta == 0.0:
                if since is None:
                    self._same_since[i] = since = t_s
                trips |= t_s - since >= p.stuck_s
            elif since is not None:
                self._same_since[i] = None
            jumped = delta > bound
            self._jump_count[i] += jumped - ring[k][i]
            ring[k][i] = jumped
            trips |= 2 * self._jump_count[i] > n
        if trips:
            self._judge_imu(updated, values, t_s, found)
        return found, cleared

    def _judge_imu(self, updated: int, values: np.ndarray, t_s: float, found: list[Failure]) -> None:
        """The stuck or garbage IMU-frame sensors (the per-frame counters tripped)."""
        for i, sensor in enumerate(_IMU_GROUPS):
            bits = FIELD_GROUPS[sensor]
            if sensor in self.failed or updated & bits != bits:
                continue
            since = self._same_since[i]
            if since is not None and t_s - since >= self.params.stuck_s:
                reason = f"stuck at {values[_GROUP_START[i]]:.4g} for {t_s - since:.2f} s"
            elif 2 * self._jump_count[i] > self._frames_window:
                reason = f"{self._jump_count[i]} jumps > {self._jump_bound[i]:g} in {self._frames_window} samples"
            else:
                continue
            self.failed[sensor] = Failure(sensor, 1, t_s, reason)
            found.append(self.failed[sensor])

    def _heard(self, sensor: str, heard: bool, t_s: float, timeout_s: float, found: list[Failure],
               cleared: list[Failure]) -> None:
        """Note whether `sensor` was heard: a failure when it times out, a clearance when it is heard again after
        a timeout (a stuck or garbage failure stays). Sensors never heard are not judged."""
        if heard:
            if sensor in FIELD_GROUPS:
                self._last_heard.pop(sensor, None)  # a group is timed from its first missing frame
            else:
                self._last_heard[sensor] = t_s
            failure = self.failed.get(sensor)
            if failure is not None and failure.reason.startswith(_NO_DATA):
                cleared.append(self.failed.pop(sensor))
            return
        last = self._last_heard.get(sensor)
        if last is None:
            if sensor not in FIELD_GROUPS:
                return
            last = self._last_heard[sensor] = t_s
        if sensor in self.failed or t_s - last < timeout_s:
            return
        self.failed[sensor] = Failure(sensor, 1, t_s, f"{_NO_DATA} for {t_s - last:.2f} s")
        found.append(self.failed[sensor])

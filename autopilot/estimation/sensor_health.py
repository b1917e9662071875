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

from collections import deque
from dataclasses import dataclass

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


class _JumpCounter:
    """How many of the last `n` samples jumped from their predecessor by more than `bound` on some axis."""

    def __init__(self, n: int, bound: float):
        self.bound = bound
        self.window: deque[bool] = deque(maxlen=n)
        self.count = 0
        self.prev: list[float] | None = None

    def add(self, sample: list[float]) -> int:
        prev, self.prev = self.prev, sample
        if prev is None:
            return self.count
        jump = any(abs(a - b) > self.bound for a, b in zip(sample, prev))
        if len(self.window) == self.window.maxlen:
            self.count -= self.window[0]
        self.window.append(jump)
        self.count += jump
        return self.count


class SensorHealth:
    """Per-frame sensor checks (`check_frame`, before the filter step)."""

    def __init__(self, control_period_s: float, params: SensorHealthParams | None = None):
        self.params = params or SensorHealthParams()
        self._frames_window = max(2, round(self.params.jump_window_s / control_period_s))
        self.reset()

    def reset(self) -> None:
        p, n = self.params, self._frames_window
        self.failed: dict[str, Failure] = {}
        self._last_heard: dict[str, float] = {}
        self._prev: dict[str, list[float]] = {}
        self._same_since: dict[str, float] = {}
        self._jumps = {ACCEL: _JumpCounter(n, p.accel_jump_m_s2), GYRO: _JumpCounter(n, p.gyro_jump_rad_s),
                       MAG: _JumpCounter(n, p.mag_jump_gauss), BARO: _JumpCounter(n, p.baro_jump_pa)}

    def check_frame(self, frame: SensorFrame, t_s: float) -> tuple[list[Failure], list[Failure]]:
        """(failures found, failures cleared) by this frame's timeouts, repeats and jumps."""
        imu = frame.imu
        samples = {GYRO: imu.gyro_frd.tolist(), ACCEL: imu.accel_frd.tolist(), MAG: imu.mag_frd_gauss.tolist(),
                   BARO: [float(imu.abs_pressure_pa)]}
        found, cleared = [], []
        p, updated = self.params, imu.fields_updated
        heard = [(GPS, frame.gps is not None, p.timeout_s), (DVL, frame.dvl is not None, p.timeout_s)]
        heard += [(sensor, updated & bits == bits, p.imu_timeout_s) for sensor, bits in FIELD_GROUPS.items()]
        for sensor, present, timeout_s in heard:
            found_or_cleared = self._timeout(sensor, present, t_s, timeout_s)
            if found_or_cleared is not None:
                (found if sensor in self.failed else cleared).append(found_or_cleared)
        for sensor, sample in samples.items():
            if sensor in self.failed or updated & FIELD_GROUPS[sensor] != FIELD_GROUPS[sensor]:
                continue
            failure = self._stuck(sensor, sample, t_s)
            if failure is None:
                failure = self._jumping(sensor, sample, t_s)
            if failure is not None:
                self.failed[sensor] = failure
                found.append(failure)
        return found, cleared

    def _timeout(self, sensor: str, heard: bool, t_s: float, timeout_s: float) -> Failure | None:
        """The failure when `sensor` times out, the cleared failure when it is heard again after a timeout, else
        None (a stuck or garbage failure stays)."""
        if heard:
            self._last_heard[sensor] = t_s
            failure = self.failed.get(sensor)
            if failure is not None and failure.reason.startswith(_NO_DATA):
                return self.failed.pop(sensor)
            return None
        last = self._last_heard.get(sensor)
        if last is None or sensor in self.failed or t_s - last < timeout_s:
            return None
        self.failed[sensor] = Failure(sensor, 1, t_s, f"{_NO_DATA} for {t_s - last:.2f} s")
        return self.failed[sensor]

    def _stuck(self, sensor: str, sample: list[float], t_s: float) -> Failure | None:
        prev = self._prev.get(sensor)
        self._prev[sensor] = sample
        if sample != prev:
            self._same_since.pop(sensor, None)
            return None
        since = self._same_since.setdefault(sensor, t_s)
        if t_s - since < self.params.stuck_s:
            return None
        return Failure(sensor, 1, t_s, f"stuck at {sample[0]:.4g} for {t_s - since:.2f} s")

    def _jumping(self, sensor: str, sample: list[float], t_s: float) -> Failure | None:
        counter = self._jumps[sensor]
        if 2 * counter.add(sample) <= counter.window.maxlen:
            return None
        return Failure(sensor, 1, t_s, f"{counter.count} jumps > {counter.bound:g} in {counter.window.maxlen} samples")

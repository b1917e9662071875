"""Navigation-sensor failure detection from the sensor stream (docs/faults.md §2.3).

- Timeout: no HIL_GPS (GPS) or no DVL message (VISION_POSITION_DELTA) for `timeout_s` after one was heard; cleared
  when messages come back (the receiver re-acquires, as PX4 takes a GPS back).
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
from mav_bridge.hil import SensorFrame


@dataclass(frozen=True)
class SensorHealthParams:
    """Thresholds (docs/faults.md §2.3 gives the reasoning from the sensor figures)."""

    timeout_s: float = 0.5  # ~5 periods of the 10.4 Hz GPS and DVL
    stuck_s: float = 0.2  # 25 frames at 125 Hz
    jump_window_s: float = 0.25
    accel_jump_m_s2: float = 5.0  # per-sample noise 0.045 m/s^2 (4e-3 m/s^2/sqrt(Hz) at 125 Hz)
    gyro_jump_rad_s: float = 1.0  # per-sample noise 2.1e-3 rad/s (1.87e-4 rad/s/sqrt(Hz) at 125 Hz)
    mag_jump_gauss: float = 0.1  # noise 0.002 gauss; a 5 rad/s turn moves the 0.48 gauss field 0.02 gauss a frame
    baro_jump_pa: float = 500.0  # noise 2 Pa; a 1 m/s dive changes the pressure by 80 Pa a frame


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
        for sensor, message in ((GPS, frame.gps), (DVL, frame.dvl)):
            found_or_cleared = self._timeout(sensor, message is not None, t_s)
            if found_or_cleared is not None:
                (found if sensor in self.failed else cleared).append(found_or_cleared)
        for sensor, sample in samples.items():
            if sensor in self.failed:
                continue
            failure = self._stuck(sensor, sample, t_s)
            if failure is None:
                failure = self._jumping(sensor, sample, t_s)
            if failure is not None:
                self.failed[sensor] = failure
                found.append(failure)
        return found, cleared

    def _timeout(self, sensor: str, heard: bool, t_s: float) -> Failure | None:
        """The failure when `sensor` times out, the cleared failure when it is heard again, else None."""
        if heard:
            self._last_heard[sensor] = t_s
            return self.failed.pop(sensor) if sensor in self.failed else None
        last = self._last_heard.get(sensor)
        if last is None or sensor in self.failed or t_s - last < self.params.timeout_s:
            return None
        self.failed[sensor] = Failure(sensor, 1, t_s, f"no data for {t_s - last:.1f} s")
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

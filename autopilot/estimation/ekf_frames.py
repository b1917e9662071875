"""The EKF driven by HIL sensor frames (docs/estimation.md §9): frame validation with counted reasons, the
initialisation from the first frames, one prediction per frame and the updates the frame carries.

`EkfFrameFilter.step(frame)` returns True when the frame advanced the filter; `data` is None until initialised.
Geodetic fixes become NED about `home`; vehicle time is the frame's `time_usec`.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from autopilot.estimation.base import BARO, DVL, GPS, MAG
from autopilot.estimation.ekf import EkfData, coast, initialise, integrate, propagate_covariance
from autopilot.estimation.ekf_params import EkfModel
from autopilot.estimation.ekf_updates import (
    fuse_acoustic,
    fuse_dvl,
    fuse_gps_position,
    fuse_gps_velocity,
    fuse_mag,
    fuse_pressure,
)
from mav_bridge.hil import FIELDS_BARO, FIELDS_MAG, AcousticFix, GeodeticOrigin, GpsFix, SensorFrame

log = logging.getLogger(__name__)

LOG_EVERY_S = 5.0  # vehicle seconds between two log lines of the same rejection reason


def _finite(*values: float | np.ndarray) -> bool:
    """All finite (a sum is not finite iff a term is not, or it overflows: both are bad readings)."""
    return math.isfinite(sum(sum(v.tolist()) if isinstance(v, np.ndarray) else float(v) for v in values))


class EkfFrameFilter:
    """Frames in, filter state (`data`) out; rejections counted by reason in `rejected` (and logged). `excluded`:
    the sensors (MAG, BARO, GPS, DVL) the failure detector declared failed, left out (docs/faults.md §3)."""

    def __init__(self, model: EkfModel, home: GeodeticOrigin):
        self.model = model
        self.home = home
        self.reset()

    def reset(self) -> None:
        self.rejected: dict[str, int] = {}
        self.excluded: frozenset[str] = frozenset()
        self._logged_s: dict[str, float] = {}
        self.revision = 0  # counts covariance propagations and rejections: what the filter's status depends on
        self._restart()

    def _restart(self) -> None:
        """Forget the filter (not the counters): the next frames initialise it again."""
        self.data: EkfData | None = None
        self._t_last_s: float | None = None
        self._init_sum = np.zeros(6)
        self._init_n = 0
        self._frames = 0

    def reject(self, reason: str, t_s: float) -> None:
        """Count a rejection; log it at most once every LOG_EVERY_S of vehicle time per reason."""
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        self.revision += 1
        last = self._logged_s.get(reason)
        if last is None or t_s - last >= LOG_EVERY_S or t_s < last:
            self._logged_s[reason] = t_s
            log.warning("estimator: %s at t=%.3f s (%d so far)", reason, t_s, self.rejected[reason])

    def rejections(self) -> dict[str, int]:
        """Frame-level reasons plus each source's gate rejections ("<source>_gate")."""
        out = dict(self.rejected)
        if self.data is not None:
            out.update({f"{s}_gate": st.rejected for s, st in self.data.sources.items() if st.rejected})
        return out

    def step(self, frame: SensorFrame) -> bool:
        """Validate the frame, then initialise or predict and fuse. False if the frame was rejected (the
        filter is untouched) or the filter is still waiting for its initial fix."""
        t_s = frame.time_usec * 1e-6
        imu = frame.imu
        accel = np.asarray(imu.accel_frd, dtype=float)
        gyro = np.asarray(imu.gyro_frd, dtype=float)
        if not math.isfinite(t_s + sum(accel.tolist()) + sum(gyro.tolist())):  # as _finite, unrolled
            self.reject("imu_not_finite", t_s if np.isfinite(t_s) else -1.0)
            return False
        if self._t_last_s is not None and t_s <= self._t_last_s:
            if t_s >= self._t_last_s - self.model.params.time_reset_s:
                self.reject("time_not_increasing", t_s)
                return False
            self.reject("time_reset", t_s)  # the clock went back: a plant restart or a bad stamp before
            self._restart()
        mag = np.asarray(imu.mag_frd_gauss, dtype=float)
        excluded = self.excluded
        if MAG in excluded or imu.fields_updated & FIELDS_MAG != FIELDS_MAG:
            mag = None
        elif not math.isfinite(sum(mag.tolist())):
            self.reject("mag_not_finite", t_s)
            mag = None
        pressure = float(imu.abs_pressure_pa)
        if BARO in excluded or imu.fields_updated & FIELDS_BARO != FIELDS_BARO:
            pressure = None
        elif not (math.isfinite(pressure) and pressure > 0.0):
            self.reject("pressure_not_finite", t_s)
            pressure = None
        if self.data is None:
            self._t_last_s = t_s
            return self._try_initialise(frame, accel, gyro, mag, t_s)
        dt_s = t_s - self._t_last_s
        self._t_last_s = t_s
        if dt_s > self.model.params.max_dt_s:
            self.reject("time_gap", t_s)
            coast(self.model, self.data, dt_s, t_s)
        else:
            integrate(self.model, self.data, accel, gyro, dt_s, t_s)
        self._frames += 1
        has_fix = frame.gps is not None or frame.dvl is not None or frame.acoustic is not None
        if has_fix or self._frames % self.model.params.covariance_every_frames == 0:
            propagate_covariance(self.model, self.data)
            self.revision += 1
            self._fuse(frame, gyro, mag, pressure, t_s)
        return True

    def _fuse(self, frame: SensorFrame, gyro: np.ndarray, mag: np.ndarray | None, pressure: float | None,
              t_s: float) -> None:
        model, data = self.model, self.data
        if pressure is not None and not fuse_pressure(model, data, pressure):
            self.reject("pressure_gate", t_s)
        if mag is not None and not fuse_mag(model, data, mag):
            self.reject("mag_gate", t_s)
        gps = None if GPS in self.excluded else self._gps_ned(frame.gps, t_s)
        if gps is not None:
            antenna, vel, eph, epv = gps
            if not fuse_gps_position(model, data, antenna, eph, epv):
                self.reject("gps_pos_gate", t_s)
            if not fuse_gps_velocity(model, data, vel, eph, gyro):
                self.reject("gps_vel_gate", t_s)
        dvl = None if DVL in self.excluded else frame.dvl
        if dvl is not None and dvl.valid and not fuse_dvl(model, data, np.asarray(dvl.velocity_frd_m_s, float), gyro):
            self.reject("dvl_gate", t_s)
        fix = self._acoustic_ned(frame.acoustic, t_s)
        if fix is not None:
            p_ned, sig_h, sig_v, measured_s = fix
            fused = fuse_acoustic(model, data, p_ned, sig_h, sig_v, measured_s)
            if fused is None:
                self.reject("acoustic_too_old", t_s)
            elif not fused:
                self.reject("acoustic_gate", t_s)

    def _gps_ned(self, gps: GpsFix | None, t_s: float) -> tuple[np.ndarray, np.ndarray, float, float] | None:
        """(antenna NED m, velocity NED m/s, eph m, epv m) of a 3-D fix, None without one or if invalid."""
        if gps is None or not gps.has_fix:
            return None
        vel = np.asarray(gps.vel_ned_m_s, dtype=float)
        if not (_finite(gps.lat_deg, gps.lon_deg, gps.alt_m, vel) and gps.eph_m > 0.0 and gps.epv_m > 0.0):
            self.reject("gps_not_finite", t_s)
            return None
        return self.home.to_ned(gps.lat_deg, gps.lon_deg, gps.alt_m), vel, float(gps.eph_m), float(gps.epv_m)

    def _acoustic_ned(self, fix: AcousticFix | None, t_s: float) -> tuple[np.ndarray, float, float, float] | None:
        """(body-origin NED m, horizontal and vertical sigma m, measurement time s), None without a valid fix."""
        if fix is None:
            return None
        measured_s = fix.measured_usec * 1e-6
        if not (_finite(fix.lat_deg, fix.lon_deg, fix.alt_m) and fix.horiz_accuracy_m > 0.0
                and fix.vert_accuracy_m > 0.0 and measured_s <= t_s):
            self.reject("acoustic_invalid", t_s)
            return None
        return (self.home.to_ned(fix.lat_deg, fix.lon_deg, fix.alt_m), float(fix.horiz_accuracy_m),
                float(fix.vert_accuracy_m), measured_s)

    def _try_initialise(self, frame: SensorFrame, accel: np.ndarray, gyro: np.ndarray, mag: np.ndarray | None,
                        t_s: float) -> bool:
        """Average accel and mag over the first frames; start at the first position fix (GPS antenna moved to
        the body origin, or the acoustic fix) once init_frames frames are in (docs/estimation.md §8)."""
        imu = (accel, gyro)
        if mag is not None:
            self._init_sum += np.r_[accel, mag]
            self._init_n += 1
        if self._init_n < self.model.params.init_frames:
            return False
        mean = self._init_sum / self._init_n
        gps = self._gps_ned(frame.gps, t_s)
        fix = self._acoustic_ned(frame.acoustic, t_s)
        if gps is None and fix is None:
            return False
        if gps is not None:
            antenna, _, eph, epv = gps
            data = initialise(self.model, t_s, mean[:3], mean[3:], antenna, np.array([eph, eph, epv]) ** 2, imu)
            data.p -= data.rot @ self.model.gps_antenna_m
        else:
            p_ned, sig_h, sig_v, _ = fix
            data = initialise(self.model, t_s, mean[:3], mean[3:], p_ned, np.array([sig_h, sig_h, sig_v]) ** 2,
                              imu)
        self.data = data
        return True

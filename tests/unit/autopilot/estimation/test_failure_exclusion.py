"""The EkfEstimator with failed sensors on the plant's own sensor models (tests/support/sensor_frames.py): a
garbage magnetometer is found and left out (the heading held on the gyro), a GPS that stops is found and the filter
goes on dead reckoning; the failures appear in `EstimatorStatus.failures` (docs/faults.md §2.3, §3)."""

from __future__ import annotations

import dataclasses

import numpy as np

from autopilot.estimation.base import GPS, MAG
from tests.support.sensor_frames import run_estimator
from tests.unit.autopilot.estimation.test_ekf_estimator import DESC, HOVER_AIR, TURNING_AIR, att_err, between, pos_err


def test_garbage_magnetometer_is_found_and_left_out():
    rng = np.random.default_rng(5)

    def garbage(t: float, frame):
        if t < 4.0:
            return frame
        return dataclasses.replace(frame, imu=dataclasses.replace(frame.imu, mag_frd_gauss=rng.uniform(-1, 1, 3)))

    est, steps, _ = run_estimator(DESC, "sky", TURNING_AIR, seed=3, duration_s=7.0, edit=garbage)
    failures = steps[-1].estimate.status.failures
    assert [f.part for f in failures] == [MAG] and failures[0].t_s - 4.0 < 0.2  # > half of the 0.25 s window
    assert MAG in est.filter.excluded
    assert max(abs(att_err(s)[2]) for s in between(steps, 4.0, 7.0)) < 0.01  # the gyro holds the heading


def test_gps_stop_is_found_and_the_filter_dead_reckons():
    def stop(t: float, frame):
        return dataclasses.replace(frame, gps=None) if t >= 3.0 else frame

    est, steps, _ = run_estimator(DESC, "sky", HOVER_AIR, seed=1, duration_s=6.0, edit=stop)
    end = steps[-1].estimate
    assert [f.part for f in end.status.failures] == [GPS] and not end.gps_fix
    assert 3.4 < end.status.failures[0].t_s < 3.6  # 0.5 s after the last HIL_GPS
    assert np.linalg.norm(pos_err(steps[-1])) < 0.5  # 3 s of IMU, pressure and mag

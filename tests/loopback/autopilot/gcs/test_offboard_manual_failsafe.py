"""Offboard setpoints (masks, frames, global), attitude targets, manual control, and failsafes in vehicle time."""

from __future__ import annotations

import math
import time

import pytest

from autopilot.modes import navigation as nav
from autopilot.vehicle_api import AttitudeSetpoint, Setpoint
from avvms.bench.gcs_harness import Harness

NAN = math.nan


def _sp(h: Harness):
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        if h.vehicle.setpoint is not None:
            return h.vehicle.setpoint
        time.sleep(0.01)
    return None


def test_position_mask_as_mavsdk_sends(harness):
    harness.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x9F8, 1.0, 2.0, -3.0, 9, 9, 9, 9, 9, 9, 0.5, 9)
    sp = _sp(harness)
    assert isinstance(sp, Setpoint)
    assert sp.position_ned_m == pytest.approx((1.0, 2.0, -3.0)) and sp.yaw_rad == pytest.approx(0.5)
    assert all(math.isnan(v) for v in sp.velocity_ned_m_s + sp.acceleration_ned_m_s2) and math.isnan(sp.yaw_rate_rad_s)


def test_velocity_mask_body_frame_rotated_by_heading(harness):
    with harness.lock:
        harness.vehicle.yaw = math.pi / 2  # facing east
    time.sleep(0.05)
    mask = 0x1 | 0x2 | 0x4 | 0x40 | 0x80 | 0x100 | 0x400
    harness.mav.set_position_target_local_ned_send(0, 1, 1, 8, mask, 0, 0, 0, 1.0, 0.0, 0.0, 0, 0, 0, 0, 0.2)
    sp = _sp(harness)
    assert sp.velocity_ned_m_s == pytest.approx((0.0, 1.0, 0.0), abs=1e-6)  # body forward = east
    assert all(math.isnan(v) for v in sp.position_ned_m) and sp.yaw_rate_rad_s == pytest.approx(0.2)


def test_used_nan_rejected_previous_kept(harness):
    harness.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x9F8, NAN, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)
    time.sleep(0.2)
    assert harness.vehicle.setpoint is None and harness.server.offboard.rejected == 1


def test_global_int_converted_to_local(harness):
    home = harness.snap.home.geo
    lat = round((home.lat_deg + 1e-4) * 1e7)
    harness.mav.set_position_target_global_int_send(0, 1, 1, 6, 0x9F8, lat, round(home.lon_deg * 1e7), 4.0,
                                                    0, 0, 0, 0, 0, 0, 0, 0)
    sp = _sp(harness)
    assert sp.position_ned_m == pytest.approx((11.13, 0.0, -4.0), abs=0.02)


def test_attitude_target(harness):
    c = math.cos(0.25)
    harness.mav.set_attitude_target_send(0, 1, 1, 0x07, [c, 0, 0, math.sin(0.25)], 0, 0, 0, 0.6)
    sp = _sp(harness)
    assert isinstance(sp, AttitudeSetpoint) and sp.thrust == pytest.approx(0.6)
    assert sp.q_wxyz == pytest.approx((c, 0, 0, math.sin(0.25)), abs=1e-6)
    assert all(math.isnan(v) for v in sp.body_rates_rad_s)


def test_manual_control_only_in_manual_modes(harness):
    harness.mav.manual_control_send(1, 500, -1000, 250, 0, 0)
    time.sleep(0.2)
    assert harness.vehicle.sticks is None  # in HOLD
    harness.command(176, 1, 3, 0)  # POSCTL
    harness.mav.manual_control_send(1, 500, -1000, 250, 32767, 3)
    deadline = time.monotonic() + 1.0
    while harness.vehicle.sticks is None and time.monotonic() < deadline:
        time.sleep(0.01)
    s = harness.vehicle.sticks
    assert (s.forward, s.right, s.throttle, s.yaw, s.buttons) == (0.5, -1.0, 0.25, 0.0, 3)


def test_offboard_loss_falls_back_to_hold(harness):
    harness.command(400, 1, 0)
    harness.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x9F8, 0, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0)
    time.sleep(0.05)
    assert harness.command(176, 1, 6, 0)[0].result == 0
    text = harness.statustext(timeout=3.0)
    assert text is not None and "offboard setpoints lost" in text and "HOLD" in text
    assert harness.vehicle.mode == nav.HOLD


@pytest.mark.parametrize("speed", [1.0, 8.0])
def test_gcs_loss_fires_after_the_same_vehicle_time_at_any_speed(tmp_path, speed):
    h = Harness(tmp_path, speed=speed)
    try:
        h.params.set("COM_DL_LOSS_T", 2.0)
        h.params.set("NAV_DLL_ACT", 2)  # RTL
        with h.lock:
            h.vehicle.armed = True
        h.mav.heartbeat_send(6, 8, 0, 0, 0)  # one GCS heartbeat, then silence
        time.sleep(0.05)
        heard = h.server.last_gcs_heartbeat_s
        assert heard is not None
        text = h.statustext(vehicle_timeout_s=4.0)  # the loss fires 2 s of vehicle time after the heartbeat
        fired_at = h.snap.time_s
        assert text is not None and "GCS link lost" in text and "RTL" in text
        assert 2.0 <= fired_at - heard < 2.0 + 0.3 * speed  # within a few steps of 2 s of VEHICLE time
        assert h.vehicle.mode == nav.RTL
    finally:
        h.close()

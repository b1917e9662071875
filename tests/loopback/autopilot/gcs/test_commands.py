"""Commands over loopback: ACK timing and addressing, UNSUPPORTED, NaN/inf/out-of-range DENIED with STATUSTEXT,
wrong target ignored, COMMAND_INT, long actions (domain change) IN_PROGRESS then final, domain meanings."""

from __future__ import annotations

import math
import time

import pytest

from autopilot.modes import navigation as nav
from autopilot.modes.navigation import Domain, decode_custom_mode

NAN = math.nan


def test_arm_ack_within_half_second_addressed_to_requester(harness):
    ack, dt = harness.command(400, 1, 0)
    assert ack is not None and ack.result == 0
    assert dt < 0.5
    assert (ack.target_system, ack.target_component) == (245, 190)
    assert ack.get_srcSystem() == 1 and ack.get_srcComponent() == 1
    assert harness.vehicle.armed


def test_target_component_zero_accepted_wrong_target_ignored(harness):
    ack, _ = harness.command(400, 1, 0, target=(1, 0))
    assert ack is not None and ack.result == 0
    ack, _ = harness.command(400, 0, 0, target=(99, 1), timeout=0.8)
    assert ack is None and harness.vehicle.armed
    ack, _ = harness.command(400, 0, 0, target=(1, 42), timeout=0.8)
    assert ack is None and harness.vehicle.armed


def test_unknown_command_unsupported(harness):
    ack, _ = harness.command(31000, 1)
    assert ack.result == 3  # UNSUPPORTED


@pytest.mark.parametrize("params, needle", [
    ((1, NAN, NAN, NAN, NAN, NAN, NAN), "param1 (arm) is NaN"),
])
def test_nan_arm_denied_with_statustext(harness, params, needle):
    harness.drain()
    harness.mav.command_long_send(1, 1, 400, 0, NAN, *params[1:])
    ack = harness.wait("COMMAND_ACK", lambda m: m.command == 400)
    assert ack.result == 2
    assert needle in harness.statustext() and not harness.vehicle.armed


def test_inf_and_out_of_range_denied_naming_parameter(harness):
    harness.drain()
    harness.mav.command_long_send(1, 1, 178, 0, 1, math.inf, -1, 0, 0, 0, 0)
    ack = harness.wait("COMMAND_ACK", lambda m: m.command == 178)
    assert ack.result == 2
    assert "param2 (speed) is infinite" in harness.statustext()
    harness.mav.command_long_send(1, 1, 178, 0, 1, 500.0, -1, 0, 0, 0, 0)
    ack = harness.wait("COMMAND_ACK", lambda m: m.command == 178)
    assert ack.result == 2
    assert "param2 (speed) = 500" in harness.statustext()
    assert not any(c[0] == "change_speed" for c in harness.vehicle.calls)
    ack, _ = harness.command(178, 1, 3.0, -1)
    assert ack.result == 0 and harness.vehicle.speed == 3.0


def test_takeoff_nan_altitude_uses_mis_takeoff_alt(harness):
    harness.params.set("MIS_TAKEOFF_ALT", 4.0)
    harness.command(400, 1, 0)
    ack, _ = harness.command(22)  # all NaN, as MAVSDK sends for PX4
    assert ack.result == 0
    assert ("takeoff", 4.0) in harness.vehicle.calls
    assert harness.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 3900, 6.0) is not None


def test_takeoff_denied_while_driving_with_reason(harness):
    with harness.lock:
        harness.vehicle.domain = Domain.DRIVE
    harness.command(400, 1, 0)
    harness.drain()
    harness.mav.command_long_send(1, 1, 22, 0, *([NAN] * 6), 3.0)
    ack = harness.wait("COMMAND_ACK", lambda m: m.command == 22)
    assert ack.result == 2
    assert "take-off needs FLY" in harness.statustext()


def test_set_mode_names_as_pymavlink_decodes(harness):
    from pymavlink import mavutil
    for (main, sub), name in (((4, 4), "MISSION"), ((4, 5), "RTL"), ((3, 0), "POSCTL"), ((1, 0), "MANUAL"),
                              ((4, 3), "LOITER")):
        ack, _ = harness.command(176, 1, main, sub)
        assert ack.result == 0, name
        hb = harness.wait("HEARTBEAT", lambda m, n=name: mavutil.interpret_px4_mode(m.base_mode, m.custom_mode) == n)
        assert hb is not None, name
    ack, _ = harness.command(176, 1, 4, 0)  # MAVProxy's `mode 4`: main 4 without sub
    assert ack.result == 2
    ack, _ = harness.command(176, 0, 4, 3)  # no custom-mode flag
    assert ack.result == 2


def test_offboard_mode_needs_a_setpoint(harness):
    ack, _ = harness.command(176, 1, 6, 0)
    assert ack.result == 2
    harness.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x9F8, 1, 2, -3, 0, 0, 0, 0, 0, 0, 0, 0)
    time.sleep(0.05)
    ack, _ = harness.command(176, 1, 6, 0)
    assert ack.result == 0
    assert harness.wait("HEARTBEAT", lambda m: decode_custom_mode(m.custom_mode)[0] == 6) is not None


def test_domain_change_in_progress_then_accepted(harness):
    harness.drain()
    harness.mav.command_long_send(1, 1, 176, 0, 1, 4, 3, 3, NAN, NAN, NAN)  # FLY → SWIM, on water
    ack = harness.wait("COMMAND_ACK", lambda m: m.command == 176)
    assert ack.result == 2  # not on water: denied
    assert "SWIM needs the vehicle at or below the water surface" in harness.statustext()
    with harness.lock:
        harness.vehicle.submerged_fraction = 0.9
    harness.drain()
    t0 = time.monotonic()
    harness.mav.command_long_send(1, 1, 176, 0, 1, 4, 3, 3, NAN, NAN, NAN)
    first = harness.wait("COMMAND_ACK", lambda m: m.command == 176)
    assert first.result == 5 and time.monotonic() - t0 < 0.5  # IN_PROGRESS
    final = harness.wait("COMMAND_ACK", lambda m: m.command == 176 and m.result != 5, 4.0)
    assert final.result == 0 and harness.vehicle.domain == Domain.SWIM
    assert harness.wait("HEARTBEAT", lambda m: m.type == 12) is not None


def test_drive_needs_ground_contact(harness):
    with harness.lock:
        harness.vehicle.armed = True
        harness.vehicle.pos = [0.0, 0.0, -3.0]
    ack, _ = harness.command(176, 1, 4, 3, 1)
    assert ack.result == 2
    assert "leaving FLY needs the vehicle landed" in harness.statustext()
    with harness.lock:
        harness.vehicle.pos = [0.0, 0.0, 0.0]
    ack, _ = harness.command(176, 1, 4, 3, 1, timeout=3.0)
    assert ack.result == 0 and harness.vehicle.domain == Domain.DRIVE


def test_command_int_reposition_global_relative(harness):
    harness.command(400, 1, 0)
    harness.drain()
    home = harness.snap.home.geo
    lat = round((home.lat_deg + 1e-4) * 1e7)  # ~11.1 m north
    harness.mav.command_int_send(1, 1, 6, 192, 0, 0, -1, 1, NAN, NAN, lat, round(home.lon_deg * 1e7), 5.0)
    ack = harness.wait("COMMAND_ACK", lambda m: m.command == 192)
    assert ack.result == 0
    target = next(c[1] for c in harness.vehicle.calls if c[0] == "reposition")
    assert target.position_ned_m[0] == pytest.approx(11.13, abs=0.02)
    assert target.position_ned_m[2] == pytest.approx(-5.0, abs=1e-6)


def test_ee_pose_and_reboot(harness):
    ack, _ = harness.command(46100, 0.1, 0.2, 0.3, 2.0, 0.5, 0.0, 0.4)
    assert ack.result == 0
    pos, rpy = harness.vehicle.ee_target
    assert pos == pytest.approx((0.5, 0.0, 0.4), abs=1e-6) and rpy == pytest.approx((0.1, 0.2, 0.3), abs=1e-6)
    ack, _ = harness.command(46100, 0.1, 0.2, 0.3, 2.0, NAN, 0.0, 0.4)
    assert ack.result == 2
    harness.command(400, 1, 0)
    ack, _ = harness.command(246, 1)
    assert ack.result == 2  # armed
    harness.command(400, 0, 0)
    ack, _ = harness.command(246, 1)
    assert ack.result == 0 and ("reboot",) in harness.vehicle.calls


def test_arm_denied_when_prearm_fails_force_disarm(harness):
    from autopilot.vehicle_api import SensorHealth
    with harness.lock:
        harness.vehicle.health = SensorHealth(prearm=False)
    ack, _ = harness.command(400, 1, 0)
    assert ack.result == 2 and not harness.vehicle.armed
    with harness.lock:
        harness.vehicle.health = SensorHealth()
        harness.vehicle.armed = True
        harness.vehicle.pos = [0.0, 0.0, -5.0]
    ack, _ = harness.command(400, 0, 0)
    assert ack.result == 2 and harness.vehicle.armed  # in the air
    ack, _ = harness.command(400, 0, 21196)  # MAVSDK kill() / arm_force()
    assert ack.result == 0 and not harness.vehicle.armed


def test_mission_start_without_mission_denied(harness):
    ack, _ = harness.command(300, 0, 0)
    assert ack.result == 2


def test_modes_table_sanity():
    assert nav.mode_available(nav.TAKEOFF, Domain.DRIVE) is not None
    assert nav.mode_available(nav.RTL, Domain.SWIM) is None

"""HEARTBEAT content and triggers, telemetry streams, SET_MESSAGE_INTERVAL and REQUEST_MESSAGE over loopback."""

from __future__ import annotations

import math
import time

from pymavlink import mavutil

from autopilot.modes.navigation import Domain, decode_custom_mode


def test_heartbeat_identity_and_mode(harness):
    hb = harness.wait("HEARTBEAT")
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.autopilot == 12 and hb.type == 13  # PX4 claim, HEXAROTOR in FLY
    assert hb.base_mode & 1 and not hb.base_mode & 128
    assert decode_custom_mode(hb.custom_mode) == (4, 3, int(Domain.FLY))
    assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "LOITER"


def test_heartbeat_sent_at_once_on_arm(harness):
    harness.wait("HEARTBEAT")  # just after a periodic one: the next periodic is ~1 s away
    t0 = time.monotonic()
    harness.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    hb = harness.wait("HEARTBEAT", lambda m: m.base_mode & 128, 2.0)
    assert hb is not None and time.monotonic() - t0 < 0.5


def test_heartbeat_type_follows_domain(harness):
    with harness.lock:
        harness.vehicle.domain = Domain.SWIM
    assert harness.wait("HEARTBEAT", lambda m: m.type == 12) is not None  # SUBMARINE
    with harness.lock:
        harness.vehicle.domain = Domain.DRIVE
    hb = harness.wait("HEARTBEAT", lambda m: m.type == 10)  # GROUND_ROVER
    assert decode_custom_mode(hb.custom_mode)[2] == int(Domain.DRIVE)


def test_streams_present_with_consistent_values(harness):
    with harness.lock:
        harness.vehicle.pos = [3.0, -2.0, -5.0]
    gpi = harness.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 4000)
    assert abs(gpi.relative_alt - 5000) < 10 and abs(gpi.alt - 493000) < 10
    assert gpi.lat > 473977420  # north of home
    lpn = harness.wait("LOCAL_POSITION_NED")
    assert (round(lpn.x, 3), round(lpn.y, 3), round(lpn.z, 3)) == (3.0, -2.0, -5.0)
    wanted = {"ATTITUDE", "ATTITUDE_QUATERNION", "SYS_STATUS", "BATTERY_STATUS", "EXTENDED_SYS_STATE",
              "GPS_RAW_INT", "VFR_HUD", "HOME_POSITION", "MISSION_CURRENT", "CURRENT_MODE",
              "AVVMS_JOINT_STATE", "AVVMS_DRIVE_STATE", "AVVMS_END_EFFECTOR", "AVVMS_DOMAIN_STATUS"}
    seen: set[str] = set()
    expired = harness.vehicle_timer(3.0)  # the slowest default streams run at 0.5 Hz of vehicle time
    while not wanted <= seen and not expired():
        m = harness.client.recv_match(blocking=True, timeout=0.1)
        if m is not None:
            seen.add(m.get_type())
    assert wanted <= seen, wanted - seen
    ss = harness.wait("SYS_STATUS")
    assert ss.onboard_control_sensors_health & 0x10000000  # PREARM_CHECK healthy
    assert ss.onboard_control_sensors_health & 0x20  # GPS healthy in the air


def test_sys_status_underwater_reports_local_position_not_gps(harness):
    from autopilot.vehicle_api import SensorHealth
    with harness.lock:
        harness.vehicle.health = SensorHealth(gps=False, local_position=True)
    ss = harness.wait("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & 0x20)
    assert ss.onboard_control_sensors_present & 0x20  # the receiver is there, without fix
    assert ss.onboard_control_sensors_health & 0x80 and ss.onboard_control_sensors_present & 0x80
    gps = harness.wait("GPS_RAW_INT", lambda m: m.fix_type == 0)
    assert gps is not None


def _rate(harness, kind: str, window: float = 1.5) -> float:
    harness.drain()
    t0, n = time.monotonic(), 0
    while time.monotonic() - t0 < window:
        if harness.client.recv_match(type=kind, blocking=True, timeout=0.1) is not None:
            n += 1
    return n / window


def test_set_message_interval_changes_rate_and_stops(harness):
    ack, _ = harness.command(511, 24, 100000)  # GPS_RAW_INT at 10 Hz
    assert ack.result == 0
    assert _rate(harness, "GPS_RAW_INT") > 5.0
    ack, _ = harness.command(511, 24, -1)
    assert ack.result == 0
    assert _rate(harness, "GPS_RAW_INT", 1.2) == 0.0
    ack, _ = harness.command(511, 24, 0)  # back to the default 1 Hz
    assert ack.result == 0 and harness.wait("GPS_RAW_INT", timeout=2.5) is not None
    ack, _ = harness.command(511, 9999, 1000)
    assert ack.result == 2  # not a streamed message


def test_request_message_ack_then_message(harness):
    ack, _ = harness.command(512, 148)
    assert ack.result == 0
    av = harness.wait("AUTOPILOT_VERSION")
    for bit in (4, 8, 16, 128, 8192):
        assert av.capabilities & bit, bit
    assert not av.capabilities & 32  # no FTP claimed
    ack, _ = harness.command(512, 435)  # all available modes of the current domain (FLY: 8)
    assert ack.result == 0
    modes = [harness.wait("AVAILABLE_MODES") for _ in range(8)]
    assert all(m is not None for m in modes)
    assert {m.mode_name for m in modes} >= {"Hold", "Mission", "Takeoff", "Land", "Return", "Offboard"}
    assert modes[0].number_modes == 8
    ack, _ = harness.command(410)
    assert ack.result == 0 and harness.wait("HOME_POSITION", timeout=1.0) is not None


def test_available_modes_depend_on_domain_and_monitor_bumps(harness):
    mon0 = harness.wait("AVAILABLE_MODES_MONITOR", timeout=5.0)
    with harness.lock:
        harness.vehicle.domain = Domain.DRIVE
    mon1 = harness.wait("AVAILABLE_MODES_MONITOR", lambda m: m.seq != mon0.seq, timeout=5.0)
    assert mon1.seq == (mon0.seq + 1) % 256
    ack, _ = harness.command(512, 435)
    modes = [harness.wait("AVAILABLE_MODES") for _ in range(6)]
    names = {m.mode_name for m in modes}
    assert "Takeoff" not in names and "Land" not in names and modes[0].number_modes == 6
    assert all(decode_custom_mode(m.custom_mode)[2] == 1 for m in modes)


def test_ping_answered(harness):
    harness.drain()
    harness.mav.ping_send(123456, 7, 0, 0)
    pong = harness.wait("PING", lambda m: m.seq == 7, 1.0)
    assert pong.time_usec == 123456 and pong.target_system == 245 and pong.target_component == 190
    assert not math.isnan(pong.time_usec)

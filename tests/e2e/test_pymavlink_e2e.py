"""pymavlink against the real sitl + autopilot: identity and every telemetry stream of issue 4 item 1,
commands (arm, domain change IN_PROGRESS → ACCEPTED, take-off denied while driving), the edges (NaN, bad
parameters, unknown command, wrong target, PARAM_SET of an unknown name, a mission with a hole) and the
`.tlog` read back by pymavlink's mavlogdump.py. Tests run in file order on one vehicle (DRIVE start); every wait
for the vehicle to do something counts vehicle time (`time_boot_ms`), replies to a request wait on the wall clock."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from autopilot.modes.navigation import decode_custom_mode
from autopilot.vehicle_api import EARTH_RADIUS_M
from tests.support.processes import REPO_ROOT, subprocess_env
from tests.support.vehicle_time import VehicleClock

ORIGIN_LAT, ORIGIN_LON = 47.397742, 8.545594
STREAMS = ("SYS_STATUS", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
           "GPS_RAW_INT", "BATTERY_STATUS", "EXTENDED_SYS_STATE", "HOME_POSITION", "VFR_HUD", "AVVMS_JOINT_STATE",
           "AVVMS_END_EFFECTOR", "AVVMS_DRIVE_STATE", "AVVMS_DOMAIN_STATUS")
GPS_BIT = 32  # MAV_SYS_STATUS_SENSOR_GPS


@pytest.fixture
def clock(gcs) -> Iterator[VehicleClock]:
    """The vehicle clock on the test's GCS link."""
    c = VehicleClock(gcs.conn)
    yield c
    c.close()


def _heartbeat(clock: VehicleClock, cond, vehicle_timeout_s: float):
    """The autopilot's next HEARTBEAT for which `cond(msg)` holds, or None after that much vehicle time."""
    return clock.wait_msg("HEARTBEAT", lambda m: m.get_srcSystem() == 1 and cond(m), vehicle_timeout_s)


def test_identity_and_every_stream(gcs, clock):
    hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    assert hb.autopilot == 12 and hb.type == 10  # PX4, ground rover while driving
    assert decode_custom_mode(hb.custom_mode)[2] == 1  # DRIVE in the low bits
    got = {}
    while len(got) < len(STREAMS):
        m = clock.wait_msg(list(set(STREAMS) - set(got)), vehicle_timeout_s=10.0)
        assert m is not None, f"missing streams: {set(STREAMS) - set(got)}"
        got[m.get_type()] = m
    # the plant starts on the plateau at NED (-6, 0): latitude 6 m south of the world origin
    lat = ORIGIN_LAT - math.degrees(6.0 / EARTH_RADIUS_M)
    assert abs(got["GLOBAL_POSITION_INT"].lat / 1e7 - lat) < 2e-7
    assert abs(got["GLOBAL_POSITION_INT"].lon / 1e7 - ORIGIN_LON) < 2e-7
    assert abs(got["LOCAL_POSITION_NED"].x + 6.0) < 0.05
    s = got["SYS_STATUS"]
    assert s.onboard_control_sensors_present & GPS_BIT and s.onboard_control_sensors_health & GPS_BIT
    assert got["GPS_RAW_INT"].fix_type >= 3
    assert got["EXTENDED_SYS_STATE"].landed_state == 1
    assert got["AVVMS_DOMAIN_STATUS"].domain == 1
    assert abs(got["HOME_POSITION"].x + 6.0) < 0.05  # home = where the vehicle started
    gcs.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)  # REQUEST_MESSAGE AUTOPILOT_VERSION
    assert gcs.wait("AUTOPILOT_VERSION", timeout_s=5.0).capabilities & 0x4  # MISSION_INT


def test_take_off_while_driving_is_denied_with_the_reason(gcs, clock):
    ack = gcs.command_ack(22, 0, 0, 0, math.nan, math.nan, math.nan, 2.0)
    assert ack.result == 2
    assert any("FLY" in t for t in clock.statustexts(1.0))


def test_set_home_and_get_home_position(gcs):
    lat = ORIGIN_LAT - math.degrees(5.0 / EARTH_RADIUS_M)  # 1 m north of the start
    gcs.drain()  # COMMAND_INT: a float32 COMMAND_LONG latitude would be ~0.4 m coarse
    gcs.mav.command_int_send(1, 1, 0, 179, 0, 0, 0, 0, 0, 0, round(lat * 1e7), round(ORIGIN_LON * 1e7), 488.0)
    assert gcs.wait("COMMAND_ACK", lambda m: m.command == 179, timeout_s=3.0).result == 0
    gcs.mav.command_long_send(1, 1, 410, 0, 0, 0, 0, 0, 0, 0, 0)  # GET_HOME_POSITION (ACK not awaited)
    assert gcs.wait("HOME_POSITION", lambda m: abs(m.x + 5.0) < 0.01, timeout_s=3.0) is not None
    assert gcs.command_ack(179, 1).result == 0  # back to the current position
    assert gcs.wait("HOME_POSITION", lambda m: abs(m.x + 6.0) < 0.05, timeout_s=3.0) is not None


def test_end_effector_pose_needs_swim(gcs, clock):
    ack = gcs.command_ack(46100, 0, 0, 0, 2.0, -5.5, 0.0, 0.5)
    assert ack.result == 2
    assert any("SWIM" in t for t in clock.statustexts(1.0))


def test_edges_nan_unknown_wrong_target(gcs, clock):
    ack = gcs.command_ack(176, 1, math.nan, 3)  # DO_SET_MODE without a main mode
    assert ack.result == 2
    assert any("main mode" in t for t in clock.statustexts(1.0))
    assert gcs.command_ack(192, math.inf, 0, 0, 0, 47.0, 8.0, 500.0).result == 2  # DO_REPOSITION, inf speed
    assert gcs.command_ack(31999).result == 3  # unknown command: UNSUPPORTED
    assert clock.command(400, 1, target=(7, 1), vehicle_timeout_s=1.5) is None  # another system's: no answer
    assert gcs.command_ack(512, 242, target=(1, 0)).result == 0  # component 0 = any: answered


def test_param_set_unknown_and_out_of_range(gcs):
    gcs.drain()
    gcs.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, 9)
    assert gcs.wait("PARAM_ERROR", timeout_s=3.0) is not None
    gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 1e6, 9)
    echo = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT", timeout_s=3.0)
    assert echo.param_value == 2.5  # refused, value kept
    gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 2.0, 9)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT", timeout_s=3.0).param_value == 2.0


def test_mission_with_a_hole_is_re_requested(gcs):
    lat, lon = 473976881, 85455940
    gcs.drain()
    gcs.mav.mission_count_send(1, 1, 3, 0)
    assert gcs.wait("MISSION_REQUEST_INT", timeout_s=3.0).seq == 0
    for seq in (0, 2):  # item 1 skipped
        gcs.mav.mission_item_int_send(1, 1, seq, 6, 16, 0, 1, 0, 0, 0, math.nan, lat + 10 * seq, lon, 0.0, 0)
    again = gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq != 0, timeout_s=3.0)
    assert again.seq == 1
    for seq in (1, 2):
        gcs.mav.mission_item_int_send(1, 1, seq, 6, 16, 0, 1, 0, 0, 0, math.nan, lat + 10 * seq, lon, 0.0, 0)
        if seq == 1:
            assert gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 2, timeout_s=3.0) is not None
    assert gcs.wait("MISSION_ACK", timeout_s=3.0).type == 0


def test_domain_guard_refuses_swim_on_land(gcs, clock):
    assert gcs.command_ack(176, 1, 4, 3, 3).result == 2
    assert any("SWIM needs" in t for t in clock.statustexts(1.0))


def test_mission_item_impossible_in_the_domain_pauses_the_mission(gcs, clock):
    gcs.drain()
    gcs.mav.mission_count_send(1, 1, 1, 0)
    assert gcs.wait("MISSION_REQUEST_INT", timeout_s=3.0).seq == 0
    gcs.mav.mission_item_int_send(1, 1, 0, 6, 22, 1, 1, 0, 0, 0, math.nan, 0, 0, 2.0, 0)  # take-off while driving
    assert gcs.wait("MISSION_ACK", timeout_s=3.0).type == 0
    assert gcs.command_ack(400, 1).result == 0
    assert gcs.command_ack(300, 0, 0).result == 0
    texts = clock.statustexts(2.0)
    assert any(t.startswith("Mission paused at item 0") and "FLY" in t for t in texts), texts
    assert clock.wait_msg("MISSION_CURRENT", lambda m: m.mission_state == 4, vehicle_timeout_s=3.0)  # PAUSED
    assert gcs.command_ack(176, 1, 4, 3).result == 0
    assert gcs.command_ack(400, 0).result == 0


def test_posctl_sticks_drive_the_rover(gcs, clock):
    assert gcs.command_ack(400, 1).result == 0
    assert gcs.command_ack(176, 1, 3, 0).result == 0  # POSCTL
    x0 = gcs.wait("LOCAL_POSITION_NED").x
    clock.run_for(3.0, lambda: gcs.mav.manual_control_send(1, 500, 0, 500, 0, 0))  # 20 Hz: half stick forward
    gcs.drain()
    x1 = gcs.wait("LOCAL_POSITION_NED").x
    assert x1 - x0 > 0.3  # drove north (heading 0)
    assert gcs.command_ack(176, 1, 4, 3).result == 0  # HOLD: stops
    clock.wait_s(1.5)
    gcs.drain()
    v = gcs.wait("LOCAL_POSITION_NED")
    assert abs(v.vx) < 0.15


def test_attitude_target_denied_while_driving(gcs):
    """SET_ATTITUDE_TARGET has no meaning for the rover: refused with a STATUSTEXT, and it does not enable OFFBOARD."""
    gcs.drain()
    for _ in range(10):
        gcs.mav.set_attitude_target_send(0, 1, 1, 0b111, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.5)
        time.sleep(0.05)
    assert gcs.wait("STATUSTEXT", lambda m: "SET_ATTITUDE_TARGET denied in DRIVE" in m.text, timeout_s=3.0)
    ack = gcs.command_ack(176, 1, 6, 0)  # OFFBOARD without an accepted set-point
    assert ack is not None and ack.result != 0


def test_change_speed_then_reposition_while_driving(gcs, clock):
    assert gcs.command_ack(178, 1, 0.3).result == 0  # DO_CHANGE_SPEED 0.3 m/s
    gcs.drain()
    p = gcs.wait("LOCAL_POSITION_NED")
    lat = ORIGIN_LAT + math.degrees((p.x + 0.6) / EARTH_RADIUS_M)
    gcs.mav.command_int_send(1, 1, 0, 192, 0, 0, -1, 1, 0, math.nan, round(lat * 1e7), round(ORIGIN_LON * 1e7),
                             math.nan)  # DO_REPOSITION 0.6 m north, default speed, altitude kept
    assert gcs.wait("COMMAND_ACK", lambda m: m.command == 192, timeout_s=3.0).result == 0
    track = clock.collect("LOCAL_POSITION_NED", 8.0) or [p]
    speeds, last = [math.hypot(m.vx, m.vy) for m in track], track[-1]
    assert abs(last.x - (p.x + 0.6)) < 0.1 and abs(last.y - p.y) < 0.1
    assert 0.1 < max(speeds) < 0.3 * 1.25  # peak of the move at the commanded speed (tracking overshoot allowed)


def test_arm_and_domain_change_in_progress_then_accepted(gcs, clock):
    assert gcs.command_ack(400, 1).result == 0
    assert _heartbeat(clock, lambda m: m.base_mode & 128, 3.0)
    gcs.drain()
    gcs.mav.command_long_send(1, 1, 176, 0, 1, 4, 3, 2, 0, 0, 0)  # HOLD, domain FLY
    first = gcs.wait("COMMAND_ACK", lambda m: m.command == 176, timeout_s=2.0)
    assert first.result == 5  # IN_PROGRESS
    final = clock.wait_msg("COMMAND_ACK", lambda m: m.command == 176 and m.result != 5, vehicle_timeout_s=20.0)
    assert final.result == 0
    hb = _heartbeat(clock, lambda m: decode_custom_mode(m.custom_mode)[2] == 2, 3.0)
    assert hb is not None and hb.type == 13  # a hexarotor now
    assert clock.wait_msg("AVVMS_DOMAIN_STATUS", lambda m: m.domain == 2, vehicle_timeout_s=3.0)
    assert gcs.command_ack(400, 0).result == 0  # on the ground: disarm allowed


def test_offboard_setpoint_loss_holds(gcs, clock):
    assert gcs.command_ack(400, 1).result == 0
    p = gcs.wait("LOCAL_POSITION_NED")
    mask = 0b0000_1111_1111_1000  # position only (velocity, acceleration, yaw, yaw rate ignored)

    def stream(seconds: float) -> None:  # at 20 Hz for `seconds` of vehicle time
        clock.run_for(seconds, lambda: gcs.mav.set_position_target_local_ned_send(
            0, 1, 1, 1, mask, p.x, p.y, p.z - 1.0, 0, 0, 0, 0, 0, 0, 0, 0))
    stream(0.5)
    assert gcs.command_ack(176, 1, 6, 0).result == 0  # OFFBOARD
    stream(4.0)
    gcs.drain()
    assert gcs.wait("LOCAL_POSITION_NED").z < p.z - 0.7  # climbed toward the setpoint
    hb = _heartbeat(clock, lambda m: decode_custom_mode(m.custom_mode)[:2] == (4, 3), 5.0)  # HOLD after COM_OF_LOSS_T
    assert hb is not None
    assert gcs.command_ack(21).result == 0  # land (disarms on the ground)
    assert _heartbeat(clock, lambda m: not m.base_mode & 128, 30.0)


def test_gcs_heartbeat_loss_failsafe_in_vehicle_time(gcs, clock):
    """Armed only once a GCS heartbeat was seen (PX4): a GCS that stops sending triggers NAV_DLL_ACT (return)."""
    for name, value in ((b"COM_DL_LOSS_T", 1.0), (b"RTL_RETURN_ALT", 1.0)):
        gcs.mav.param_set_send(1, 1, name, value, 9)
        assert gcs.wait("PARAM_VALUE", lambda m, n=name: m.param_id == n.decode(), timeout_s=3.0).param_value == value
    assert gcs.command_ack(400, 1).result == 0
    for _ in range(10):
        gcs.mav.heartbeat_send(6, 8, 0, 0, 0)  # MAV_TYPE_GCS
        time.sleep(0.1)
    texts = clock.statustexts(4.0)
    assert any("GCS" in t or "link" in t.lower() for t in texts), texts
    hb = _heartbeat(clock, lambda m: decode_custom_mode(m.custom_mode)[:2] == (4, 5), 5.0)
    assert hb is not None  # AUTO.RTL
    assert _heartbeat(clock, lambda m: not m.base_mode & 128, 30.0)


def test_tlog_read_by_mavlogdump(drive_stack):
    drive_stack.stop()  # flushes the .tlog
    tlog = drive_stack.log_dir / "ap" / "autopilot.tlog"
    out = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types",
                          "HEARTBEAT,COMMAND_LONG,COMMAND_ACK", str(tlog)], capture_output=True, text=True,
                         env=subprocess_env(), cwd=REPO_ROOT, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "COMMAND_LONG" in out.stdout and "COMMAND_ACK" in out.stdout  # received and sent
    assert "HEARTBEAT" in out.stdout

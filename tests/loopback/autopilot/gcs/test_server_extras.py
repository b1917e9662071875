"""Server-level behaviours: per-link stream intervals, heartbeat on a new peer, battery failsafe, set home,
standard-mode command, long STATUSTEXT chunking, malformed input."""

from __future__ import annotations

import math
import socket
import time

import pytest
from pymavlink import mavutil

from autopilot.modes import navigation as nav
from avvms.bench.gcs_harness import Harness


def _count(conn, kind: str, window: float) -> int:
    t0, n = time.monotonic(), 0
    while time.monotonic() - t0 < window:
        if conn.recv_match(type=kind, blocking=True, timeout=0.05) is not None:
            n += 1
    return n


def test_set_message_interval_is_per_link(tmp_path):
    h = Harness(tmp_path, second_link=True)
    other = mavutil.mavlink_connection(f"udpin:127.0.0.1:{h.second_port}", source_system=246, source_component=190)
    try:
        assert other.recv_match(type="HEARTBEAT", blocking=True, timeout=3.0) is not None
        ack, _ = h.command(511, 30, -1)  # stop ATTITUDE on the first link only
        assert ack.result == 0
        h.drain()
        while other.recv_msg() is not None:
            pass
        assert _count(h.client, "ATTITUDE", 0.6) == 0
        assert _count(other, "ATTITUDE", 0.6) >= 4
    finally:
        other.close()
        h.close()


def test_new_peer_gets_an_immediate_heartbeat(harness):
    harness.wait("HEARTBEAT")
    harness.drain()
    harness.mav.srcSystem = 200  # a second GCS behind the same socket (e.g. a router)
    t0 = time.monotonic()
    harness.mav.heartbeat_send(6, 8, 0, 0, 0)
    hb = harness.wait("HEARTBEAT", timeout=1.0)
    assert hb is not None and time.monotonic() - t0 < 0.5


def test_battery_critical_triggers_rtl_with_statustext(harness):
    harness.command(400, 1, 0)
    harness.drain()
    with harness.lock:
        harness.vehicle.battery_remaining = 0.05
    text = harness.statustext()
    assert "battery critical" in text and "RTL" in text
    assert harness.vehicle.mode == nav.RTL
    bs = harness.wait("BATTERY_STATUS")
    assert bs.battery_remaining == 5 and bs.charge_state == 3  # CRITICAL


def test_set_home_command_int_and_home_position(harness):
    home = harness.snap.home.geo
    harness.drain()
    harness.mav.command_int_send(1, 1, 0, 179, 0, 0, 0, math.nan, math.nan, math.nan,
                                 round((home.lat_deg + 1e-4) * 1e7), round(home.lon_deg * 1e7), 490.0)
    ack = harness.wait("COMMAND_ACK", lambda m: m.command == 179)
    assert ack.result == 0
    hp = harness.wait("HOME_POSITION", lambda m: m.latitude > round(home.lat_deg * 1e7) + 500, 4.0)
    assert hp is not None and hp.altitude == 490000 and hp.x == pytest.approx(11.13, abs=0.02)
    assert hp.z == pytest.approx(-2.0, abs=1e-3)


def test_standard_mode_command(harness):
    ack, _ = harness.command(262, 5)  # SAFE_RECOVERY → RTL
    assert ack.result == 0 and harness.vehicle.mode == nav.RTL
    ack, _ = harness.command(262, 3)  # CRUISE: not ours
    assert ack.result == 4  # FAILED, as the standard-modes spec asks


def test_long_statustext_chunked(harness):
    harness.drain()
    text = "x" * 120
    harness.server.statustext(4, text)
    assert harness.statustext() == text


def test_garbage_datagrams_do_not_break_the_server(harness):
    server_addr = harness.server.dispatcher.links[0].conn.port.getsockname()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for payload in (b"\xfd\xff\x00", b"\x00" * 300, bytes(range(256)),
                        b"\xfd\x09\x00\x00\x00\xff\xbe\x4c\x00\x00junkjunkjunk"):
            s.sendto(payload, server_addr)
    time.sleep(0.1)
    ack, _ = harness.command(400, 1, 0)  # a bogus length-255 header must not swallow the next packets
    assert ack is not None and ack.result == 0 and harness.thread.is_alive()


def test_current_mode_sent_on_change(harness):
    from autopilot.modes.navigation import decode_custom_mode
    harness.wait("CURRENT_MODE", timeout=3.0)  # just after a periodic one (0.5 Hz)
    harness.drain()
    t0 = time.monotonic()
    harness.mav.command_long_send(1, 1, 176, 0, 1, 4, 5, math.nan, math.nan, math.nan, math.nan)
    cm = harness.wait("CURRENT_MODE", lambda m: decode_custom_mode(m.custom_mode)[:2] == (4, 5), 2.0)
    assert cm is not None and time.monotonic() - t0 < 0.5 and cm.standard_mode == 5  # SAFE_RECOVERY


def test_non_finite_snapshot_does_not_crash_step(caplog):
    from dataclasses import replace

    from autopilot.gcs.dispatcher import LinkSpec
    from autopilot.gcs.server import GcsServer
    from autopilot.mission.store import MissionStore
    from autopilot.params.store import ParamStore, default_specs
    from avvms.bench.kinematic_vehicle import KinematicVehicle
    from avvms.ports import free_udp_port

    params, missions = ParamStore(default_specs()), MissionStore()
    vehicle = KinematicVehicle(params, missions)
    with GcsServer(vehicle, [LinkSpec("a", f"udpout://127.0.0.1:{free_udp_port()}")], params, missions) as server:
        for _ in range(300):  # 3 s of vehicle time: every stream comes due
            snap = replace(vehicle.step(0.01), position_ned_m=(math.nan, 0.0, math.inf), q_wxyz=(math.nan,) * 4)
            server.step(snap)
    assert "GLOBAL_POSITION_INT not sent" in caplog.text

"""The real `avvms bridge` process fed by a real pymavlink sender, read by a Zenoh session in the test process."""

from __future__ import annotations

import json
import math
import re
import struct
import time

import numpy as np
import zenoh
from zenoh import ext

from tests.loopback.mav_bridge.conftest import BridgeProcess, Collector, Sender, client_session, send_heartbeat, warm_up

S45 = math.sqrt(0.5)


def alive_keys(session: zenoh.Session, key_expr: str, expected: int, timeout: float = 5.0) -> list[str]:
    """Liveliness tokens matching `key_expr`, polled until `expected` of them exist (they follow the heartbeat)."""
    deadline = time.monotonic() + timeout
    while True:
        keys = sorted(str(r.ok.key_expr) for r in session.liveliness().get(key_expr, timeout=1.0) if r.ok)
        if len(keys) >= expected or time.monotonic() > deadline:
            return keys
        time.sleep(0.05)


def test_every_stream_arrives_with_its_content(bridge, sender, session):
    c = Collector(session, "avvms/**")
    warm_up(sender, c)
    mav = sender.mav(1)
    mav.local_position_ned_send(1000, 1.0, 2.0, -3.0, 0.5, -0.5, 0.25)
    mav.attitude_quaternion_send(1004, S45, 0.0, 0.0, S45, 0.1, -0.2, 0.3)  # yaw 90 deg
    mav.avvms_joint_state_send(2_000_000, [0.1 * i for i in range(6)], [0.01] * 6, [1.5] * 6)
    mav.avvms_end_effector_send(2_000_000, [0.5, 0.0, -1.0], [1, 0, 0, 0], [0.1, 0, 0], [0, 0, 0.2])
    mav.avvms_drive_state_send(2_000_000, [0.0, math.pi / 2] * 3, [100.0] * 6, [5.0] * 6, [1, 2, 3, 1, 2, 3])
    mav.statustext_send(4, b"bevel servo 3 slow")
    mav.extended_sys_state_send(0, 2)  # IN_AIR
    mav.mission_current_send(3, 6, 3)  # seq 3 of 6, ACTIVE
    mav.avvms_domain_status_send(2_000_000, 2, 3, 1, 0.25)  # FLY -> SWIM in progress
    mav.battery_status_send(0, 1, 3, 2500, [4000] * 4 + [65535] * 6, 1500, -1, -1, 77)
    mav.sys_status_send(0b111, 0b111, 0b011, 250, 16000, 1500, 77, 0, 0, 0, 0, 0, 0)  # 1<<2 (mag) unhealthy
    send_heartbeat(mav, custom_mode=3 << 24 | 4 << 16 | 2 << 8, armed=True)  # AUTO.LOITER
    assert c.wait_for(lambda: all(c.of(f"avvms/1/{s}") for s in ("pose", "joints", "ee", "drives", "statustext"))
                      and any(p.get("landed_state") and p.get("mission") and p["nav_mode"]["sub"] == 3
                              and p.get("domain_status") for p in c.of("avvms/1/status"))
                      and any(p["fields"]["custom_mode"] >> 24 == 3 for p in c.of("avvms/1/mavlink/HEARTBEAT")))
    pose = c.of("avvms/1/pose")[-1]
    assert pose["t"] == 1.004 and pose["position_ned"] == [1.0, 2.0, -3.0]
    assert np.allclose(pose["velocity_ned"], [0.5, -0.5, 0.25]) and np.allclose(pose["q"], [S45, 0, 0, S45])
    assert np.allclose(pose["rpy"], [0, 0, math.pi / 2]) and np.allclose(pose["angular_velocity_frd"], [0.1, -0.2, 0.3])
    joints = c.of("avvms/1/joints")[-1]
    assert joints["t"] == 2.0 and np.allclose(joints["q"], [0.1 * i for i in range(6)])
    assert np.allclose(joints["qd"], [0.01] * 6) and joints["tau"] == [1.5] * 6
    ee = c.of("avvms/1/ee")[-1]
    assert ee["position_ned"] == [0.5, 0.0, -1.0] and ee["rpy"] == [0.0, 0.0, 0.0]
    assert np.allclose(ee["velocity_ned"], [0.1, 0, 0]) and np.allclose(ee["angular_velocity_ned"], [0, 0, 0.2])
    units = c.of("avvms/1/drives")[-1]["units"]
    assert [u["role_name"] for u in units] == ["ROTOR", "WHEEL", "THRUSTER"] * 2
    assert np.isclose(units[1]["bevel_angle"], math.pi / 2) and units[0]["motor_speed"] == 100.0
    text = c.of("avvms/1/statustext")[-1]
    assert text["text"] == "bevel servo 3 slow" and text["severity_name"] == "WARNING"
    status = [p for p in c.of("avvms/1/status") if p["nav_mode"]["sub"] == 3][-1]
    assert status["armed"] is True and status["nav_mode"]["name"] == "AUTO.LOITER"
    assert status["domain"] == {"id": 2, "name": "FLY"}
    assert status["domain_status"]["target"]["name"] == "SWIM" and status["domain_status"]["state"] == "IN_PROGRESS"
    assert status["landed_state"]["name"] == "IN_AIR"
    assert status["mission"] == {"seq": 3, "total": 6, "state": "ACTIVE", "progress": 0.5}
    assert status["battery"]["voltage_v"] == 16.0 and status["battery"]["remaining_pct"] == 77
    assert status["health"]["ok"] is False and status["health"]["unhealthy"] == ["SENSOR_3D_MAG"]
    hb = c.of("avvms/1/mavlink/HEARTBEAT")[-1]
    assert hb["sysid"] == 1 and hb["fields"]["custom_mode"] == 3 << 24 | 4 << 16 | 2 << 8
    # the queryable answers the latest value of every key
    replies = {str(r.ok.key_expr): r.ok for r in session.get("avvms/1/**", timeout=2.0) if r.ok is not None}
    assert {"avvms/1/pose", "avvms/1/status", "avvms/1/mavlink/STATUSTEXT"} <= set(replies)
    latest_pose = c.of("avvms/1/pose")[-1]
    assert json.loads(replies["avvms/1/pose"].payload.to_bytes()) == latest_pose
    assert str(replies["avvms/1/pose"].encoding).startswith("application/json")


def test_pose_at_250_hz_arrives_without_loss(bridge, sender, session):
    c = Collector(session, "avvms/1/pose")
    warm_up(sender, Collector(session, "avvms/1/mavlink/HEARTBEAT"))
    mav, n, period = sender.mav(1), 750, 0.004
    start = time.perf_counter()
    for i in range(n):
        mav.attitude_quaternion_send(10_000 + 4 * i, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        time.sleep(max(0.0, start + (i + 1) * period - time.perf_counter()))
    assert c.wait_for(lambda: len(c.of("avvms/1/pose")) >= n, timeout=5.0), len(c.of("avvms/1/pose"))
    poses = c.of("avvms/1/pose")
    assert [round(p["t"] * 1000) for p in poses] == [10_000 + 4 * i for i in range(n)]
    seqs = [p["seq"] for p in poses]
    assert seqs == list(range(seqs[0], seqs[0] + n))
    # nobody subscribes to mavlink/ATTITUDE_QUATERNION: not encoded per message, yet the queryable has it
    replies = [r.ok for r in session.get("avvms/1/mavlink/ATTITUDE_QUATERNION", timeout=2.0) if r.ok]
    latest = json.loads(replies[0].payload.to_bytes())
    assert latest["fields"]["time_boot_ms"] == 10_000 + 4 * (n - 1) and latest["seq"] == n


def test_a_datagram_of_several_frames_gives_every_sample_at_once(bridge, sender, session):
    """The autopilot sends a step's frames in one datagram per link: every frame is published, in order, without
    waiting for the next datagram (the last datagram's frames arrive with nothing sent after it)."""
    c = Collector(session, "avvms/1/pose")
    warm_up(sender, Collector(session, "avvms/1/mavlink/HEARTBEAT"))
    mav, per_datagram, datagrams = sender.mav(1), 8, 100
    t_ms = 20_000
    for _ in range(datagrams):
        frames = []
        for _ in range(per_datagram):
            t_ms += 1
            frames.append(mav.attitude_quaternion_encode(t_ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(mav))
        sender.raw(b"".join(frames))
        time.sleep(0.008)
    n = per_datagram * datagrams
    assert c.wait_for(lambda: len(c.of("avvms/1/pose")) >= n, timeout=2.0), len(c.of("avvms/1/pose"))
    assert [round(p["t"] * 1000) for p in c.of("avvms/1/pose")] == list(range(20_001, 20_001 + n))


def test_late_joiner_gets_the_latched_status():
    proc = BridgeProcess("--status-period", "600")  # no periodic re-publish: only the cache can deliver it
    sender = Sender(proc.udp_port)
    try:
        early = client_session(proc.zenoh_endpoint)
        warm_up(sender, Collector(early, "avvms/1/mavlink/HEARTBEAT"))
        # the status went out with the first heartbeat, maybe before this session's route: ask the queryable
        # (again if a query times out empty: on a loaded machine the reply can miss the 2 s query timeout)
        published: list = []
        deadline = time.monotonic() + 10.0
        while not published and time.monotonic() < deadline:
            published = [json.loads(r.ok.payload.to_bytes()) for r in early.get("avvms/1/status", timeout=2.0)
                         if r.ok]
        assert len(published) == 1 and published[0]["armed"] is True
        published = published[0]
        late = client_session(proc.zenoh_endpoint)
        got = []
        sub = ext.declare_advanced_subscriber(
            late, "avvms/1/status", lambda s: got.append(s.payload.to_bytes()),
            history=ext.HistoryConfig(detect_late_publishers=True, max_samples=1), recovery=None,
            subscriber_detection=False)
        deadline = time.monotonic() + 5.0
        while not got and time.monotonic() < deadline:
            time.sleep(0.02)
            assert got, "no status from the publisher's cache"
        assert json.loads(got[0]) == published, (got, published)
        sub.undeclare()
        late.close()
        early.close()
    finally:
        sender.close()
        proc.stop()


def test_liveliness_appears_and_disappears_with_heartbeats():
    proc = BridgeProcess("--heartbeat-timeout", "1.0")
    sender = Sender(proc.udp_port)
    session = client_session(proc.zenoh_endpoint)
    events: list[tuple[str, zenoh.SampleKind]] = []
    try:
        sub = session.liveliness().declare_subscriber("avvms/*/alive", lambda s: events.append(
            (str(s.key_expr), s.kind)), history=True)
        time.sleep(0.2)
        assert events == []
        for _ in range(4):
            send_heartbeat(sender.mav(3))
            time.sleep(0.1)
        deadline = time.monotonic() + 3.0
        while ("avvms/3/alive", zenoh.SampleKind.PUT) not in events and time.monotonic() < deadline:
            time.sleep(0.02)
        assert events == [("avvms/3/alive", zenoh.SampleKind.PUT)]
        sender.mav(3).statustext_send(6, b"not a heartbeat")  # other traffic does not keep it alive
        deadline = time.monotonic() + 4.0
        while len(events) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert events[1] == ("avvms/3/alive", zenoh.SampleKind.DELETE)
        send_heartbeat(sender.mav(3))
        deadline = time.monotonic() + 3.0
        while len(events) < 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert events[2] == ("avvms/3/alive", zenoh.SampleKind.PUT)
        sub.undeclare()
    finally:
        session.close()
        sender.close()
        proc.stop()


def _frame_v2(msgid: int, payload: bytes, sysid: int = 1, seq: int = 0) -> bytes:
    header = struct.pack("<BBBBBBB", 0xFD, len(payload), 0, 0, seq, sysid, 1) + msgid.to_bytes(3, "little")
    return header + payload + b"\x00\x00"  # CRC unknown for an unknown id: never checked


def test_garbage_truncated_and_unknown_ids_do_not_crash_it(bridge, sender, session):
    c = Collector(session, "avvms/1/**")
    warm_up(sender, c)
    rng = np.random.default_rng(5)
    valid = sender.module.MAVLink_attitude_quaternion_message(1, 1, 0, 0, 0, 0, 0, 0).pack(sender.mav(1))
    corrupted = bytearray(valid)
    corrupted[12] ^= 0xFF
    for _ in range(30):
        sender.raw(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes())
    sender.raw(valid[:9])  # truncated
    sender.raw(bytes(corrupted))  # bad CRC
    sender.raw(b"\xfd\xff" + bytes(20))  # header announcing more bytes than sent
    sender.raw(_frame_v2(45_999, b"\x01\x02\x03"))  # unknown id
    sender.raw(valid[:5] + b"\x00" * 3 + valid[8:])  # same frame, msgid 0 bytes: wrong length and CRC
    mav = sender.mav(1)

    def resync(t: int) -> int:
        """Send valid poses until one comes through (a garbage frame may swallow the next bytes)."""
        deadline = time.monotonic() + 10.0
        while not any(p["t"] == t / 1000 for p in c.of("avvms/1/pose")):
            assert time.monotonic() < deadline and bridge.alive()
            t += 1
            mav.attitude_quaternion_send(t, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            c.wait_for(lambda t=t: any(p["t"] == t / 1000 for p in c.of("avvms/1/pose")), timeout=0.05)
        return t

    t = resync(100)
    sender.raw(_frame_v2(45_999, b"\x01\x02\x03"))  # unknown id
    mav.attitude_quaternion_send(2, math.nan, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0)  # non-finite floats -> null
    assert c.wait_for(lambda: any(p["t"] == 0.002 for p in c.of("avvms/1/pose")))
    resync(t)
    assert bridge.alive()
    nan_pose = [p for p in c.of("avvms/1/pose") if p["t"] == 0.002]
    assert nan_pose[0]["q"][0] is None and nan_pose[0]["rpy"] == [None, None, None]
    assert nan_pose[0]["angular_velocity_frd"][0] is None
    # mavlink/* has a lower priority than pose: it may arrive after the later pose
    assert c.wait_for(lambda: bool(c.of("avvms/1/mavlink/UNKNOWN_45999")))
    unknown = c.of("avvms/1/mavlink/UNKNOWN_45999")
    assert unknown[0]["msgid"] == 45_999 and unknown[0]["fields"]["payload_hex"].startswith("fd03")
    code, err = bridge.stop()
    assert code == 0, err
    summary = [line for line in err.splitlines() if "stopped:" in line][-1]
    counts = dict(re.findall(r"(\w+) (\d+)", summary.split("stopped:")[1]))
    assert int(counts["bad_data"]) >= 4 and int(counts["unknown_id"]) >= 1 and "errors" not in counts


def test_two_sysids_on_one_link_keep_their_namespaces(bridge, sender, session):
    c = Collector(session, "avvms/**")
    warm_up(sender, c, sysid=1)
    warm_up(sender, c, sysid=7)
    for i in range(5):
        sender.mav(1).local_position_ned_send(i, 1.0, 0.0, 0.0, 0, 0, 0)
        sender.mav(7).local_position_ned_send(i, 7.0, 0.0, 0.0, 0, 0, 0)
    assert c.wait_for(lambda: len(c.of("avvms/1/pose")) == 5 and len(c.of("avvms/7/pose")) == 5)
    assert {p["position_ned"][0] for p in c.of("avvms/1/pose")} == {1.0}
    assert {p["position_ned"][0] for p in c.of("avvms/7/pose")} == {7.0}
    assert c.wait_for(lambda: len(c.of("avvms/7/mavlink/LOCAL_POSITION_NED")) == 5)
    assert {p["sysid"] for p in c.of("avvms/7/mavlink/LOCAL_POSITION_NED")} == {7}
    assert alive_keys(session, "avvms/*/alive", 2) == ["avvms/1/alive", "avvms/7/alive"]


def test_namespace_prefixes_every_key():
    proc = BridgeProcess("--namespace", "fleet/a")
    sender = Sender(proc.udp_port)
    session = client_session(proc.zenoh_endpoint)
    try:
        c = Collector(session, "**")
        deadline = time.monotonic() + 10.0
        while not c.of("fleet/a/avvms/2/mavlink/HEARTBEAT"):
            assert time.monotonic() < deadline
            send_heartbeat(sender.mav(2))
            c.wait_for(lambda: bool(c.of("fleet/a/avvms/2/mavlink/HEARTBEAT")), timeout=0.05)
        # the vehicle's keys, and the bridge's own input status (docs/zenoh.md §4), all under the namespace
        assert all(k.startswith(("fleet/a/avvms/2/", "fleet/a/avvms/bridge/")) for k, _ in c.samples)
        assert any(k.startswith("fleet/a/avvms/2/") for k, _ in c.samples)
        assert alive_keys(session, "**", 1) == ["fleet/a/avvms/2/alive"]
    finally:
        session.close()
        sender.close()
        proc.stop()

"""A stranger on 127.0.0.1 cannot publish as the vehicle: the real `avvms bridge` binds its input to the vehicle's
source (docs/zenoh.md §4) and, with `--signing-key`, admits only frames signed with the vehicle's key."""

from __future__ import annotations

import json
import socket
import time

import numpy as np
import zenoh

from avvms.ports import free_port
from mav_bridge.signing_key import signing_now
from tests.loopback.mav_bridge.conftest import BridgeProcess, Collector, Sender, client_session, send_heartbeat, warm_up

SPOOF_FRAMES = 20_000
SPOOF_LAT = -330_000_000  # degE7: only the spoofer sends this latitude
VEHICLE_LAT = 473_977_420
KEY = bytes(range(1, 33))


def input_status(session: zenoh.Session, done, timeout: float = 10.0) -> dict:
    """The bridge's input status (`avvms/bridge/<zid>/input`), queried until `done(status)` holds or `timeout`
    (then the latest one: the caller's assertions show it)."""
    deadline = time.monotonic() + timeout
    status: dict = {}
    while time.monotonic() < deadline:
        replies = [r.ok for r in session.get("avvms/bridge/*/input", timeout=1.0) if r.ok]
        if replies:
            status = json.loads(replies[0].payload.to_bytes())
            if done(status):
                return status
        time.sleep(0.1)
    return status


def spoof_frames(module, n: int, seed: int = 12) -> list[bytes]:
    """Garbage and well-formed HEARTBEAT / GLOBAL_POSITION_INT of "sysid 1", one frame per datagram."""
    rng = np.random.default_rng(seed)
    mav = module.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = []
    for i in range(n):
        kind = i % 3
        if kind == 0:
            frames.append(rng.integers(0, 256, int(rng.integers(1, 280)), dtype=np.uint8).tobytes())
        elif kind == 1:
            frames.append(mav.heartbeat_encode(13, 12, 129, 7 << 16, 4).pack(mav))  # armed, mode main 7: spoofed
        else:
            frames.append(mav.global_position_int_encode(i, SPOOF_LAT, 0, 666_000, 666_000, 0, 0, 0, 0).pack(mav))
    return frames


def test_a_spoofer_on_another_socket_publishes_nothing():
    proc = BridgeProcess("--source-timeout", "1.0")
    vehicle = Sender(proc.udp_port)
    spoofer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    session = client_session(proc.zenoh_endpoint)
    try:
        c = Collector(session, "avvms/**")
        warm_up(vehicle, c)  # the vehicle's heartbeat binds the input to its socket
        key = "avvms/1/mavlink/GLOBAL_POSITION_INT"
        mav, sent_own = vehicle.mav(1), 0
        while not c.wait_for(lambda: bool(c.of(key)), timeout=0.1):  # mavlink/* goes out once a route matches
            mav.global_position_int_send(0, VEHICLE_LAT, 85_455_940, 488_000, 1000, 0, 0, 0, 0)
        warmed = len(c.of(key))
        frames = spoof_frames(vehicle.module, SPOOF_FRAMES)
        for i, frame in enumerate(frames):
            spoofer.sendto(frame, ("127.0.0.1", proc.udp_port))
            if i % 200 == 199:  # the vehicle keeps talking during the flood
                sent_own += 1
                mav.global_position_int_send(sent_own, VEHICLE_LAT, 85_455_940, 488_000, 1000, 0, 0, 0, 0)
                send_heartbeat(mav)
                time.sleep(0.002)
        c.wait_for(lambda: len(c.of(key)) - warmed >= sent_own, timeout=5.0)
        # the vehicle's samples kept flowing: measured 100 of 100 in 5 runs (once 99 before the bridge raised its
        # receive buffer: a kernel drop during the burst)
        assert len(c.of(key)) - warmed >= 0.98 * sent_own, (len(c.of(key)) - warmed, sent_own)
        status = input_status(session, lambda s: s["dropped"].get("foreign_source", 0) >= SPOOF_FRAMES, 3.0)
        assert proc.alive()
        # nothing of the spoofer's: its positions, its armed "mode 7" heartbeats, its status
        assert {p["fields"]["lat"] for p in c.of(key)} == {VEHICLE_LAT}
        assert all(p["fields"]["custom_mode"] != 7 << 16 for p in c.of("avvms/1/mavlink/HEARTBEAT"))
        assert all(p["nav_mode"]["main"] != 7 for p in c.of("avvms/1/status"))
        assert {k.split("/")[1] for k, _ in c.samples} == {"1", "bridge"}, "no other sysid appeared"
        # every spoofed datagram that reached the socket is counted: measured 20 000 of 20 000 (the kernel may
        # drop a few when its receive buffer fills); the vehicle's own frames are not
        assert SPOOF_FRAMES * 0.95 <= status["dropped"]["foreign_source"] <= SPOOF_FRAMES, status
        assert set(status["dropped"]) == {"foreign_source"}, status
        assert status["source"] == f"127.0.0.1:{vehicle.conn.port.getsockname()[1]}" and status["binds"] == 1
        # the vehicle goes silent: after --source-timeout the binding is released, and a restarted autopilot
        # (new socket, new port) is taken back
        vehicle.close()
        time.sleep(1.5)
        vehicle = Sender(proc.udp_port)
        warm_up(vehicle, Collector(session, "avvms/1/mavlink/HEARTBEAT"))
        status = input_status(session, lambda s: s["binds"] == 2)
        assert status["source"] == f"127.0.0.1:{vehicle.conn.port.getsockname()[1]}"
    finally:
        session.close()
        spoofer.close()
        vehicle.close()
        code, err = proc.stop()
    assert code == 0, err
    assert "MAVLink input released" in err and err.count("MAVLink input bound to") == 2
    assert "dropped: foreign_source" in err


def test_a_pinned_source_ignores_an_earlier_heartbeat_from_elsewhere():
    pinned = free_port(socket.SOCK_DGRAM)  # the vehicle's source port, known before it sends
    proc = BridgeProcess("--vehicle-source", f"127.0.0.1:{pinned}")
    stranger = Sender(proc.udp_port)
    session = client_session(proc.zenoh_endpoint)
    vehicle = None
    try:
        c = Collector(session, "avvms/**")
        for _ in range(5):  # the stranger speaks first: with a pinned source that binds nothing
            send_heartbeat(stranger.mav(1))
        vehicle = Sender(proc.udp_port)
        vehicle.conn.port.bind(("127.0.0.1", pinned))  # pymavlink's udpout socket is not bound before it sends
        warm_up(vehicle, c)
        status = input_status(session, lambda s: s["dropped"].get("foreign_source", 0) == 5)
        assert status["pinned"] is True and status["source"] == f"127.0.0.1:{pinned}" and status["binds"] == 0
    finally:
        session.close()
        stranger.close()
        if vehicle is not None:
            vehicle.close()
        proc.stop()


def _signed(sender: Sender, sysid: int, key: bytes, timestamp: int | None = None):
    """An encoder of `sender`'s socket that signs with `key` (pymavlink's MAVLinkSigning fields, link id 0)."""
    mav = sender.module.MAVLink(sender.conn, srcSystem=sysid, srcComponent=1)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = 0
    mav.signing.timestamp = signing_now() if timestamp is None else timestamp
    return mav


def test_with_a_signing_key_only_signed_frames_are_published(tmp_path):
    key_file = tmp_path / "mavlink-signing-key.bin"
    key_file.write_bytes(KEY + signing_now().to_bytes(8, "little"))  # the autopilot's layout: key + timestamp
    proc = BridgeProcess("--signing-key", str(key_file))
    sender = Sender(proc.udp_port)
    session = client_session(proc.zenoh_endpoint)
    try:
        c = Collector(session, "avvms/**")
        unsigned = sender.mav(1)
        send_heartbeat(unsigned)  # an unsigned heartbeat does not bind the input
        status = input_status(session, lambda s: s["dropped"].get("unsigned", 0) == 1)
        assert status["source"] is None and status["signing"] is True
        signed = _signed(sender, 1, KEY)
        warm_up_signed = Collector(session, "avvms/1/mavlink/HEARTBEAT")
        deadline = time.monotonic() + 10.0
        while not warm_up_signed.of("avvms/1/mavlink/HEARTBEAT"):
            assert time.monotonic() < deadline, "no signed heartbeat came through"
            send_heartbeat(signed)
            warm_up_signed.wait_for(lambda: bool(warm_up_signed.of("avvms/1/mavlink/HEARTBEAT")), timeout=0.05)
        # from the bound source: unsigned, wrongly signed, replayed, and a forged far-future timestamp on the
        # vehicle's stream (link 0, sysid 1, compid 1) that must not make its next frames look replayed
        for i in range(10):
            unsigned.global_position_int_send(i, SPOOF_LAT, 0, 0, 0, 0, 0, 0, 0)
        wrong = _signed(sender, 1, bytes(reversed(KEY)))
        for i in range(10):
            wrong.global_position_int_send(i, SPOOF_LAT, 0, 0, 0, 0, 0, 0, 0)
        captured = signed.global_position_int_encode(1, VEHICLE_LAT, 0, 0, 0, 0, 0, 0, 0).pack(signed)
        sender.raw(captured)
        sender.raw(captured)  # replay: same timestamp on the stream
        _signed(sender, 1, bytes(reversed(KEY)), signing_now() + 10**12).global_position_int_send(
            0, SPOOF_LAT, 0, 0, 0, 0, 0, 0, 0)
        for i in range(2, 12):
            signed.global_position_int_send(i, VEHICLE_LAT, 0, 0, 0, 0, 0, 0, 0)
        key = "avvms/1/mavlink/GLOBAL_POSITION_INT"
        assert c.wait_for(lambda: len(c.of(key)) >= 11, timeout=10.0), len(c.of(key))
        assert {p["fields"]["lat"] for p in c.of(key)} == {VEHICLE_LAT}
        assert sorted(p["fields"]["time_boot_ms"] for p in c.of(key)) == list(range(1, 12))
        status = input_status(session, lambda s: s["dropped"].get("bad_signature", 0) == 12)
        assert status["dropped"] == {"unsigned": 11, "bad_signature": 12}, status  # 10 wrong + replay + forged
    finally:
        session.close()
        sender.close()
        code, err = proc.stop()
    assert code == 0, err


def test_a_bad_signing_key_file_is_refused_at_start(tmp_path):
    bad = tmp_path / "key.txt"
    bad.write_text("not a key")
    for path in (bad, tmp_path / "missing.bin"):
        try:
            BridgeProcess("--signing-key", str(path))
        except RuntimeError as exc:
            assert f"signing key {path}" in str(exc) and "exit 2" in str(exc), exc
        else:
            raise AssertionError(f"the bridge started with {path}")

"""MAVLink 2 signing against the real sitl + autopilot (docs/mavlink.md §8): pymavlink as a signed ground station
(provision, signed commands answered, unsigned / forged / replayed ones dropped and counted, the vehicle's frames
signed, key change, refused unsigned key change, restart with the same storage, signed all-zero removal) and
MAVProxy 1.8.75's `signing setup`. Waits for the vehicle to do something count vehicle time (`time_boot_ms`);
replies to a request wait on the wall clock."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from avvms.launcher import AUTOPILOT_READY
from avvms.scenarios.gcs_client import GcsClient
from mav_bridge.signing_key import KEY_FILE_NAME, unpack_key_file
from tests.e2e.conftest import Stack, start_stack
from tests.e2e.test_mavproxy_e2e import MAVPROXY

KEY_1 = hashlib.sha256(b"avvms signing key 1").digest()
KEY_2 = hashlib.sha256(b"avvms signing key 2").digest()
WRONG_KEY = hashlib.sha256(b"not the key").digest()
REQUEST_MESSAGE, AUTOPILOT_VERSION = 512, 148  # MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION): harmless, ACKed


def _signed_client(stack: Stack, key: bytes | None) -> GcsClient:
    """A ground station on the stack's GCS port that signs with `key` and accepts only frames signed with it."""
    g = GcsClient(stack.gcs_port)
    if key is not None:
        g.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None, link_id=7)
    return g


def _timestamp(msg) -> int:
    """The signing timestamp of a received signed frame (10 us units since 2015)."""
    return int.from_bytes(bytes(msg.get_msgbuf()[-12:-6]), "little")


def _during(g: GcsClient, vehicle_s: float, kind: str | None = "COMMAND_ACK") -> list:
    """The messages of `kind` (None: all, BAD_DATA too) received while `vehicle_s` of vehicle time pass (30 s wall
    at most)."""
    start, deadline, got = None, time.monotonic() + 30.0, []  # start: the vehicle time of the first timed message
    while time.monotonic() < deadline:
        m = g.recv(None, 0.2)
        if m is None:
            continue
        if kind in (None, m.get_type()):
            got.append(m)
        if start is None and getattr(m, "time_boot_ms", None) is not None:
            start = g.vehicle_time_s
        if start is not None and g.vehicle_time_s >= start + vehicle_s:
            break
    return got


def _acks_during(g: GcsClient, vehicle_s: float) -> list:
    """The COMMAND_ACKs of REQUEST_MESSAGE received while `vehicle_s` of vehicle time pass."""
    return [m for m in _during(g, vehicle_s) if m.command == REQUEST_MESSAGE]


def _statustext(g: GcsClient, text: str, timeout_s: float = 10.0):
    return g.wait("STATUSTEXT", lambda m: text in m.text, timeout_s)


def _signed_heartbeat(g: GcsClient, timeout_s: float = 60.0):
    hb = g.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1, timeout_s)
    assert hb is not None and hb.get_signed(), "no signed HEARTBEAT from the vehicle"
    return hb


def _restart_autopilot(stack: Stack, key_file: Path) -> int:
    """SIGTERM the autopilot (it saves the signing timestamp at close) and start it again with the same arguments:
    the same storage and GCS ports; the plant keeps running and takes the new HIL connection. Returns the timestamp
    in `key_file` between the two."""
    child = stack.endpoints.autopilot
    child.process.terminate()
    child.process.wait(timeout=15)
    stored = unpack_key_file(key_file.read_bytes())[1]
    stack.endpoints = dataclasses.replace(stack.endpoints, autopilot=stack.group.start(child.name, child.argv[3:]))
    stack.group.wait_ready(child.name, AUTOPILOT_READY)
    return stored


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    """One sitl + autopilot for the module; each test starts and ends with signing off."""
    s = start_stack(tmp_path_factory.mktemp("signing"))
    try:
        yield s
    finally:
        s.stop()


def test_pymavlink_signed_gcs_and_restart(stack):
    key_file = stack.log_dir / "ap" / KEY_FILE_NAME
    g = _signed_client(stack, None)
    try:
        hb = g.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1, timeout_s=60.0)
        assert hb is not None and not hb.get_signed() and not key_file.exists()  # no key: signing off
        g.mav.setup_signing_send(1, 1, list(KEY_1), 0)  # unsigned: provisions
        g.conn.setup_signing(KEY_1, sign_outgoing=True, allow_unsigned_callback=None, link_id=7)
        on = _statustext(g, "Signing on")
        assert on is not None and on.get_signed(), stack.autopilot_log()[-2000:]
        assert stat.S_IMODE(key_file.stat().st_mode) == 0o600 and unpack_key_file(key_file.read_bytes())[0] == KEY_1
        assert on.get_link_id() == 0
        for port, link_id in ((stack.api_port, 1), (stack.bridge_port, 2)):  # every link signs, with its own id
            other = GcsClient(port)
            other.conn.setup_signing(KEY_1, sign_outgoing=True, allow_unsigned_callback=None, link_id=7)
            try:
                hb = other.wait("HEARTBEAT", timeout_s=10.0)
                assert hb is not None and hb.get_signed() and hb.get_link_id() == link_id
            finally:
                other.close()

        ack = g.command_ack(REQUEST_MESSAGE, AUTOPILOT_VERSION)  # signed command: answered, signed
        assert ack is not None and ack.result == 0 and ack.get_signed()
        assert g.wait("AUTOPILOT_VERSION", timeout_s=5.0).get_signed()
        good_before = g.mav.signing.goodsig_count

        g.mav.signing.sign_outgoing = False  # unsigned command: ignored
        g.mav.command_long_send(1, 1, REQUEST_MESSAGE, 0, AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        g.mav.signing.sign_outgoing = True
        g.mav.signing.secret_key = WRONG_KEY  # wrongly signed command: ignored
        g.mav.command_long_send(1, 1, REQUEST_MESSAGE, 0, AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        g.mav.signing.secret_key = KEY_1
        signed = g.mav.command_long_encode(1, 1, REQUEST_MESSAGE, 0, AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        g.mav.send(signed)
        assert len(_acks_during(g, 1.0)) == 1  # the signed one
        g.conn.write(bytes(signed.get_msgbuf()))  # the same signed frame again: a replay, ignored
        assert _acks_during(g, 1.0) == []
        assert g.mav.signing.goodsig_count > good_before + 10  # everything the vehicle sent verified
        assert g.mav.signing.badsig_count == 0

        g.mav.signing.sign_outgoing = False  # unsigned key changes: refused, announced once for the burst
        for _ in range(3):
            g.mav.setup_signing_send(1, 1, list(KEY_2), 0)
        g.mav.signing.sign_outgoing = True
        texts = [m for m in _during(g, 1.0, "STATUSTEXT") if "SETUP_SIGNING refused" in m.text]
        assert [m.text for m in texts] == ["SETUP_SIGNING refused: unsigned (link gcs)"]
        assert texts[0].get_signed()  # still signed with KEY_1
        g.mav.signing.secret_key = WRONG_KEY  # a key change signed with another key: refused
        g.mav.setup_signing_send(1, 1, list(KEY_2), 0)
        g.mav.signing.secret_key = KEY_1
        assert _statustext(g, "SETUP_SIGNING refused: bad signature (link gcs)") is not None
        assert unpack_key_file(key_file.read_bytes())[0] == KEY_1

        g.mav.setup_signing_send(1, 1, list(KEY_2), 0)  # signed with KEY_1: changes the key
        g.mav.signing.secret_key = KEY_2
        assert _statustext(g, "Signing key changed") is not None
        before_restart = _timestamp(_signed_heartbeat(g))
        assert unpack_key_file(key_file.read_bytes())[0] == KEY_2

        stored = _restart_autopilot(stack, key_file)
        log = (stack.log_dir / "ap" / "autopilot.log").read_text()
        # measured: exactly these (the client sent nothing else unsigned)
        assert "link gcs: rejected frames {'bad signature': 2, 'replay': 1, 'unsigned': 4}" in log, log[-3000:]
        assert stored >= before_restart  # saved at close
        # still signed with KEY_2 and the vehicle's stream goes on: the client takes only newer timestamps
        after_restart = _timestamp(_signed_heartbeat(g))
        assert after_restart > stored > before_restart
        assert unpack_key_file(key_file.read_bytes())[1] > stored  # jumped ahead and saved on start
        ack = g.command_ack(REQUEST_MESSAGE, AUTOPILOT_VERSION, timeout_s=30.0)
        assert ack is not None and ack.result == 0 and ack.get_signed()

        g.mav.setup_signing_send(1, 1, [0] * 32, 0)  # signed all-zero key and timestamp: signing off
        g.conn.disable_signing()
        off = _statustext(g, "Signing off")
        assert off is not None and not off.get_signed()
        assert not key_file.exists()
        assert g.command_ack(REQUEST_MESSAGE, AUTOPILOT_VERSION).result == 0  # unsigned works again
    finally:
        g.close()


class MavproxyOutput:
    """The lines MAVProxy prints, read by a thread while it runs."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=lambda: self.lines.extend(proc.stdout), daemon=True)
        self._thread.start()

    def wait(self, text: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(text in line for line in list(self.lines)):
                return True
            time.sleep(0.1)
        return False

    def text(self) -> str:
        self._thread.join(timeout=15.0)
        return "".join(self.lines)


def test_mavproxy_signing_setup_then_a_signed_command(stack, tmp_path):
    """MAVProxy on the API link: `signing setup PASSPHRASE` (key = SHA-256 of it) provisions the vehicle; with
    `allow_unsigned 0` MAVProxy takes only signed frames: it downloads the parameters and its `param set` works
    over the signed link, read back by pymavlink on the GCS link, where the vehicle signs too; `signing remove`
    turns signing off."""
    passphrase = "avvms-mavproxy"
    key = hashlib.sha256(passphrase.encode()).digest()
    key_file = stack.log_dir / "ap" / KEY_FILE_NAME
    assert not key_file.exists()
    home = Path(tmp_path) / "home"
    home.mkdir()
    g = _signed_client(stack, None)
    assert g.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1, timeout_s=60.0) is not None
    proc = subprocess.Popen([sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{stack.api_port}",
                             "--no-state", "--mav20"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env=dict(os.environ, HOME=str(home)))
    out = MavproxyOutput(proc)
    try:
        assert out.wait("online system 1", 30.0)
        for cmd in ("set allow_unsigned 0", f"signing setup {passphrase}"):
            proc.stdin.write(cmd + "\n")
            proc.stdin.flush()
        g.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None, link_id=7)
        on = _statustext(g, "Signing on (from link api)")
        assert out.wait("Received", 30.0)  # "Received N parameters"
        proc.stdin.write("param set MIS_TAKEOFF_ALT 3.5\n")
        proc.stdin.flush()
        received = _during(g, 2.0, None)
        g.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
        param = g.wait("PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT" and m.param_value == 3.5, 5.0)
        provisioned = key_file.read_bytes()
        proc.stdin.write("signing remove\n")  # the signed all-zero key: signing off
        proc.stdin.flush()
        g.conn.disable_signing()
        off = _statustext(g, "Signing off (from link api)")
    finally:
        proc.stdin.close()  # MAVProxy's input thread ends, then it stops on SIGTERM
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        g.close()
    log = out.text() + stack.autopilot_log()[-3000:]
    assert on is not None and on.get_signed(), log
    assert len(received) > 20 and all(m.get_signed() for m in received)  # measured: ~90 messages, no BAD_DATA
    assert "Sent secret_key" in log and "AP: Signing on (from link api)" in log, log
    assert param is not None and param.get_signed(), log  # MAVProxy's PARAM_SET was taken
    assert unpack_key_file(provisioned)[0] == key
    assert off is not None and not off.get_signed() and not key_file.exists(), log
    assert "Removed signing" in log and "AP: Signing off (from link api)" in log, log

"""Fixtures for bridge tests: the real `avvms bridge` as a subprocess, a real pymavlink sender over UDP, and a Zenoh
session in the test process (another process than the bridge) connected to the bridge's listen endpoint."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh
from pymavlink import mavutil

from avvms.ports import free_port
from mav_bridge import dialect
from tests.support.processes import REPO_ROOT, subprocess_env


class BridgeProcess:
    """`python -m avvms bridge` on free ports (`zenoh_listen=False`: no `--zenoh-listen`, e.g. a client of a router
    set up by `--zenoh-config`); `stop()` returns (exit code, stderr text)."""

    def __init__(self, *extra: str, zenoh_listen: bool = True) -> None:
        self.udp_port = free_port(socket.SOCK_DGRAM)
        self.zenoh_endpoint = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
        listen = ["--zenoh-listen", self.zenoh_endpoint] if zenoh_listen else []
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "avvms", "bridge", "--mavlink", f"udpin://127.0.0.1:{self.udp_port}", *listen,
             *extra],
            cwd=REPO_ROOT, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.banner = self.proc.stdout.readline()  # printed once the session is open and the port bound
        if "avvms bridge:" not in self.banner:
            code, err = self.stop()
            raise RuntimeError(f"bridge did not start (exit {code}): {self.banner}{err}")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> tuple[int, str]:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            _, err = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        return self.proc.returncode, err


class Sender:
    """A pymavlink udpout link to the bridge; `mav(sysid)` gives an encoder for that system id."""

    def __init__(self, port: int) -> None:
        self.module = dialect.use_in_mavutil()
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
        self._encoders: dict[int, object] = {}

    def mav(self, sysid: int = 1):
        if sysid not in self._encoders:
            self._encoders[sysid] = self.module.MAVLink(self.conn, srcSystem=sysid, srcComponent=1)
        return self._encoders[sysid]

    def raw(self, data: bytes) -> None:
        self.conn.write(data)

    def close(self) -> None:
        self.conn.close()


class Collector:
    """Zenoh subscriber on a key expression collecting (key, JSON payload) in arrival order."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self.samples: list[tuple[str, dict]] = []
        self.cond = threading.Condition()
        self.sub = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self.cond:
            self.samples.append((str(sample.key_expr), json.loads(sample.payload.to_bytes())))
            self.cond.notify_all()

    def of(self, key: str) -> list[dict]:
        with self.cond:
            return [p for k, p in self.samples if k == key]

    def wait_for(self, predicate, timeout: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout
        with self.cond:
            while not predicate():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self.cond.wait(remaining)
            return True


def client_session(endpoint: str) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def send_heartbeat(mav, autopilot: int = 12, custom_mode: int = 4 << 16 | 4 << 24 | 2 << 8, armed: bool = True):
    base = 1 | (128 if armed else 0)  # CUSTOM_MODE_ENABLED | SAFETY_ARMED
    mav.heartbeat_send(13, autopilot, base, custom_mode, 4)


@pytest.fixture
def bridge() -> Iterator[BridgeProcess]:
    proc = BridgeProcess()
    try:
        yield proc
    finally:
        proc.stop()


@pytest.fixture
def sender(bridge: BridgeProcess) -> Iterator[Sender]:
    s = Sender(bridge.udp_port)
    try:
        yield s
    finally:
        s.close()


@pytest.fixture
def session(bridge: BridgeProcess) -> Iterator[zenoh.Session]:
    s = client_session(bridge.zenoh_endpoint)
    try:
        yield s
    finally:
        s.close()


def warm_up(sender: Sender, collector: Collector, sysid: int = 1, timeout: float = 10.0) -> None:
    """Send heartbeats until one comes back through the bridge: the Zenoh route to the subscriber exists."""
    key = f"avvms/{sysid}/mavlink/HEARTBEAT"
    deadline = time.monotonic() + timeout
    while not collector.of(key):
        assert time.monotonic() < deadline, "no sample came back through the bridge"
        send_heartbeat(sender.mav(sysid))
        collector.wait_for(lambda: bool(collector.of(key)), timeout=0.05)

"""The shipped Zenoh security example (examples/zenoh/: TLS, user/password, ACL) on a real router-mode session
(`avvms router`, a separate process) with the real bridge as its client: viewers read, only the bridge publishes,
and whoever has no credentials, wrong ones, no TLS or an untrusted CA gets nothing in and nothing out."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from avvms.ports import free_port
from tests.loopback.mav_bridge.conftest import BridgeProcess, Collector, Sender, send_heartbeat
from tests.support.processes import REPO_ROOT, subprocess_env

EXAMPLE = REPO_ROOT / "examples" / "zenoh"
EXAMPLE_PORT = "127.0.0.1:7447"
SPOOF = b'{"spoofed": true}'


@dataclass
class Secured:
    """The running example: router, bridge (user "bridge"), a vehicle sender; configs rewritten into `dir`."""

    dir: Path
    endpoint: str  # tls/127.0.0.1:<port>
    router: subprocess.Popen
    bridge: BridgeProcess
    vehicle: Sender

    def config(self, name: str) -> zenoh.Config:
        return zenoh.Config.from_file(str(self.dir / f"{name}.json5"))

    def client(self, *, user: str | None = None, password: str | None = None, tls: bool = True,
               ca: Path | None = None, mode: str = "client") -> zenoh.Config:
        """A config of our own: TLS (or plain tcp) to the router, optionally with credentials."""
        c = zenoh.Config()
        c.insert_json5("mode", json.dumps(mode))
        c.insert_json5("connect/endpoints", json.dumps([self.endpoint if tls else self.endpoint.replace("tls/",
                                                                                                      "tcp/")]))
        c.insert_json5("listen/endpoints", "[]")
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(ca or self.dir / "certs/ca.pem")))
        if user is not None:
            c.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
            c.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
        return c


def install_example(target: Path, port: int) -> None:
    """Copy the example configs with their certificate directory -> `target`/certs and port 7447 -> `port`; make
    the certificates with the shipped script (the credentials file is used in place)."""
    subprocess.run([sys.executable, str(EXAMPLE / "make_certs.py"), str(target / "certs")], check=True,
                   capture_output=True)
    for name in ("router", "bridge", "viewer"):
        text = (EXAMPLE / f"{name}.json5").read_text()
        assert "examples/zenoh/certs/" in text and EXAMPLE_PORT in text, name
        text = text.replace("examples/zenoh/certs/", f"{target}/certs/").replace(EXAMPLE_PORT, f"127.0.0.1:{port}")
        (target / f"{name}.json5").write_text(text)


@pytest.fixture(scope="module")
def secured(tmp_path_factory) -> Iterator[Secured]:
    target = tmp_path_factory.mktemp("zenoh_acl")
    port = free_port(socket.SOCK_STREAM)
    install_example(target, port)
    router = subprocess.Popen([sys.executable, "-m", "avvms", "router", "--zenoh-config", str(target / "router.json5")],
                              cwd=REPO_ROOT, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    bridge = vehicle = None
    try:
        line = router.stdout.readline()
        assert f"tls/127.0.0.1:{port}" in line, line + router.stderr.read()
        bridge = BridgeProcess("--zenoh-config", str(target / "bridge.json5"), zenoh_listen=False)
        vehicle = Sender(bridge.udp_port)
        yield Secured(target, f"tls/127.0.0.1:{port}", router, bridge, vehicle)
    finally:
        if vehicle is not None:
            vehicle.close()
        if bridge is not None:
            code, err = bridge.stop()
            assert code == 0, err
        router.terminate()
        try:
            router.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            router.kill()
            router.communicate()


def feed(secured: Secured, collector: Collector, key: str, timeout: float = 10.0) -> None:
    """Send heartbeats and poses until `key` arrives at `collector` (routes through the router exist)."""
    mav = secured.vehicle.mav(1)
    deadline = time.monotonic() + timeout
    t_ms = 0
    while not collector.of(key):
        assert time.monotonic() < deadline, f"nothing on {key}: {sorted({k for k, _ in collector.samples})}"
        t_ms += 10
        send_heartbeat(mav)
        mav.attitude_quaternion_send(t_ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        collector.wait_for(lambda: bool(collector.of(key)), timeout=0.05)


def test_an_authenticated_viewer_reads_every_stream(secured):
    viewer = zenoh.open(secured.config("viewer"))
    try:
        c = Collector(viewer, "avvms/**")
        for key in ("avvms/1/pose", "avvms/1/status", "avvms/1/mavlink/HEARTBEAT"):
            feed(secured, c, key)
        replies = [str(r.ok.key_expr) for r in viewer.get("avvms/1/pose", timeout=2.0) if r.ok]
        assert replies == ["avvms/1/pose"]  # queries reach the bridge's queryable and its answer comes back
        alive = [str(r.ok.key_expr) for r in viewer.liveliness().get("avvms/*/alive", timeout=2.0) if r.ok]
        assert alive == ["avvms/1/alive"]
    finally:
        viewer.close()


def test_no_credentials_wrong_ones_no_tls_or_another_ca_cannot_connect(secured, tmp_path):
    subprocess.run([sys.executable, str(EXAMPLE / "make_certs.py"), str(tmp_path / "rogue")], check=True,
                   capture_output=True)
    refused = {
        "no credentials": secured.client(),
        "wrong password": secured.client(user="viewer", password="guess"),
        "bridge user, wrong password": secured.client(user="bridge", password="guess"),
        "plain tcp to the TLS port": secured.client(user="viewer", password="change-me-viewer", tls=False),
        "router certificate of another CA": secured.client(user="viewer", password="change-me-viewer",
                                                           ca=tmp_path / "rogue" / "ca.pem"),
    }
    for what, config in refused.items():
        with pytest.raises(zenoh.ZError):
            zenoh.open(config).close()
            pytest.fail(f"{what}: the router accepted the session")


def test_an_unauthenticated_peer_gets_nothing_and_injects_nothing(secured):
    viewer = zenoh.open(secured.config("viewer"))
    rogue = zenoh.open(secured.client(mode="peer"))  # a peer opens anyway and keeps retrying in the background
    try:
        c = Collector(viewer, "avvms/**")
        got: list[bytes] = []
        sub = rogue.declare_subscriber("avvms/**", lambda s: got.append(s.payload.to_bytes()))
        feed(secured, c, "avvms/1/pose")
        for _ in range(20):
            rogue.put("avvms/1/pose", SPOOF)
        before = len(c.of("avvms/1/pose"))
        feed_until = before + 20
        mav = secured.vehicle.mav(1)
        for i in range(20):
            mav.attitude_quaternion_send(100_000 + i, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        assert c.wait_for(lambda: len(c.of("avvms/1/pose")) >= feed_until, timeout=15.0)  # a loaded 2-core CI machine
        assert all("spoofed" not in p for p in c.of("avvms/1/pose"))
        assert all(g == SPOOF for g in got)  # only its own puts, delivered locally: nothing from the bridge
        sub.undeclare()
    finally:
        rogue.close()
        viewer.close()


def test_a_viewer_cannot_publish_only_the_bridge_user_can(secured):
    viewer = zenoh.open(secured.config("viewer"))
    other = zenoh.open(secured.client(user="viewer", password="change-me-viewer"))
    as_bridge = zenoh.open(secured.client(user="bridge", password="change-me-bridge"))
    try:
        c = Collector(viewer, "avvms/**")
        feed(secured, c, "avvms/1/pose")
        for i in range(20):
            other.put("avvms/1/pose", SPOOF)
            other.put("avvms/7/status", SPOOF)
            as_bridge.put("avvms/9/pose", json.dumps({"seq": i}))  # the control: the route exists for the bridge user
        assert c.wait_for(lambda: len(c.of("avvms/9/pose")) == 20, timeout=15.0), len(c.of("avvms/9/pose"))
        assert all("spoofed" not in p for p in c.of("avvms/1/pose")) and not c.of("avvms/7/status")
    finally:
        as_bridge.close()
        other.close()
        viewer.close()


def test_avvms_telemetry_reads_through_the_router_with_the_viewer_config(secured, tmp_path):
    out = (tmp_path / "stdout").open("w+")
    tele = subprocess.Popen(  # stdout to a file: a full pipe would block the CLI
        [sys.executable, "-m", "avvms", "telemetry", "--zenoh-config", str(secured.dir / "viewer.json5"), "--json",
         "--duration", "2"], cwd=REPO_ROOT, env=subprocess_env(), stdout=out, stderr=subprocess.PIPE, text=True)
    try:
        mav, t_ms = secured.vehicle.mav(1), 200_000
        deadline = time.monotonic() + 20.0
        while tele.poll() is None and time.monotonic() < deadline:
            send_heartbeat(mav)
            for _ in range(10):
                t_ms += 10
                mav.attitude_quaternion_send(t_ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                time.sleep(0.01)
        _, err = tele.communicate(timeout=10)
        out.seek(0)
        keys = {json.loads(line)["key"] for line in out.read().splitlines()}
    finally:
        if tele.poll() is None:
            tele.kill()
            tele.wait()
        out.close()
    assert tele.returncode == 0, err
    assert {"avvms/1/pose", "avvms/1/status", "avvms/1/alive"} <= keys, keys

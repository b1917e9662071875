"""Full-stack fixtures: the REAL `python -m avvms sim` (sitl + autopilot + bridge children) on free ports, a Zenoh
session in the test process (another process than the bridge), the scenarios' `GcsClient` on the GCS port, and a
/proc scan for the processes of one run (psutil is not installed).

Every port of a run is reserved as a block of `instances` consecutive free ports (instance i uses base + i), the log
directory is unique per run, and `SimProcess.stop()` sends SIGTERM and returns the exit code.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import zenoh

from avvms.ports import free_port
from avvms.scenarios.gcs_client import GcsClient
from tests.support.processes import REPO_ROOT, subprocess_env

READY_LINE = "avvms sim: Ctrl-C to stop"


def _port_block(kind: int, n: int, held: list[socket.socket]) -> int:
    """The first port of `n` consecutive free 127.0.0.1 ports of `kind`; the sockets stay bound in `held`."""
    for _attempt in range(200):
        base = free_port(kind)
        if base + n >= 65535:
            continue
        block: list[socket.socket] = []
        try:
            for port in range(base, base + n):
                s = socket.socket(socket.AF_INET, kind)
                block.append(s)
                s.bind(("127.0.0.1", port))
        except OSError:
            for s in block:
                s.close()
            continue
        held.extend(block)
        return base
    raise RuntimeError(f"no block of {n} free ports")


@dataclass(frozen=True)
class Ports:
    """Base ports of a run (instance i: base + i)."""

    hil: int
    gcs: int
    api: int
    bridge: int
    zenoh: int

    @staticmethod
    def reserve(n: int) -> Ports:
        held: list[socket.socket] = []
        try:
            tcp, udp = socket.SOCK_STREAM, socket.SOCK_DGRAM
            return Ports(_port_block(tcp, n, held), _port_block(udp, n, held), _port_block(udp, n, held),
                         _port_block(udp, n, held), _port_block(tcp, n, held))
        finally:
            for s in held:
                s.close()


def proc_cmdline(pid: int) -> list[str]:
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return []
    return [a.decode(errors="replace") for a in raw.split(b"\0") if a]


def pids_mentioning(text: str) -> dict[int, list[str]]:
    """Live (not zombie) processes whose command line contains `text`: pid -> argv."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        argv = proc_cmdline(int(entry.name))
        if argv and any(text in a for a in argv):
            try:
                state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
            except (OSError, IndexError):
                continue
            if state != "Z":
                found[int(entry.name)] = argv
    return found


def wait_until(predicate: Callable[[], object], timeout: float, poll: float = 0.05) -> object:
    """Poll `predicate` until it returns something truthy (returned) or `timeout` s pass (returns the last value)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value or time.monotonic() >= deadline:
            return value
        time.sleep(poll)


class SimProcess:
    """`python -m avvms sim` on free ports; its stdout + stderr go to `<run_dir>/sim.out`."""

    def __init__(self, run_dir: Path, *extra: str, instances: int = 1) -> None:
        run_dir.mkdir(parents=True, exist_ok=True)
        self.run_dir = run_dir
        self.log_dir = run_dir / "logs"
        self.instances = instances
        self.ports = Ports.reserve(instances)
        p = self.ports
        self.argv = [sys.executable, "-m", "avvms", "sim", "--hil", f"tcp://127.0.0.1:{p.hil}",
                     "--gcs", f"udpout://127.0.0.1:{p.gcs}", "--api", f"udpout://127.0.0.1:{p.api}",
                     "--bridge-out", f"udpout://127.0.0.1:{p.bridge}", "--zenoh-listen", self.zenoh_endpoint(0),
                     "--log-dir", str(self.log_dir), "--instances", str(instances), *extra]
        self.out_path = run_dir / "sim.out"
        env = subprocess_env()
        with open(self.out_path, "wb") as out:
            self.proc = subprocess.Popen(self.argv, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                         env=env, cwd=REPO_ROOT)

    def zenoh_endpoint(self, i: int = 0) -> str:
        return f"tcp/127.0.0.1:{self.ports.zenoh + i}"

    def output(self) -> str:
        return self.out_path.read_text(errors="replace")

    def wait_running(self, timeout: float = 120.0) -> str:
        """Wait for the ready line; returns the output so far. Raises with the output if the sim exits first."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            text = self.output()
            if READY_LINE in text:
                return text
            if self.proc.poll() is not None:
                raise AssertionError(f"avvms sim exited with {self.proc.returncode} before running:\n{text[-4000:]}")
            time.sleep(0.1)
        raise AssertionError(f"avvms sim not running after {timeout} s:\n{self.output()[-4000:]}")

    def processes(self) -> dict[int, list[str]]:
        """Every live process of this run (the sim and its children): their command lines name its log dir."""
        return pids_mentioning(str(self.log_dir))

    def children(self) -> dict[int, list[str]]:
        return {pid: argv for pid, argv in self.processes().items() if pid != self.proc.pid}

    def child_pid(self, name: str, i: int = 0) -> int:
        """Pid of child `name` (sitl, autopilot, bridge) of instance i."""
        tag = str(self.log_dir / f"vehicle{i}")
        pids = [pid for pid, argv in self.children().items()
                if argv[3:4] == [name] and tag in argv and argv[argv.index(tag) - 1] == "--log-dir"]
        assert len(pids) == 1, (name, i, self.children())
        return pids[0]

    def stop(self, timeout: float = 30.0) -> int:
        """SIGTERM, wait; returns the exit code (SIGKILL and AssertionError if it does not stop in time)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
                raise AssertionError(f"avvms sim did not stop on SIGTERM:\n{self.output()[-4000:]}") from None
        return self.proc.returncode


def open_session(endpoint: str) -> zenoh.Session:
    """A peer (as `avvms telemetry`) on a free loopback port, connected to `endpoint`; gossip meshes it with a fleet."""
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


class Collector:
    """Zenoh subscriber collecting (key, JSON payload, monotonic arrival time) in arrival order."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self.samples: list[tuple[str, dict, float]] = []
        self._lock = threading.Lock()
        self.sub = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        item = (str(sample.key_expr), json.loads(sample.payload.to_bytes()), time.monotonic())
        with self._lock:
            self.samples.append(item)

    def of(self, key: str, since: float = -math.inf) -> list[dict]:
        with self._lock:
            return [p for k, p, rx in self.samples if k == key and rx >= since]

    def arrivals(self, key: str, since: float = -math.inf) -> list[float]:
        with self._lock:
            return [rx for k, _p, rx in self.samples if k == key and rx >= since]

    def keys(self) -> set[str]:
        with self._lock:
            return {k for k, _p, _rx in self.samples}

    def close(self) -> None:
        self.sub.undeclare()


class Liveliness:
    """Liveliness subscriber (with history) recording (key, alive) events."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self.events: list[tuple[str, bool]] = []
        self._lock = threading.Lock()
        self.sub = session.liveliness().declare_subscriber(key_expr, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.events.append((str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def alive(self) -> dict[str, bool]:
        with self._lock:
            state: dict[str, bool] = {}
            for key, alive in self.events:
                state[key] = alive
            return state

    def close(self) -> None:
        self.sub.undeclare()


@contextlib.contextmanager
def gcs_of(sim: SimProcess, i: int = 0, sysid: int | None = None):
    """A `GcsClient` listening on instance i's GCS port (it never sends HEARTBEAT, so the autopilot's GCS-loss
    failsafe stays out of the way), after the first HEARTBEAT of its vehicle (the autopilot's peer is known)."""
    vehicle = sysid if sysid is not None else 1 + i
    gcs = GcsClient(sim.ports.gcs + i, target=(vehicle, 1), target_only=True)
    try:
        assert gcs.wait("HEARTBEAT", timeout_s=60.0) is not None, sim.output()[-3000:]
        yield gcs
    finally:
        gcs.close()

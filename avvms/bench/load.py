"""Fleet load: `avvms sim --instances N` at `--speed` (default 1, real time) watched for `--seconds` (issue 12 item 8).

`python -m avvms.bench.load --instances 10 --seconds 300` starts the real `avvms sim` (plants, autopilots, bridges)
on free port blocks, then over a window of `--seconds` of wall time after every vehicle's first pose sample:
subscribes on Zenoh (a peer connected to bridge 0, which meshes the fleet) to every vehicle's `pose` and `status`,
listens to the HEARTBEATs on every GCS port, and samples each child's CPU time from /proc. Prints per vehicle
(docs/crash_safety.md §5): heartbeat rate, pose rate against the expected (control rate x speed), Zenoh sample loss
(gaps in `seq`), status rate, the vehicle's real-time factor (pose `t` over wall time), whether its three processes
are alive at the end, and their CPU (percent of one core); then stops the fleet with SIGTERM (its exit code is
reported). `--json FILE` writes the same figures. Exit status 0 when every process lived and no sample was lost.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import zenoh
from pymavlink import mavutil

from avvms.cli.sim import STOP_TIMEOUT_PER_VEHICLE_S, STOP_TIMEOUT_S
from avvms.launcher import LOST_PORT
from avvms.ports import LOOPBACK, free_port
from mav_bridge.defaults import DEFAULT_CONTROL_RATE_HZ

READY_LINE = "avvms sim: Ctrl-C to stop"
CHILDREN = ("sitl", "autopilot", "bridge")
_CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def free_port_block(kind: int, n: int) -> int:
    """The first of `n` consecutive free 127.0.0.1 ports of socket `kind` (instance i of a fleet uses base + i)."""
    for _ in range(200):
        base = free_port(kind)
        if base + n >= 65535:
            continue
        held: list[socket.socket] = []
        try:
            for port in range(base, base + n):
                s = socket.socket(socket.AF_INET, kind)
                held.append(s)
                s.bind((LOOPBACK, port))
            return base
        except OSError:
            continue
        finally:
            for s in held:
                s.close()
    raise RuntimeError(f"no block of {n} free ports")


@dataclass
class StreamCount:
    """Samples of one Zenoh stream of one vehicle in the window: count, `seq` gaps, first/last vehicle time."""

    samples: int = 0
    lost: int = 0
    last_seq: int | None = None
    first_t: float | None = None
    last_t: float | None = None

    def add(self, seq: int, t_s: float) -> None:
        self.samples += 1
        if self.last_seq is not None and seq > self.last_seq + 1:
            self.lost += seq - self.last_seq - 1
        self.last_seq = seq
        self.first_t = t_s if self.first_t is None else self.first_t
        self.last_t = t_s


@dataclass
class VehicleLoad:
    """The figures of one vehicle over the window (rates per wall second; CPU in percent of one core)."""

    sysid: int
    heartbeat_hz: float
    pose_hz: float
    pose_expected_hz: float
    pose_lost: int
    status_hz: float
    status_lost: int
    real_time_factor: float
    alive: dict[str, bool] = field(default_factory=dict)
    cpu_pct: dict[str, float] = field(default_factory=dict)


class ZenohCounts:
    """Counts `avvms/<sysid>/pose` and `avvms/<sysid>/status` samples per vehicle while `counting` is set."""

    def __init__(self, session: zenoh.Session):
        self._lock = threading.Lock()
        self.counting = False
        self.seen: set[int] = set()  # vehicles that published a pose (before or in the window)
        self.streams: dict[tuple[int, str], StreamCount] = {}
        self._subs = [session.declare_subscriber(f"avvms/*/{name}", self._on_sample) for name in ("pose", "status")]

    def _on_sample(self, sample: zenoh.Sample) -> None:
        _, sysid, name = str(sample.key_expr).split("/", 2)
        try:
            payload = json.loads(sample.payload.to_bytes())
            seq, t_s = int(payload["seq"]), float(payload["t"])
        except (ValueError, KeyError, TypeError):
            return
        with self._lock:
            if name == "pose":
                self.seen.add(int(sysid))
            if self.counting:
                self.streams.setdefault((int(sysid), name), StreamCount()).add(seq, t_s)

    def of(self, sysid: int, name: str) -> StreamCount:
        with self._lock:
            return self.streams.get((sysid, name), StreamCount())

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


def _heartbeats(ports: list[int], sysids: list[int], stop: threading.Event, counts: dict[int, int],
                counting: threading.Event) -> None:
    """Count the HEARTBEATs of vehicle `sysids[i]` on GCS port `ports[i]` while `counting` is set, until `stop`."""
    links = [mavutil.mavlink_connection(f"udpin:{LOOPBACK}:{port}", source_system=255) for port in ports]
    try:
        while not stop.is_set():
            idle = True
            for link, sysid in zip(links, sysids, strict=True):
                while (m := link.recv_match(type="HEARTBEAT", blocking=False)) is not None:
                    idle = False
                    if counting.is_set() and m.get_srcSystem() == sysid:
                        counts[sysid] = counts.get(sysid, 0) + 1
            if idle:
                time.sleep(0.01)
    finally:
        for link in links:
            link.close()


def _children(sim_pid: int) -> dict[tuple[str, int], int]:
    """The sim's children by (name, instance): pid, from /proc (their command lines `python -m avvms NAME ...`)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            argv = (entry / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == sim_pid and len(argv) > 3 and argv[3] in CHILDREN and "--instance" in argv:
            found[(argv[3], int(argv[argv.index("--instance") + 1]))] = int(entry.name)
    return found


def _cpu_s(pid: int) -> float | None:
    """User + system CPU time of `pid` (s), None once it is gone (or a zombie)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    if fields[0] == "Z":
        return None
    return (int(fields[11]) + int(fields[12])) / _CLOCK_TICKS


def _session(endpoint: str) -> zenoh.Session:
    """A Zenoh peer on a free loopback port connected to `endpoint` (bridge 0: gossip meshes it with the fleet)."""
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/{LOOPBACK}:0"]))
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


@dataclass
class LoadReport:
    """One load run: its settings, the per-vehicle figures and the sim's exit code after the SIGTERM."""

    instances: int
    speed: float
    seconds: float
    vehicles: list[VehicleLoad]
    sim_exit_code: int | None
    startup_s: float
    load_average: tuple[float, float]  # the machine's 1-minute load average at the start and at the end

    @property
    def ok(self) -> bool:
        return (self.sim_exit_code == 0 and all(all(v.alive.values()) and len(v.alive) == len(CHILDREN)
                                                 for v in self.vehicles)
                and all(v.pose_lost == 0 and v.status_lost == 0 for v in self.vehicles))


STARTUP_PER_VEHICLE_S = 60.0
"""Wall time allowed per vehicle for the fleet's start (`avvms sim` starts them one after the other)."""
START_ATTEMPTS = 3
"""Starts of the fleet on new free ports when a child lost one of its ports to another process (`LOST_PORT`)."""


@dataclass
class _Fleet:
    """A started `avvms sim` fleet: its process, bridge 0's Zenoh port, the GCS heartbeat listener and its stop."""

    sim: subprocess.Popen
    zenoh: int
    stop: threading.Event
    listener: threading.Thread


def _start_fleet(instances: int, speed: float, domain: str, run_dir: Path, beats: dict[int, int],
                 counting: threading.Event) -> _Fleet:
    """`avvms sim --instances N` on free port blocks with a heartbeat listener on its GCS ports, once its ready line
    is out. The ports are free when picked but another process may bind one before the fleet's child does: such a
    start (`LOST_PORT` in the output) is repeated on new ports, up to `START_ATTEMPTS` times; any other early exit
    raises RuntimeError with the output."""
    tcp, udp = socket.SOCK_STREAM, socket.SOCK_DGRAM
    sysids = [1 + i for i in range(instances)]
    for attempt in range(1, START_ATTEMPTS + 1):
        hil, gcs, api, out, zen = (free_port_block(k, instances) for k in (tcp, udp, udp, udp, tcp))
        argv = [sys.executable, "-m", "avvms", "sim", "--instances", str(instances), "--speed", str(speed),
                "--domain", domain, "--log-dir", str(run_dir), "--hil", f"tcp://{LOOPBACK}:{hil}",
                "--gcs", f"udpout://{LOOPBACK}:{gcs}", "--api", f"udpout://{LOOPBACK}:{api}",
                "--bridge-out", f"udpout://{LOOPBACK}:{out}", "--zenoh-listen", f"tcp/{LOOPBACK}:{zen}"]
        stop = threading.Event()
        listener = threading.Thread(target=_heartbeats, args=([gcs + i for i in range(instances)], sysids, stop,
                                                              beats, counting), daemon=True)
        listener.start()
        with open(run_dir / "sim.out", "wb") as sim_out:
            sim = subprocess.Popen(argv, stdout=sim_out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        try:
            _wait_for(lambda proc=sim: READY_LINE in (run_dir / "sim.out").read_text(errors="replace")
                      or proc.poll() is not None, STARTUP_PER_VEHICLE_S * instances, "the fleet's ready line")
        except TimeoutError:
            sim.kill()
            sim.wait()
            stop.set()
            raise
        if sim.poll() is None:
            return _Fleet(sim, zen, stop, listener)
        stop.set()
        listener.join(5.0)
        output = (run_dir / "sim.out").read_text(errors="replace")
        if LOST_PORT not in output or attempt == START_ATTEMPTS:
            raise RuntimeError(f"avvms sim exited with {sim.returncode}:\n{output[-3000:]}")
        print(f"avvms sim lost a free port (start {attempt} of {START_ATTEMPTS}); starting it on new ports",
              file=sys.stderr)
    raise AssertionError("unreachable")


def run_load(instances: int, seconds: float, *, speed: float = 1.0, domain: str = "drive",
             log_dir: Path | None = None) -> LoadReport:
    """Start the fleet, measure `seconds` of wall time once every vehicle publishes its pose, stop it."""
    with tempfile.TemporaryDirectory(prefix="avvms-load-") as tmp:
        run_dir = Path(log_dir or tmp)
        sysids = [1 + i for i in range(instances)]
        counting, beats = threading.Event(), {}
        t0, load0 = time.monotonic(), os.getloadavg()[0]
        run_dir.mkdir(parents=True, exist_ok=True)
        fleet = _start_fleet(instances, speed, domain, run_dir, beats, counting)
        sim, zen = fleet.sim, fleet.zenoh
        session = None
        try:
            session = _session(f"tcp/{LOOPBACK}:{zen}")
            zc = ZenohCounts(session)
            _wait_for(lambda: zc.seen >= set(sysids), 60.0, "a pose of every vehicle")
            startup_s = time.monotonic() - t0
            pids = _children(sim.pid)
            cpu0 = {key: _cpu_s(pid) for key, pid in pids.items()}
            counting.set()
            zc.counting = True
            wall0 = time.monotonic()
            time.sleep(seconds)
            zc.counting = False
            counting.clear()
            window_s = time.monotonic() - wall0
            cpu1 = {key: _cpu_s(pid) for key, pid in pids.items()}
            vehicles = [_vehicle(i, sysids[i], zc, beats, window_s, speed, pids, cpu0, cpu1)
                        for i in range(instances)]
            zc.close()
        finally:
            fleet.stop.set()
            if session is not None:
                session.close()
            if sim.poll() is None:
                sim.send_signal(signal.SIGTERM)
            try:
                code = sim.wait(3 * (STOP_TIMEOUT_S + STOP_TIMEOUT_PER_VEHICLE_S * instances) + 30.0)  # 3 stages
            except subprocess.TimeoutExpired:
                sim.kill()
                sim.wait()
                code = None
            fleet.listener.join(5.0)
    return LoadReport(instances, speed, seconds, vehicles, code, startup_s, (load0, os.getloadavg()[0]))


def _vehicle(i: int, sysid: int, zc: ZenohCounts, beats: dict[int, int], window_s: float, speed: float,
             pids: dict[tuple[str, int], int], cpu0: dict, cpu1: dict) -> VehicleLoad:
    pose, status = zc.of(sysid, "pose"), zc.of(sysid, "status")
    span = (pose.last_t - pose.first_t) if pose.samples > 1 else 0.0
    alive, cpu = {}, {}
    for name in CHILDREN:
        key = (name, i)
        alive[name] = key in pids and cpu1.get(key) is not None
        if alive[name] and cpu0.get(key) is not None:
            cpu[name] = 100.0 * (cpu1[key] - cpu0[key]) / window_s
    return VehicleLoad(sysid, beats.get(sysid, 0) / window_s, pose.samples / window_s,
                       DEFAULT_CONTROL_RATE_HZ * speed, pose.lost, status.samples / window_s, status.lost,
                       span / window_s, alive, cpu)


def _wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} within {timeout_s:.0f} s")
        time.sleep(0.1)


def format_report(report: LoadReport) -> str:
    """The per-vehicle table and the verdict line."""
    lines = [f"avvms sim --instances {report.instances} --speed {report.speed:g}: {report.seconds:g} s window "
             f"(started in {report.startup_s:.0f} s)",
             f"{'sysid':>5} {'HB Hz':>6} {'pose Hz':>8} {'expect':>7} {'lost':>5} {'status Hz':>9} {'lost':>5} "
             f"{'RTF':>5} {'alive':>9}  CPU % (sitl/autopilot/bridge)"]
    for v in report.vehicles:
        alive = "".join("y" if v.alive.get(n) else "n" for n in CHILDREN)
        cpu = "/".join(f"{v.cpu_pct.get(n, float('nan')):.0f}" for n in CHILDREN)
        lines.append(f"{v.sysid:>5} {v.heartbeat_hz:>6.2f} {v.pose_hz:>8.1f} {v.pose_expected_hz:>7.1f} "
                     f"{v.pose_lost:>5} {v.status_hz:>9.2f} {v.status_lost:>5} {v.real_time_factor:>5.2f} "
                     f"{alive:>9}  {cpu}")
    total_cpu = sum(sum(v.cpu_pct.values()) for v in report.vehicles)
    lines.append(f"fleet CPU {total_cpu:.0f} % of one core ({os.cpu_count()} CPUs, load average "
                 f"{report.load_average[0]:.1f} at the start, {report.load_average[1]:.1f} at the end); "
                 f"sim exit code {report.sim_exit_code}; "
                 f"{'OK' if report.ok else 'NOT OK'} (every process alive, no Zenoh sample lost)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m avvms.bench.load", description=__doc__.split("\n\n")[0])
    parser.add_argument("--instances", type=int, default=10, help="vehicles (default 10)")
    parser.add_argument("--seconds", type=float, default=300.0, help="measured window, wall s (default 300)")
    parser.add_argument("--speed", type=float, default=1.0, help="pacing, 1 = real time (default)")
    parser.add_argument("--domain", choices=("drive", "fly", "swim"), default="drive", help="start domain")
    parser.add_argument("--log-dir", default=None, help="keep the fleet's logs here (default: a temporary dir)")
    parser.add_argument("--json", default=None, metavar="FILE", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    if args.instances < 1 or not args.seconds > 0 or not args.speed > 0:
        parser.error("--instances >= 1, --seconds > 0 and --speed > 0 (paced) are needed")
    report = run_load(args.instances, args.seconds, speed=args.speed, domain=args.domain,
                      log_dir=Path(args.log_dir) if args.log_dir else None)
    print(format_report(report), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({**asdict(report), "ok": report.ok}, indent=1))
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())

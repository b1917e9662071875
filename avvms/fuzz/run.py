"""One fuzz run (docs/fuzzing.md): start a vehicle (plant, autopilot, bridge) and a plant of its own on free
127.0.0.1 ports, fuzz each port in turn, check the pass criteria, stop everything, read the counts logged.

Phases, in order: `hil-client` (the fuzzer as the lockstep client of its own plant, hostile frames between valid
answers), `hil-second` (a second client of the vehicle's plant while the autopilot holds the link), `gcs` and `api`
(the autopilot's GCS links, from the ports it sends to), `flood` (COMMAND_LONG at `flood_rate_hz` on the GCS link),
`bridge` (the bridge's `udpin://` input). Before the first phase the fuzzer arms the vehicle, which starts in
HOLD on the ground in the DRIVE domain; it is watched on its GCS link all along (LOCAL_POSITION_NED, HEARTBEAT).
"""

from __future__ import annotations

import logging
import math
import socket
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.params.store import default_specs
from avvms.fuzz.checks import LogFindings, VehicleWindow, cpu_s, read_logs, rss_kb, vehicle_window
from avvms.fuzz.frames import FrameFactory, mavlink
from avvms.fuzz.ports import GcsGuard, bridge_frames, flood_frames, gcs_frames
from avvms.fuzz.targets import (
    HIL_CLIENT_MSGIDS,
    Pacer,
    SendStats,
    UdpPeer,
    drift_m,
    fuzz_hil_lockstep,
    fuzz_hil_second_client,
    fuzz_udp,
)
from avvms.launcher import SITL_READY, ProcessGroup, VehicleLaunch, start_vehicle
from avvms.ports import LOOPBACK, free_tcp_port, free_udp_port
from sitl.hil_server import BUSY_TEXT

log = logging.getLogger(__name__)

PHASES = ("hil-client", "hil-second", "gcs", "api", "flood", "bridge")
SYSID = 1
OPERATOR = (250, 190)  # the fuzzer's own (sysid, compid) when it arms the vehicle before fuzzing
SETTLE_S = 2.0  # wall s after arming before the first phase: the baseline of the vehicle's rate and CPU cost


@dataclass(frozen=True)
class FuzzConfig:
    """A run's budget and bounds. `frames`: per port; `seconds`: wall-time cap per port; `rate_hz`: frames per second
    per port (0: as fast as it goes); the flood sends `flood_rate_hz` COMMAND_LONG/s for `flood_seconds`; `speed`:
    the vehicle's pacing (x real time, 0: free-run). Pass bounds: `min_rate` (vehicle s per wall s, as a fraction
    of `speed`; of real time when free-running; 0: not checked), `max_cpu_factor` (the autopilot's CPU s per
    vehicle s under fuzz over the same before it; independent of what else loads the machine), `max_gap_s` (wall s
    without a LOCAL_POSITION_NED), `hold_m` (drift, m), `rss_mb` (growth per process, MB)."""

    seed: int = 1
    frames: int = 100_000
    seconds: float = 300.0
    rate_hz: float = 2000.0
    flood_rate_hz: float = 1000.0
    flood_seconds: float = 5.0
    phases: tuple[str, ...] = PHASES
    speed: float = 1.0
    min_rate: float = 0.5
    max_cpu_factor: float = 3.0
    max_gap_s: float = 2.0
    hold_m: float = 0.1
    rss_mb: float = 20.0
    run_dir: Path = Path("fuzz-run")


@dataclass
class PhaseResult:
    """One port's fuzz: what was sent, the vehicle meanwhile, what the port answered or logged, the failures."""

    name: str
    sent: SendStats
    vehicle: VehicleWindow
    notes: dict[str, object] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)


@dataclass
class FuzzReport:
    """The whole run: per phase, RSS (kB) at the start and end per process, the logged counts, the failures."""

    config: FuzzConfig
    phases: list[PhaseResult] = field(default_factory=list)
    rss_kb: dict[str, tuple[int, int]] = field(default_factory=dict)
    baseline: VehicleWindow = VehicleWindow(0.0, 0.0, 0.0, 0.0, 0)
    logs: LogFindings = field(default_factory=LogFindings)
    failures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures and not any(p.failures for p in self.phases)

    def summary(self) -> str:
        """The printed summary (docs/fuzzing.md §4)."""
        c = self.config
        b = self.baseline
        lines = [f"avvms fuzz: seed {c.seed}, {c.frames} frames per port (cap {c.seconds:g} s, {c.rate_hz:g}/s), "
                 f"vehicle at {c.speed:g}x real time (0: free-run); before the fuzz: vehicle {b.rate:.2f} s/s, "
                 f"autopilot {b.cpu_per_vehicle_s:.2f} CPU s/s"]
        for p in self.phases:
            v = p.vehicle
            lines.append(f"  {p.name:<10} {p.sent.frames:>7} frames in {p.sent.wall_s:6.1f} s; vehicle "
                         f"{v.rate:.2f} s/s, autopilot {v.cpu_per_vehicle_s:.2f} CPU s/s, gap {v.max_gap_s:.2f} s, "
                         f"drift {v.drift_m * 100:.1f} cm; "
                         + ", ".join(f"{k} {val}" for k, val in p.notes.items()))
            lines.append("             kinds " + ", ".join(f"{k} {n}" for k, n in sorted(p.sent.kinds.items())))
        for name, (start, end) in self.rss_kb.items():
            lines.append(f"  RSS {name:<10} {start / 1024:7.1f} MB -> {end / 1024:7.1f} MB "
                         f"({(end - start) / 1024:+.1f} MB)")
        lg = self.logs
        for name, counts in lg.links.items():
            lines.append(f"  rejected on link {name}: {counts}")
        for i, counts in enumerate(lg.hil_connections):
            lines.append(f"  rejected on HIL connection {i}: {counts}")
        lines.append(f"  HIL second clients refused (plant log): {lg.hil_refused}")
        lines.append(f"  bridge counts: {lg.bridge}")
        failures = self.failures + [f"{p.name}: {f}" for p in self.phases for f in p.failures]
        lines += [f"  FAIL {f}" for f in failures] or ["  PASS: no crash, no hang, hold kept, RSS bounded"]
        return "\n".join(lines)


class _Run:
    """The processes and sockets of one run (context manager: everything stopped and closed on exit)."""

    def __init__(self, config: FuzzConfig) -> None:
        self.config = config
        self.group = ProcessGroup(config.run_dir)
        self.gcs = UdpPeer("gcs")
        self.api = UdpPeer("api")
        self.bridge_port = free_udp_port()
        self.own_plant_port: int | None = None
        self.pids: dict[str, int] = {}
        self.baseline = VehicleWindow(0.0, 0.0, 0.0, 0.0, 0)  # the vehicle before the fuzz (`_arm`)

    def __enter__(self) -> _Run:
        return self

    def __exit__(self, *exc) -> None:
        self.group.stop()
        self.gcs.close()
        self.api.close()

    def start(self) -> None:
        """The vehicle (plant, autopilot, bridge) and, for `hil-client`, a plant of the fuzzer's own (started first:
        it comes up while the vehicle does)."""
        c = self.config
        if "hil-client" in c.phases:
            self.own_plant_port = free_tcp_port()
            args = ["sitl", "--hil", f"tcp://{LOOPBACK}:{self.own_plant_port}", "--speed", "0", "--truth-link",
                    "--domain", "drive", "--log-dir", str(c.run_dir / "plant")]
            self.pids["plant"] = self.group.start("plant", args).process.pid
        bridge_in = f"udpin://{LOOPBACK}:{self.bridge_port}"
        launch = VehicleLaunch(
            log_dir=c.run_dir / "vehicle", gcs=f"udpout://{LOOPBACK}:{self.gcs.port}",
            api=f"udpout://{LOOPBACK}:{self.api.port}", bridge_out=f"udpout://{LOOPBACK}:{self.bridge_port}",
            sitl_args=("--speed", f"{c.speed:g}", "--domain", "drive"), autopilot_args=("--domain", "drive"),
            bridge_args=("--mavlink", bridge_in, "--zenoh-listen", f"tcp/{LOOPBACK}:{free_tcp_port()}"))
        ends = start_vehicle(self.group, launch)
        self.hil_port = int(ends.hil.rsplit(":", 1)[1])
        self.pids.update(sitl=ends.sitl.process.pid, autopilot=ends.autopilot.process.pid,
                         bridge=ends.bridge.process.pid)
        if "plant" in self.pids:
            self.group.wait_ready("plant", SITL_READY)
        self.gcs.wait_vehicle(60.0)
        self.api.wait_vehicle(60.0)
        self._arm()

    def _arm(self, timeout_s: float = 30.0) -> None:
        """Arm the vehicle (it starts in HOLD on the ground, DRIVE domain: armed, it holds its position with its
        wheels) and let it settle; from then on its arming state and mode must not change."""
        watch = self.gcs.watch
        mav = mavlink.MAVLink(None, srcSystem=OPERATOR[0], srcComponent=OPERATOR[1])
        arm = mavlink.MAVLink_command_long_message(SYSID, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0,
                                                   0, 0)
        deadline = time.monotonic() + timeout_s
        resend_at = 0.0
        while not any(armed for armed, _mode in watch.modes):
            now = time.monotonic()
            if now > deadline:
                raise TimeoutError(f"the vehicle did not arm (COMMAND_ACKs {dict(watch.acks)})")
            if now >= resend_at:
                self.gcs.sock.sendto(bytes(arm.pack(mav)), self.gcs.vehicle)
                resend_at = now + 1.0
            time.sleep(0.05)
        t0, cpu0 = time.monotonic(), cpu_s(self.pids["autopilot"])
        time.sleep(SETTLE_S)
        self.baseline = vehicle_window(watch.window(t0, time.monotonic()), cpu_s(self.pids["autopilot"]) - cpu0)
        with watch.lock:
            watch.modes.clear()

    def alive(self) -> list[str]:
        return [f"{c.name} exited with code {c.process.returncode}" for c in self.group.children.values()
                if c.process.poll() is not None]


def run(config: FuzzConfig) -> FuzzReport:
    """Fuzz every port of `config.phases` and check the pass criteria; the processes are stopped before it returns."""
    report = FuzzReport(config)
    config.run_dir.mkdir(parents=True, exist_ok=True)
    with _Run(config) as r:
        r.start()
        rss0 = {name: rss_kb(pid) for name, pid in r.pids.items()}
        autopilot = r.pids["autopilot"]
        baseline = report.baseline = r.baseline
        for i, name in enumerate(config.phases):
            factory = FrameFactory(config.seed * 1000 + i, target=(SYSID, 1))
            t0, cpu0 = time.monotonic(), cpu_s(autopilot)
            result = _phase(r, name, factory)
            result.vehicle = vehicle_window(r.gcs.watch.window(t0, time.monotonic()), cpu_s(autopilot) - cpu0)
            _judge(config, result, baseline, r.alive())
            report.phases.append(result)
            log.info("phase %s: %d frames", name, result.sent.frames)
            if r.alive():
                break
        report.rss_kb = {name: (rss0[name], rss_kb(pid)) for name, pid in r.pids.items()}
        modes = r.gcs.watch.modes
        if len(modes) > 1:
            report.failures.append(f"the vehicle changed its arming state or mode: {dict(modes)}")
        r.group.stop(timeout_s=20.0)
        logs = {c.name: c.log_path for c in r.group.children.values()}
        report.logs = read_logs(logs.get("autopilot"), [p for n, p in logs.items() if n in ("sitl", "plant")],
                                logs.get("bridge"))
    limit = config.rss_mb * 1024
    for name, (start, end) in report.rss_kb.items():
        if end - start > limit:
            report.failures.append(f"RSS of {name} grew {(end - start) / 1024:.1f} MB (> {config.rss_mb:g} MB)")
    report.failures += [f"logged: {line}" for line in report.logs.crashes]
    return report


def _phase(r: _Run, name: str, factory: FrameFactory) -> PhaseResult:
    c = r.config
    pacer = Pacer(c.frames, c.seconds, c.rate_hz)
    empty = VehicleWindow(0.0, 0.0, 0.0, 0.0, 0)
    if name == "hil-client":
        stats = fuzz_hil_lockstep(r.own_plant_port, factory, pacer)
        steps_ok = stats.steps == stats.answers and len(stats.step_usec) == 1
        result = PhaseResult(name, stats.sent, empty, {
            "own plant steps": stats.steps, "answers": stats.answers, "answers re-sent": stats.resent,
            "longest step wait": f"{stats.max_wait_s:.2f} s", "truth drift": f"{drift_m(stats.truth) * 100:.1f} cm"})
        if not steps_ok:
            result.failures.append(f"the own plant took {stats.steps} steps for {stats.answers} answers, "
                                   f"time between steps (us: count) {dict(stats.step_usec)}")
        if stats.max_wait_s > c.max_gap_s:
            result.failures.append(f"a step of the own plant waited {stats.max_wait_s:.2f} s")
        if drift_m(stats.truth) > c.hold_m:
            result.failures.append(f"the own plant's vehicle moved {drift_m(stats.truth):.3f} m")
        return result
    if name == "hil-second":
        stats, refused = fuzz_hil_second_client(r.hil_port, factory, HIL_CLIENT_MSGIDS, pacer, BUSY_TEXT)
        return PhaseResult(name, stats, empty, {"connections refused with STATUSTEXT": refused,
                                                "send errors": stats.errors})
    if name in ("gcs", "api", "flood"):
        peer = r.api if name == "api" else r.gcs
        factory.guard = GcsGuard(SYSID, {s.name: (s.minimum, s.maximum) for s in default_specs()})
        names = [s.name for s in default_specs()]
        acks0 = sum(peer.watch.acks.values())
        if name == "flood":
            pacer = Pacer(math.inf, c.flood_seconds, c.flood_rate_hz)
            stats = fuzz_udp(peer.sock, peer.vehicle, flood_frames(factory), pacer)
            time.sleep(0.5)  # the last ACKs
        else:
            stats = fuzz_udp(peer.sock, peer.vehicle, gcs_frames(factory, names), pacer)
        acks = Counter(peer.watch.acks)
        result = PhaseResult(name, stats, empty, {"COMMAND_ACKs": sum(acks.values()) - acks0})
        if name == "flood" and sum(acks.values()) - acks0 < 0.9 * stats.frames:
            result.failures.append(f"{sum(acks.values()) - acks0} COMMAND_ACKs for {stats.frames} commands")
        return result
    if name == "bridge":
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            stats = fuzz_udp(sock, (LOOPBACK, r.bridge_port), bridge_frames(factory), pacer)
        return PhaseResult(name, stats, empty, {"send errors": stats.errors})
    raise ValueError(f"unknown fuzz phase {name!r}: expected one of {', '.join(PHASES)}")


def _judge(c: FuzzConfig, result: PhaseResult, baseline: VehicleWindow, dead: list[str]) -> None:
    """The criteria every phase shares: processes alive, the vehicle stepping at rate and at a bounded CPU cost, its
    hold kept."""
    v = result.vehicle
    result.failures += dead
    if v.cpu_per_vehicle_s > c.max_cpu_factor * baseline.cpu_per_vehicle_s:
        result.failures.append(f"the autopilot spent {v.cpu_per_vehicle_s:.2f} CPU s per vehicle s (> "
                               f"{c.max_cpu_factor:g} x {baseline.cpu_per_vehicle_s:.2f} before the fuzz)")
    floor = c.min_rate * (c.speed if c.speed > 0 else 1.0)
    if v.rate < floor:
        result.failures.append(f"vehicle time advanced {v.rate:.2f} s per wall s (< {floor:g})")
    if v.max_gap_s > c.max_gap_s:
        result.failures.append(f"no LOCAL_POSITION_NED for {v.max_gap_s:.2f} s")
    if v.drift_m > c.hold_m:
        result.failures.append(f"the vehicle moved {v.drift_m:.3f} m while holding (> {c.hold_m:g} m)")


"""Child processes for `avvms sim`, the scenarios and the tests: start, wait until ready, supervise, stop.

`ProcessGroup` holds the children of one run: every child gets PR_SET_PDEATHSIG (Linux) so it dies with the
launcher, its stdout+stderr go to a log file in the run directory, and `stop()` sends SIGTERM then SIGKILL,
so a run never leaves orphans behind. The stop goes in stages, consumers before producers (docs/crash_safety.md §4):
the bridges (while their autopilots still send), then the autopilots (they flush the .tlog), then the plants (they
write the truth log, so it covers every step an autopilot answered); each stage's children stop in parallel.
`start_vehicle` is the one start-up sequence of a vehicle: the plant
(wait until it listens), the autopilot on the plant's HIL link (wait until it connects), optionally the bridge.
"""

from __future__ import annotations

import ctypes
import errno
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from avvms.ports import LOOPBACK, free_tcp_port
from mav_bridge import links

log = logging.getLogger(__name__)

SITL_READY = "sitl: listening on "  # + the URL the plant listens on
AUTOPILOT_READY = "autopilot: connecting"
BRIDGE_READY = "avvms bridge: MAVLink in"

LOST_PORT = os.strerror(errno.EADDRINUSE)
"""What a child prints when the port it was given was taken between the pick and its bind (EADDRINUSE): the plant's
`cannot listen on ...` and the bridge's `MAVLink input ...` errors end with it."""

_PR_SET_PDEATHSIG = 1
STOP_STAGE = {"bridge": 0, "autopilot": 1, "sitl": 2}
"""The stage in which `ProcessGroup.stop` stops a child of `start_vehicle`, by role (lower first); others: 0."""


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def _child_setup(cpus: frozenset[int] | None) -> Callable[[], None]:
    """What the child runs between fork and exec: die with its parent, and run on `cpus` if given."""
    def setup() -> None:
        _die_with_parent()
        if cpus:
            try:
                os.sched_setaffinity(0, cpus)
            except OSError:  # a CPU set the platform refuses: the scheduler places the child
                pass
    return setup


CPU_LAYOUTS = ("shared", "split", "free")
"""Where a vehicle's two lockstep processes run (`place_vehicle`): `shared` both on one CPU (vehicle i on the
i-th), `split` the plant and the autopilot on CPUs of their own, each spinning on the lockstep link before it
blocks (two free CPUs per vehicle), `free` wherever the scheduler puts them (docs/performance.md §3)."""
SPLIT_SPIN_US = 2000
"""How long each process of a `split` vehicle polls the lockstep link before it blocks (us): longer than the
other process's step (plant ~0.5 ms, autopilot control ~0.4 ms in the loop), so the wake-up of a halted CPU is
paid only after a slow step."""


@dataclass(frozen=True)
class CpuPlacement:
    """The CPUs of one vehicle's plant and autopilot (None: anywhere) and their lockstep spin (us, 0: block)."""

    plant: frozenset[int] | None = None
    autopilot: frozenset[int] | None = None
    spin_us: int = 0


def place_vehicle(index: int, layout: str = "shared", vehicles: int = 1) -> CpuPlacement:
    """Vehicle `index` of `vehicles` in CPU `layout` (`CPU_LAYOUTS`), over this process's allowed CPUs.

    `shared`: the i-th allowed CPU, cyclically, for both processes: they alternate in lockstep, so one CPU
    serves both at no loss; on a virtual machine an idle CPU halts and waking it costs more than a context
    switch (paper mission, this 2-core VM: 5.1x real time shared vs 4.0x free). `split`: CPUs 2i and 2i + 1,
    each process spinning `SPLIT_SPIN_US` on the link (the autopilot's GCS work then overlaps the plant's
    step); ValueError unless there are two allowed CPUs per vehicle. One CPU, or no CPU affinity on the
    platform: no pinning."""
    if layout not in CPU_LAYOUTS:
        raise ValueError(f"CPU layout {layout!r}: expected one of {', '.join(CPU_LAYOUTS)}")
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if layout == "split":
        if len(allowed) < 2 * vehicles:
            raise ValueError(f"CPU layout split needs two CPUs per vehicle: {vehicles} vehicle(s), "
                             f"{len(allowed)} CPU(s) allowed; use --cpu-layout shared")
        return CpuPlacement(frozenset({allowed[2 * index]}), frozenset({allowed[2 * index + 1]}), SPLIT_SPIN_US)
    if layout == "free" or len(allowed) < 2:
        return CpuPlacement()
    cpu = frozenset({allowed[index % len(allowed)]})
    return CpuPlacement(cpu, cpu)


@dataclass
class Child:
    """One started process: its argv, where its output goes, when it started (time.monotonic(), s)."""

    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen
    started_s: float
    ready_text: str | None = None
    stop_stage: int = 0  # `ProcessGroup.stop` stops the lower stages first


@dataclass
class ProcessGroup:
    """The processes of one run. Use as a context manager: leaving it stops every child."""

    run_dir: Path
    env: dict[str, str] | None = None  # the children's environment (None: this process's)
    children: dict[str, Child] = field(default_factory=dict)

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self, name: str, args: list[str], cpus: frozenset[int] | None = None, stop_stage: int = 0) -> Child:
        """Start `python -m avvms <args>` as child `name` (on `cpus` if given, stopped in `stop_stage`); output goes
        to <run_dir>/<name>.out."""
        argv = [sys.executable, "-m", "avvms", *args]
        self.run_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.run_dir / f"{name}.out"
        out = open(log_path, "wb")  # noqa: SIM115 - owned by the child for its lifetime
        child_env = dict(os.environ if self.env is None else self.env)
        child_env.setdefault("PYTHONUNBUFFERED", "1")
        proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=child_env, preexec_fn=_child_setup(cpus))
        out.close()
        child = Child(name, argv, log_path, proc, time.monotonic(), stop_stage=stop_stage)
        self.children[name] = child
        log.info("started %s (pid %d): %s", name, proc.pid, " ".join(args))
        return child

    def wait_ready(self, name: str, text: str, timeout_s: float = 60.0) -> str:
        """Wait until child `name` prints a line containing `text`; returns that line."""
        child = self.children[name]
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in child.log_path.read_text(errors="replace").splitlines():
                if text in line:
                    child.ready_text = line
                    return line
            if child.process.poll() is not None:
                raise RuntimeError(f"{name} exited with code {child.process.returncode} before it was ready; "
                                   f"see {child.log_path}:\n{self.tail(name)}")
            time.sleep(0.05)
        raise TimeoutError(f"{name} not ready after {timeout_s} s (waiting for {text!r}); see {child.log_path}")

    def forget(self, name: str) -> None:
        """Stop child `name` if it runs and drop it from the group (its log file stays)."""
        child = self.children.pop(name)
        if child.process.poll() is None:
            child.process.kill()
        child.process.wait()

    def tail(self, name: str, lines: int = 15) -> str:
        return "\n".join(self.children[name].log_path.read_text(errors="replace").splitlines()[-lines:])

    def first_dead(self) -> Child | None:
        """The first child that has exited, if any."""
        for child in self.children.values():
            if child.process.poll() is not None:
                return child
        return None

    def stop(self, timeout_s: float = 5.0) -> dict[str, int]:
        """Stop every child, stage by stage (`Child.stop_stage`, lowest first): SIGTERM the stage's children, then
        SIGKILL the ones still running after `timeout_s`. Returns each child's exit code (negative: the signal that
        ended it; -9 after the SIGKILL)."""
        for stage in sorted({c.stop_stage for c in self.children.values()}):
            running = [c for c in self.children.values() if c.stop_stage == stage and c.process.poll() is None]
            for child in running:
                child.process.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + timeout_s
            for child in running:
                try:
                    child.process.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    log.warning("%s did not stop on SIGTERM; killing it", child.name)
                    child.process.kill()
                    child.process.wait()
        return {name: c.process.returncode for name, c in self.children.items()}


@dataclass(frozen=True)
class VehicleLaunch:
    """One vehicle's processes. `hil` is the HIL URL before the instance offset (None: a free loopback port,
    retried if another process takes it first; instance 0 only); `gcs`/`api`/`bridge_out` the autopilot's
    MAVLink endpoints (None: its defaults, docs/interfaces.md §1); `*_args` go after the launcher's flags; the bridge
    starts only with `bridge_args` not None. Children are named sitl<suffix>, autopilot<suffix>, bridge<suffix>;
    every child gets `--log-dir log_dir` and `--instance instance` (so the plant writes its truth log there).
    `estimator` goes to the autopilot (`--estimator`); "truth" also starts the plant with `--truth-link`, the
    ground truth the truth estimator reads."""

    log_dir: Path
    hil: str | None = None
    instance: int = 0
    gcs: str | None = None
    api: str | None = None
    bridge_out: str | None = None
    sitl_args: tuple[str, ...] = ()
    autopilot_args: tuple[str, ...] = ()
    bridge_args: tuple[str, ...] | None = None
    suffix: str = ""
    estimator: str = "ekf"
    wait_autopilot: bool = True  # wait for its AUTOPILOT_READY line (False: return once it is started)
    placement: CpuPlacement = CpuPlacement()  # the plant's and the autopilot's CPUs and spin (`place_vehicle`)
    ready_timeout_s: float = 60.0


@dataclass(frozen=True)
class VehicleEndpoints:
    """Where a started vehicle is: the plant's HIL URL (as it printed it), the autopilot's MAVLink outputs
    (instance offset applied) and its children."""

    hil: str
    gcs: str
    api: str
    bridge_out: str
    sitl: Child
    autopilot: Child
    bridge: Child | None


def child_args(launch: VehicleLaunch, hil: str) -> dict[str, list[str]]:
    """The `python -m avvms` arguments of each child of `launch` with the plant on `hil` (a URL template)."""
    common = ["--instance", str(launch.instance), "--log-dir", str(launch.log_dir)]
    truth_link = ["--truth-link"] if launch.estimator == "truth" else []
    spin = ["--lockstep-spin-us", str(launch.placement.spin_us)] if launch.placement.spin_us else []
    sitl = ["sitl", "--hil", hil, *common, *truth_link, *spin, *launch.sitl_args]
    autopilot = ["autopilot", "--hil", hil]
    for flag, url in (("--gcs", launch.gcs), ("--api", launch.api), ("--bridge-out", launch.bridge_out)):
        if url is not None:
            autopilot += [flag, url]
    out = {"sitl": sitl,
           "autopilot": [*autopilot, *common, "--estimator", launch.estimator, *spin, *launch.autopilot_args]}
    if launch.bridge_args is not None:
        out["bridge"] = ["bridge", *common, *launch.bridge_args]
    return out


def _start_sitl(group: ProcessGroup, launch: VehicleLaunch, attempts: int = 3) -> tuple[str, Child]:
    """Start the plant and wait until it listens; returns (HIL URL, child). A free port lost to another
    process between the pick and the bind (`LOST_PORT`) is retried with a new one."""
    name = f"sitl{launch.suffix}"
    for attempt in range(attempts):
        hil = launch.hil or f"tcp://{LOOPBACK}:{free_tcp_port()}"
        child = group.start(name, child_args(launch, hil)["sitl"], cpus=launch.placement.plant,
                            stop_stage=STOP_STAGE["sitl"])
        try:
            line = group.wait_ready(name, SITL_READY, timeout_s=launch.ready_timeout_s)
        except RuntimeError:
            if launch.hil is not None or LOST_PORT not in group.tail(name) or attempt == attempts - 1:
                raise
            group.forget(name)
            continue
        return line.split(SITL_READY, 1)[1].split()[0], child
    raise AssertionError("unreachable")


def start_vehicle(group: ProcessGroup, launch: VehicleLaunch) -> VehicleEndpoints:
    """The start-up sequence of one vehicle in `group`: plant, autopilot, bridge (see `VehicleLaunch`).
    Raises RuntimeError (a child exited) or TimeoutError (not ready in time) with the child's log tail."""
    if launch.hil is None and launch.instance != 0:
        raise ValueError("a free HIL port is picked for instance 0 only; give the HIL URL of a fleet")
    listening, sitl = _start_sitl(group, launch)
    hil = launch.hil or listening  # the template: the children apply the instance offset themselves
    args = child_args(launch, hil)
    autopilot = group.start(f"autopilot{launch.suffix}", args["autopilot"], cpus=launch.placement.autopilot,
                            stop_stage=STOP_STAGE["autopilot"])
    if launch.wait_autopilot:
        group.wait_ready(autopilot.name, AUTOPILOT_READY, timeout_s=launch.ready_timeout_s)
    bridge = None
    if "bridge" in args:
        bridge = group.start(f"bridge{launch.suffix}", args["bridge"], stop_stage=STOP_STAGE["bridge"])
        group.wait_ready(bridge.name, BRIDGE_READY, timeout_s=launch.ready_timeout_s)

    def out(url: str | None, default: str) -> str:
        return str(links.instance_url(url or default, launch.instance))

    return VehicleEndpoints(listening, out(launch.gcs, links.DEFAULT_GCS), out(launch.api, links.DEFAULT_API),
                            out(launch.bridge_out, links.DEFAULT_BRIDGE_OUT), sitl, autopilot, bridge)

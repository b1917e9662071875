"""Autopilot benchmark: µs per control step for each stage (median, p99) and the paper scenario's real-time factor.

Run: `python -m avvms.bench.autopilot [--calls N] [--no-scenario]`. A script, not a test: the numbers depend
on the machine and its load. The stages alone are timed by `avvms.bench.autopilot_stages`. The whole step
is `AutopilotLoop.step` in the paper script, run in process against the SITL stepper (no HIL socket, the lead's
debug-harness way), with the stages inside the loop timed by wrapping the loop's own objects; the HIL figure
runs the real `avvms sitl` + `avvms autopilot` through the scenario runner (its wall time includes the
autopilot's start-up). The in-process loop is configured as `avvms autopilot` runs under the scenario runner:
the three GCS links (gcs, api, bridge with its control-rate streams; here to local sockets drained after each
step), the time-series recorder and the tlog (`--no-gcs`: neither). "loop overhead" is the step outside
`Estimator.update` and `Commander.step` (EE kinematics, snapshot, GCS server, recorder, navigator, script);
"ee kinematics", "snapshot", "gcs server" and "recorder" are its parts after the answer (`AutopilotLoop.publish`).

Profile the loop (cProfile, in process): `python -m cProfile -o /tmp/ap.prof -m avvms.bench.autopilot --calls 500
--no-scenario --max-sim-s 60`, then `python -c "import pstats; pstats.Stats('/tmp/ap.prof').sort_stats('tottime')
.print_stats(30)"`; or sample it with py-spy: `py-spy record -o /tmp/ap.svg -- python -m avvms.bench.autopilot
--calls 500 --no-scenario`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path

import numpy as np

from avvms.bench.autopilot_stages import (
    DT_S,
    air_references,
    bench_allocation,
    bench_control,
    bench_estimate,
    bench_guidance,
    bench_ik,
    decode,
    perturbed_states,
    sitl_stepper,
    stats_us,
)


class InLoopTimer:
    """Times the stages inside `AutopilotLoop.step` by wrapping the bound methods of the loop's own objects."""

    def __init__(self) -> None:
        self.step_ns: dict[str, int] = {}  # per-stage sums over the current step
        self._wrapped: set[int] = set()

    def wrap(self, obj, method: str, stage: str) -> None:
        if id(obj) in self._wrapped:
            return
        self._wrapped.add(id(obj))
        inner = getattr(obj, method)

        def timed(*args, **kwargs):
            t0 = time.perf_counter_ns()
            try:
                return inner(*args, **kwargs)
            finally:
                self.step_ns[stage] = self.step_ns.get(stage, 0) + time.perf_counter_ns() - t0

        setattr(obj, method, timed)

    def wrap_task(self, task) -> None:
        """The active task's trajectory sampling and, for the end-effector task, its IK solver."""
        if hasattr(task, "trajectory"):
            self.wrap(task.trajectory, "sample", "trajectory sample")
        if hasattr(task, "solver"):
            self.wrap(task.solver, "step", "ik")


def gcs_sinks(stack: ExitStack) -> tuple[list, list[socket.socket]]:
    """The autopilot's three GCS links (`default_link_specs`, bridge at the control rate) pointed at bound local
    UDP sockets: (link specs, sockets to drain)."""
    from autopilot.gcs.dispatcher import default_link_specs

    socks = []
    for _ in range(3):
        sock = stack.enter_context(socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
        socks.append(sock)
    urls = [f"udpout://127.0.0.1:{sock.getsockname()[1]}" for sock in socks]
    return default_link_specs(*urls, control_rate_hz=1.0 / DT_S), socks


def drain(socks: list[socket.socket]) -> None:
    for sock in socks:
        try:
            while sock.recv(65536):
                pass
        except BlockingIOError:
            pass


def run_in_process(seed: int, n: int, step_phase: str, max_sim_s: float, gcs: bool = True) -> tuple[dict, dict]:
    """The paper script in process (SITL stepper + AutopilotLoop, no HIL socket; with `gcs` the GCS links,
    recorder and tlog of the real process); loop.step timed per phase, and its stages inside the loop during
    `step_phase`."""
    with ExitStack() as stack:
        tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="avvms-bench-loop-")))
        links, socks = gcs_sinks(stack) if gcs else ([], [])
        return _run_in_process(seed, n, step_phase, max_sim_s, links, socks, tmp if gcs else None)


def _run_in_process(seed: int, n: int, step_phase: str, max_sim_s: float, links: list, socks: list,
                    out_dir: Path | None) -> tuple[dict, dict]:
    from autopilot.loop import AutopilotConfig, AutopilotLoop
    from autopilot.modes.navigation import Domain
    from autopilot.scenarios.paper import CURRENT_NED_M_S, PaperScript
    from mav_bridge.hil import HilCodec, SensorFrameAssembler

    stepper, desc = sitl_stepper(seed)
    stepper.plant.world.set_current(np.array(CURRENT_NED_M_S))
    script = PaperScript(desc, dt_s=DT_S)
    files = {} if out_dir is None else {"record_path": out_dir / "timeseries.csv", "tlog_path": out_dir / "a.tlog"}
    loop = AutopilotLoop(desc, AutopilotConfig(domain=Domain.DRIVE, controller="smc", control_period_s=DT_S,
                                               gcs_links=links, **files), script)
    timer = InLoopTimer()
    timer.wrap(loop.estimator, "update", "estimate")
    for ctrl in loop.stack.controllers.values():
        timer.wrap(ctrl, "compute", "controller")
    timer.wrap(loop.stack.allocator, "allocate", "allocation")
    timer.wrap(loop.commander, "step", "commander.step")
    timer.wrap(loop._ee_kinematics, "evaluate", "ee kinematics")
    if loop.gcs is not None:
        timer.wrap(loop._snapshots, "build", "snapshot")
        timer.wrap(loop.gcs, "step", "gcs server")
    if loop.recorder is not None:
        timer.wrap(loop, "_record", "recorder")
    codec, assembler = HilCodec(), SensorFrameAssembler()
    per_phase: dict[str, list[int]] = {}
    in_loop: dict[str, list[int]] = {}
    plant_ns: list[int] = []
    wall0 = time.perf_counter()
    while not script.finished and stepper.time_usec * 1e-6 < max_sim_s:
        frame = decode(codec, assembler, stepper.frame_bytes)
        if loop.commander.task is not None:
            timer.wrap_task(loop.commander.task)
        timer.step_ns.clear()
        t0 = time.perf_counter_ns()
        motor, bevel, torque = loop.step(frame)
        t1 = time.perf_counter_ns()
        stepper.advance(motor, np.clip(bevel, -np.pi, np.pi), torque)
        plant_ns.append(time.perf_counter_ns() - t1)
        drain(socks)
        per_phase.setdefault(script.phase, []).append(t1 - t0)
        if script.phase == step_phase and len(per_phase[step_phase]) <= n:
            ns = timer.step_ns
            stages = sum(ns.get(k, 0) for k in ("estimate", "trajectory sample", "ik", "controller", "allocation"))
            overhead = t1 - t0 - ns.get("estimate", 0) - ns.get("commander.step", 0)
            for stage, value in {**ns, "rest": t1 - t0 - stages, "loop overhead": overhead}.items():
                in_loop.setdefault(stage, []).append(value)
    wall = time.perf_counter() - wall0
    if loop.recorder is not None:
        loop.recorder.close()
    if loop.gcs is not None:
        loop.gcs.close()
    sim = stepper.time_usec * 1e-6
    results = {}
    for phase in dict.fromkeys(("land", "air", "water", step_phase)):
        if phase in per_phase:
            main = " (the whole-step figure)" if phase == step_phase else ""
            results[f"autopilot step [{phase}]"] = stats_us(per_phase[phase][:n], f"AutopilotLoop.step{main}")
    notes = {"estimate": f"{type(loop.estimator).__name__}.update",
             "trajectory sample": "task trajectory.sample, summed per step",
             "ik": "EndEffectorTask's IkSolver.step", "controller": "controller.compute",
             "allocation": "QpAllocator.allocate",
             "commander.step": "Commander.step (task reference, IK, controller, allocation, stack glue)",
             "rest": "the step minus the above (commander, script, B, motor map, snapshot, GCS, recorder)",
             "loop overhead": "the step outside Estimator.update and Commander.step (snapshot, GCS, recorder, ...)",
             "ee kinematics": "EndEffectorKinematics.evaluate (EE pose + twist, reference EE pose: one compiled pass)",
             "snapshot": "SnapshotBuilder.build (the GCS side's VehicleSnapshot)",
             "gcs server": "GcsServer.step (3 links; the snapshot is built outside it)",
             "recorder": "AutopilotLoop._record (row into the recorder; its EE poses come from ee kinematics)"}
    for stage in notes:
        if stage in in_loop:
            results[f"in {step_phase}: {stage}"] = stats_us(in_loop[stage], notes[stage])
    results["plant step (sitl)"] = stats_us(plant_ns[:n], "PlantStepper.advance (physics + sensors + encode)")
    rtf = {"sim_s": sim, "wall_s": wall, "real_time_factor": sim / wall, "completed": script.finished,
           "final_phase": script.phase, "current_ned_m_s": list(CURRENT_NED_M_S)}
    return results, rtf


def run_hil(seed: int, out_dir: Path) -> dict:
    """The paper scenario over the real HIL link (runner); without --current if `avvms sitl` lacks it."""
    from avvms.scenarios.runner import run_scenario
    from avvms.scenarios.specs import PAPER as SPEC

    quiet = lambda _msg: None  # noqa: E731
    note = "run_scenario(SPEC, ['smc']): real avvms sitl + avvms autopilot, free-run (--speed 0)"
    try:
        report = run_scenario(SPEC, ["smc"], out_dir / "with_current", seed=seed, progress=quiet)
    except RuntimeError as exc:
        if "--current" not in str(exc):
            raise
        args, i = list(SPEC.sitl_args), SPEC.sitl_args.index("--current")
        del args[i:i + 2]
        note = ("avvms sitl rejected --current, so the two processes ran WITHOUT the current "
                "(run_scenario with SPEC minus --current): " + str(exc).strip().splitlines()[-1][:160])
        report = run_scenario(replace(SPEC, sitl_args=tuple(args)), ["smc"], out_dir / "no_current", seed=seed,
                              progress=quiet)
    smc = report["controllers"]["smc"]
    return {"sim_s": smc["sim_s"], "wall_s": smc["wall_s"], "real_time_factor": smc["real_time_factor"],
            "note": note}


def header() -> dict:
    import osqp
    import pinocchio as pin

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).resolve().parents[2], timeout=5).stdout.strip()
    except OSError:
        commit = ""
    return {"python": platform.python_version(), "numpy": np.__version__, "pinocchio": pin.__version__,
            "osqp": osqp.__version__, "nproc": len(os.sched_getaffinity(0)), "machine": platform.machine(),
            "loadavg_1m": round(os.getloadavg()[0], 2), "commit": commit,
            "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def print_report(head: dict, stages: dict, rtf: dict) -> None:
    print("AVVMS autopilot benchmark  " + "  ".join(f"{k} {v}" for k, v in head.items()))
    width = max(len(k) for k in stages) + 2
    print(f"{'stage':{width}s}  {'median_us':>10s}  {'p99_us':>10s}  {'calls':>6s}  note")
    for name, s in stages.items():
        name = "  " + name if name.startswith("in ") else name
        print(f"{name:{width}s}  {s['median_us']:10.1f}  {s['p99_us']:10.1f}  {s['calls']:6d}  {s['note']}")
    for name, r in rtf.items():
        if "error" in r:
            print(f"real-time factor {name}: FAILED ({r['error']})")
            continue
        extra = {k: v for k, v in r.items() if k not in ("sim_s", "wall_s", "real_time_factor")}
        print(f"real-time factor {name}: {r['real_time_factor']:.2f}  (sim {r['sim_s']:.1f} s / wall "
              f"{r['wall_s']:.1f} s)  {json.dumps(extra)}")
    print("BENCH_JSON " + json.dumps({"header": head, "stages": stages, "real_time_factor": rtf}))


def main(argv: list[str] | None = None) -> int:
    import logging

    parser = argparse.ArgumentParser(prog="python -m avvms.bench.autopilot", description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=3000, help="calls per stage (default 3000 = 24 s of steps)")
    parser.add_argument("--seed", type=int, default=1, help="plant and noise seed")
    parser.add_argument("--no-scenario", action="store_true", help="skip the paper scenario over the HIL link")
    parser.add_argument("--step-phase", default="water", help="phase of the whole-step figure (default water)")
    parser.add_argument("--max-sim-s", type=float, default=400.0,
                        help="stop the in-process paper run after this much vehicle time (default: to the end)")
    parser.add_argument("--out", default=None, help="keep the HIL run directory here (default: a temp dir)")
    parser.add_argument("--no-gcs", action="store_true",
                        help="in-process loop without GCS links, recorder and tlog (the bare control loop)")
    args = parser.parse_args(argv)
    if args.calls < 1:
        parser.error("--calls must be >= 1")
    logging.basicConfig(level=logging.ERROR, stream=sys.stderr)
    from autopilot.vehicle.loader import load_description

    desc = load_description()
    rng = np.random.default_rng(args.seed)
    n = args.calls
    stepper, _ = sitl_stepper(args.seed, truth_link=True)
    estimate, p_start = bench_estimate(stepper, desc, n)
    ik, water_refs = bench_ik(desc, n)
    guidance = bench_guidance(desc, p_start, n)
    land_refs, air_refs = air_references(desc, p_start, n)
    cases = {name: (refs, perturbed_states(refs, rng)) for name, refs in
             (("land", land_refs), ("air", air_refs), ("water", water_refs))}
    control, wrenches = bench_control(desc, cases, n)
    allocation = bench_allocation(desc, wrenches, n, rng)
    in_process, rtf_in = run_in_process(args.seed, n, args.step_phase, args.max_sim_s, not args.no_gcs)
    stages = {**estimate, **guidance, **ik, **control, **allocation, **in_process}
    rtf = {"in-process (no sockets)": rtf_in}
    if not args.no_scenario:
        try:
            if args.out:
                rtf["HIL link"] = run_hil(args.seed, Path(args.out))
            else:
                with tempfile.TemporaryDirectory(prefix="avvms-bench-") as tmp:
                    rtf["HIL link"] = run_hil(args.seed, Path(tmp))
        except (RuntimeError, TimeoutError, OSError, KeyError) as exc:
            rtf["HIL link"] = {"error": str(exc).strip().splitlines()[0][:300]}
    print_report(header(), stages, rtf)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

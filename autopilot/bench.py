"""Autopilot benchmark: µs per control step for each stage (median, p99) and the paper scenario's real-time factor.

Run: `cd /work/main && python -m autopilot.bench [--calls N] [--no-scenario]`. A script, not a test: the
numbers depend on the machine and its load. Stage inputs are real: sensor frames decoded from the plant's
HIL bytes, the paper's water trajectory (IK), references and perturbed states along the paper's air and
water paths (controllers, the ones `ControlStack` builds), the SMC's wrenches at noisy measured bevels
(allocation). The whole step is `AutopilotLoop.step` in the paper script, run in process against the SITL
stepper (no sockets, the lead's debug-harness way), with the stages inside the loop timed by wrapping the
loop's own objects; the HIL figure runs the real `avvms sitl` + `avvms autopilot` through the scenario
runner (its wall time includes the autopilot's start-up).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

DT_S = 0.008


def stats_us(samples_ns: list[int], note: str = "") -> dict:
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)), "calls": int(a.size),
            "note": note}


def time_calls(fn: Callable[[int], object], n: int) -> list[int]:
    samples = []
    for k in range(n):
        t0 = time.perf_counter_ns()
        fn(k)
        samples.append(time.perf_counter_ns() - t0)
    return samples


def _sitl_stepper(seed: int):
    from sitl.cli import add_arguments, build_stepper

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return build_stepper(parser.parse_args(["--world", "amphibious", "--domain", "drive", "--seed", str(seed)]))


def _decode(codec, assembler, data: bytes):
    frame = None
    for msg in codec.parse(data):
        frame = assembler.add(msg) or frame
    return frame


def bench_estimate(stepper, desc, n: int) -> tuple[dict, np.ndarray]:
    """HIL decode and TruthEstimator.update on frames the plant encoded (64 steps, cycled)."""
    from autopilot.estimation.truth import TruthEstimator
    from autopilot.loop import AutopilotConfig
    from mav_bridge.hil import GeodeticOrigin, HilCodec, SensorFrameAssembler

    blobs = []
    for _ in range(64):
        blobs.append(stepper.frame_bytes)
        stepper.advance(np.zeros(6), desc.drives.bevel_for_domain("drive"), np.zeros(6))
    codec, assembler = HilCodec(), SensorFrameAssembler()
    frames = []
    decode = time_calls(lambda k: frames.append(_decode(codec, assembler, blobs[k % 64])), n)
    estimator = TruthEstimator(GeodeticOrigin(*AutopilotConfig().home))
    update = time_calls(lambda k: estimator.update(frames[k]), n)
    p0 = estimator.update(frames[0]).position_ned
    return {"hil_decode": stats_us(decode, "codec.parse + SensorFrameAssembler"),
            "estimate": stats_us(update, "TruthEstimator.update")}, p0


def paper_water_task(desc):
    """The paper's water-phase IK model, start configuration and end-effector trajectory (as PaperScript)."""
    import pinocchio as pin

    from autopilot.ik.wpi import build_ik_model
    from autopilot.scenarios.paper import PaperPlan
    from autopilot.trajectory.orientation import PoseTrajectory, SlerpTrajectory
    from autopilot.trajectory.spline import SplineTrajectory
    from autopilot.vehicle.rigid_body import end_effector_pose, neutral_configuration

    plan = PaperPlan()
    ik = build_ik_model(desc, DT_S, posture_rad=plan.q_work, posture_gain=plan.posture_gain)
    p_work = np.array([*plan.water_xy, plan.water_surface_z + plan.work_depth_m])
    q0 = neutral_configuration(ik.model, p_work, np.array(plan.q_work))
    ee0 = end_effector_pose(ik.model, ik.model.createData(), q0)
    rot0 = pin.Quaternion(ee0[6], *ee0[3:6]).toRotationMatrix()
    times = np.asarray(plan.ee_times_s, dtype=float)
    traj = PoseTrajectory(SplineTrajectory(times, ee0[:3] + np.asarray(plan.ee_offsets_m, dtype=float)),
                          SlerpTrajectory(times[[0, -1]], np.stack([rot0, rot0])))
    return ik, q0, traj, plan


def bench_ik(desc, n: int) -> tuple[dict, list]:
    """IkSolver.step (all four methods) along the paper's water trajectory, restarted at its end; returns the
    wpi+exact references."""
    from autopilot.control.base import Reference
    from autopilot.ik.solver import IkSolver

    ik, q0, traj, plan = paper_water_task(desc)
    steps = int(round(plan.water_s / DT_S))
    samples = [traj.sample(k * DT_S) for k in range(steps + 1)]
    free = [not any(a <= k * DT_S < b for a, b in plan.hover_windows_s) for k in range(steps)]
    results, references = {}, []
    for method in ("wpi+exact", "qp+exact", "wpi", "qp"):
        solver = IkSolver(ik, q0, method)
        outs = []

        def step(k: int, s=solver, outs=outs) -> None:
            i = k % steps
            if i == 0 and k > 0:
                s.reset(q0)
            outs.append(s.step(samples[i], samples[i + 1], vehicle_free=free[i]))

        t = time_calls(step, n)
        used = np.mean([o.exact_used for o in outs])
        iters = np.mean([o.exact_iterations for o in outs])
        results[f"ik {method}"] = stats_us(t, f"water trajectory; exact stage used {used:.0%}, {iters:.1f} it")
        if method == "wpi+exact":
            references = [Reference(o.xi_d, o.zeta_d, o.zeta_dot_d) for o in outs]
    return results, references


def air_references(desc, p_start: np.ndarray, n: int) -> tuple[list, list]:
    """References of the paper's land and air paths (as PaperScript builds them), n of each."""
    from autopilot.guidance.tasks import VehicleTrajectoryTask
    from autopilot.scenarios.paper import PaperPlan
    from autopilot.trajectory.orientation import PoseTrajectory, YawTrajectory
    from autopilot.trajectory.spline import SplineTrajectory

    plan = PaperPlan()
    offset = p_start - np.asarray(plan.land_paper[0])

    def task(points, duration):
        traj = PoseTrajectory(SplineTrajectory(np.array([0.0, duration]), np.asarray(points) + offset),
                              YawTrajectory(np.array([0.0, duration]), np.zeros(2)))
        return VehicleTrajectoryTask(traj, np.array(desc.arm.stow_rad), 0.0)

    land, air = task(plan.land_paper, plan.land_s), task(plan.air_paper, plan.air_s)
    return ([land.reference((k * DT_S) % plan.land_s) for k in range(n)],
            [air.reference((k * DT_S) % plan.air_s) for k in range(n)])


def perturbed_states(references: list, rng: np.random.Generator) -> list:
    """Estimates near each reference: 1 cm / 0.01 rad / 0.01 (m, rad)/s of seeded noise."""
    from autopilot.control.base import StateEstimate

    states = []
    for r in references:
        q = r.q + np.r_[rng.normal(0, 0.01, 7), rng.normal(0, 0.01, 6)]
        q[3:7] /= np.linalg.norm(q[3:7])
        states.append(StateEstimate(q, r.v + rng.normal(0, 0.01, 12)))
    return states


def bench_control(desc, cases: dict, n: int) -> tuple[dict, dict]:
    """Controllers as `ControlStack` builds them; returns timings and the SMC wrenches per domain."""
    from autopilot.modes.navigation import Domain
    from autopilot.stack import ControlStack

    smc, pid = ControlStack(desc, controller="smc", dt_s=DT_S), ControlStack(desc, controller="pid", dt_s=DT_S)
    results, wrenches = {}, {}
    rows = [("smc air (vehicle, arm locked)", smc, Domain.FLY, "air"), ("smc water (full 12 DOF)", smc, Domain.SWIM,
            "water"), ("pid air", pid, Domain.FLY, "air"), ("pid water", pid, Domain.SWIM, "water"),
            ("land (skid steer)", smc, Domain.DRIVE, "land")]
    for name, stack, domain, case in rows:
        refs, states = cases[case]
        ctrl = stack.controllers[domain]
        outs: list = []

        def compute(k: int, c=ctrl, r=refs, x=states, o=outs) -> None:
            o.append(c.compute(r[k], x[k]).wrench_body)

        t = time_calls(compute, n)
        results[name] = stats_us(t, f"{type(ctrl).__name__}.compute, paper {case} path")
        if stack is smc:
            wrenches[domain] = outs
    return results, wrenches


def bench_allocation(desc, wrenches: dict, n: int, rng: np.random.Generator) -> dict:
    """QpAllocator.allocate with B at the fly / swim bevels + 0.01 rad noise, for the SMC's wrenches."""
    from autopilot.allocation.effectiveness import compute_effectiveness, role_moment_constant, thrust_limits
    from autopilot.allocation.qp import QpAllocator
    from autopilot.modes.navigation import Domain

    drives = desc.drives
    weight = desc.total_mass_kg * desc.environment.gravity_m_s2
    results = {}
    saturated = [np.array([0.5, 0.0, -2.0 * weight, 0.2 * np.sin(0.02 * k), 0.0, 0.1]) for k in range(n)]
    for name, bevels, role, taus in (("fly", "fly", "rotor", wrenches[Domain.FLY]),
                                     ("swim", "swim", "thruster", wrenches[Domain.SWIM]),
                                     ("fly saturated", "fly", "rotor", saturated)):
        beta = drives.bevel_for_domain(bevels)
        kappa = role_moment_constant(drives, role)
        b_list = [compute_effectiveness(drives, beta + rng.normal(0, 0.01, 6), kappa) for _ in range(64)]
        lim, alloc = thrust_limits(drives, role), QpAllocator()
        status: list[str] = []

        def allocate(k: int, a=alloc, b=b_list, lo=lim.min_n, hi=lim.max_n, w=taus, s=status) -> None:
            s.append(a.allocate(b[k % 64], lo, hi, w[k]).status)

        t = time_calls(allocate, n)
        osqp_share = np.mean([s != "exact" for s in status])
        results[f"allocation {name}"] = stats_us(t, f"QpAllocator.allocate, {role}s; OSQP path {osqp_share:.0%}")
    eff = time_calls(lambda k: compute_effectiveness(drives, beta, kappa), n)
    results["effectiveness B(beta)"] = stats_us(eff, "compute_effectiveness")
    return results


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


def run_in_process(seed: int, n: int, step_phase: str, max_sim_s: float) -> tuple[dict, dict]:
    """The paper script in process (SITL stepper + AutopilotLoop, no sockets); loop.step timed per phase,
    and its stages inside the loop during `step_phase`."""
    from autopilot.loop import AutopilotConfig, AutopilotLoop
    from autopilot.modes.navigation import Domain
    from autopilot.scenarios.paper import CURRENT_NED_M_S, PaperScript
    from mav_bridge.hil import HilCodec, SensorFrameAssembler

    stepper, desc = _sitl_stepper(seed)
    stepper.plant.world.set_current(np.array(CURRENT_NED_M_S))
    script = PaperScript(desc, dt_s=DT_S)
    loop = AutopilotLoop(desc, AutopilotConfig(domain=Domain.DRIVE, controller="smc", control_period_s=DT_S), script)
    timer = InLoopTimer()
    timer.wrap(loop.estimator, "update", "estimate")
    for ctrl in loop.stack.controllers.values():
        timer.wrap(ctrl, "compute", "controller")
    timer.wrap(loop.stack.allocator, "allocate", "allocation")
    codec, assembler = HilCodec(), SensorFrameAssembler()
    per_phase: dict[str, list[int]] = {}
    in_loop: dict[str, list[int]] = {}
    plant_ns: list[int] = []
    wall0 = time.perf_counter()
    while not script.finished and stepper.time_usec * 1e-6 < max_sim_s:
        frame = _decode(codec, assembler, stepper.frame_bytes)
        if loop.commander.task is not None:
            timer.wrap_task(loop.commander.task)
        timer.step_ns.clear()
        t0 = time.perf_counter_ns()
        motor, bevel, torque = loop.step(frame)
        t1 = time.perf_counter_ns()
        stepper.advance(motor, np.clip(bevel, -np.pi, np.pi), torque)
        plant_ns.append(time.perf_counter_ns() - t1)
        per_phase.setdefault(script.phase, []).append(t1 - t0)
        if script.phase == step_phase and len(per_phase[step_phase]) <= n:
            for stage, ns in {**timer.step_ns, "rest": t1 - t0 - sum(timer.step_ns.values())}.items():
                in_loop.setdefault(stage, []).append(ns)
    wall = time.perf_counter() - wall0
    sim = stepper.time_usec * 1e-6
    results = {}
    for phase in dict.fromkeys(("land", "air", "water", step_phase)):
        if phase in per_phase:
            main = " (the whole-step figure)" if phase == step_phase else ""
            results[f"autopilot step [{phase}]"] = stats_us(per_phase[phase][:n], f"AutopilotLoop.step{main}")
    notes = {"estimate": "TruthEstimator.update", "trajectory sample": "task trajectory.sample, summed per step",
             "ik": "EndEffectorTask's IkSolver.step", "controller": "controller.compute",
             "allocation": "QpAllocator.allocate", "rest": "the step minus the above (commander, script, B, motor map)"}
    for stage in notes:
        if stage in in_loop:
            results[f"in {step_phase}: {stage}"] = stats_us(in_loop[stage], notes[stage])
    results["plant step (sitl)"] = stats_us(plant_ns[:n], "PlantStepper.advance (physics + sensors + encode)")
    rtf = {"sim_s": sim, "wall_s": wall, "real_time_factor": sim / wall, "completed": script.finished,
           "final_phase": script.phase, "current_ned_m_s": list(CURRENT_NED_M_S)}
    return results, rtf


def run_hil(seed: int, out_dir: Path) -> dict:
    """The paper scenario over the real HIL link (runner); without --current if `avvms sitl` lacks it."""
    from autopilot.scenarios.paper import SPEC
    from autopilot.scenarios.runner import run_scenario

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
                                cwd=Path(__file__).resolve().parent.parent, timeout=5).stdout.strip()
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

    parser = argparse.ArgumentParser(prog="python -m autopilot.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=3000, help="calls per stage (default 3000 = 24 s of steps)")
    parser.add_argument("--seed", type=int, default=1, help="plant and noise seed")
    parser.add_argument("--no-scenario", action="store_true", help="skip the paper scenario over the HIL link")
    parser.add_argument("--step-phase", default="water", help="phase of the whole-step figure (default water)")
    parser.add_argument("--max-sim-s", type=float, default=400.0,
                        help="stop the in-process paper run after this much vehicle time (default: to the end)")
    parser.add_argument("--out", default=None, help="keep the HIL run directory here (default: a temp dir)")
    args = parser.parse_args(argv)
    if args.calls < 1:
        parser.error("--calls must be >= 1")
    logging.basicConfig(level=logging.ERROR, stream=sys.stderr)
    from autopilot.vehicle.loader import load_description

    desc = load_description()
    rng = np.random.default_rng(args.seed)
    n = args.calls
    stepper, _ = _sitl_stepper(args.seed)
    estimate, p_start = bench_estimate(stepper, desc, n)
    ik, water_refs = bench_ik(desc, n)
    land_refs, air_refs = air_references(desc, p_start, n)
    cases = {name: (refs, perturbed_states(refs, rng)) for name, refs in
             (("land", land_refs), ("air", air_refs), ("water", water_refs))}
    control, wrenches = bench_control(desc, cases, n)
    allocation = bench_allocation(desc, wrenches, n, rng)
    in_process, rtf_in = run_in_process(args.seed, n, args.step_phase, args.max_sim_s)
    stages = {**estimate, **ik, **control, **allocation, **in_process}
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

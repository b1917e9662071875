"""The autopilot's stages timed alone (for `python -m avvms.bench.autopilot`): µs per call, median and p99.

Stage inputs are real: sensor frames decoded from the plant's HIL bytes, the paper's water trajectory (IK),
references and perturbed states along the paper's air and water paths (controllers, the ones `ControlStack`
builds), the SMC's wrenches at noisy measured bevels (allocation).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mav_bridge.defaults import DEFAULT_HOME
from sitl.stepper import PlantConfig

DT_S = 1.0 / PlantConfig.control_rate_hz  # s: the default control period, as the paper scenario runs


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


def sitl_stepper(seed: int, truth_link: bool = False):
    """The plant as `avvms sitl --world amphibious --domain drive --seed N [--truth-link]` builds it:
    (stepper, description)."""
    from sitl.stepper import build_stepper

    return build_stepper(PlantConfig(home=DEFAULT_HOME, seed=seed, world="amphibious", domain="drive",
                                     truth_link=truth_link))


def decode(codec, assembler, data: bytes):
    frame = None
    for msg in codec.parse_hil(data):
        frame = assembler.add(msg) or frame
    return frame


def bench_estimate(stepper, desc, n: int) -> tuple[dict, np.ndarray]:
    """HIL decode, then TruthEstimator.update, EkfEstimator.update and its filter alone on the same n frames the
    plant encoded, in time order (the EKF rejects re-sent frames), the vehicle at rest on the land plateau (GPS,
    pressure, mag). `stepper` must send the truth link (for the truth row and the start position)."""
    from autopilot.estimation.factory import make_estimator
    from mav_bridge.hil import GeodeticOrigin, HilCodec, SensorFrameAssembler

    blobs = []
    for _ in range(n):
        blobs.append(stepper.frame_bytes)
        stepper.advance(np.zeros(6), desc.drives.bevel_for_domain("drive"), np.zeros(6))
    codec, assembler = HilCodec(), SensorFrameAssembler()
    frames = []
    decode_ns = time_calls(lambda k: frames.append(decode(codec, assembler, blobs[k])), n)
    home = GeodeticOrigin(*DEFAULT_HOME)
    truth = make_estimator("truth", desc, home, "amphibious")
    truth_ns = time_calls(lambda k: truth.update(frames[k]), n)
    ekf = make_estimator("ekf", desc, home, "amphibious")
    ekf_ns = time_calls(lambda k: ekf.update(frames[k]), n)
    ekf_filter = make_estimator("ekf", desc, home, "amphibious").filter
    filter_ns = time_calls(lambda k: ekf_filter.step(frames[k]), n)
    p0 = truth.update(frames[0]).position_ned
    return {"hil_decode": stats_us(decode_ns, "codec.parse_hil + SensorFrameAssembler"),
            "estimate": stats_us(ekf_ns, "EkfEstimator.update (filter + detectors + outputs; the default)"),
            "estimate (ekf filter)": stats_us(filter_ns, "EkfFrameFilter.step alone (docs/estimation.md §13)"),
            "estimate (truth)": stats_us(truth_ns, "TruthEstimator.update")}, p0


def paper_water_task(desc):
    """The paper's water-phase IK model, start configuration and end-effector trajectory (as PaperScript)."""

    from autopilot.ik.wpi import build_ik_model
    from autopilot.scenarios.paper import PaperPlan, water_trajectory
    from autopilot.vehicle.rigid_body import neutral_configuration

    plan = PaperPlan()
    ik = build_ik_model(desc, DT_S, posture_rad=plan.q_work, posture_gain=plan.posture_gain)
    p_work = np.array([*plan.water_xy, plan.water_surface_z + plan.work_depth_m])
    q0 = neutral_configuration(ik.model, p_work, np.array(plan.q_work))
    return ik, q0, water_trajectory(plan, ik.model, q0), plan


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


def bench_guidance(desc, p_start: np.ndarray, n: int) -> dict:
    """Guidance alone: the paper's air path reference (VehicleTrajectoryTask.reference, one per FLY step) and the
    water end-effector trajectory sample (PoseTrajectory.sample, two per SWIM step: t_k and t_k+1)."""
    from autopilot.guidance.tasks import VehicleTrajectoryTask
    from autopilot.scenarios.paper import PaperPlan
    from autopilot.trajectory.orientation import PoseTrajectory, YawTrajectory
    from autopilot.trajectory.spline import SplineTrajectory

    plan = PaperPlan()
    points = np.asarray(plan.air_paper) + p_start - np.asarray(plan.land_paper[0])
    air = VehicleTrajectoryTask(PoseTrajectory(SplineTrajectory(np.array([0.0, plan.air_s]), points),
                                               YawTrajectory(np.array([0.0, plan.air_s]), np.zeros(2))),
                                np.array(desc.arm.stow_rad), 0.0)
    _, _, water, _ = paper_water_task(desc)
    return {"guidance air reference": stats_us(time_calls(lambda k: air.reference((k * DT_S) % plan.air_s), n),
                                               "VehicleTrajectoryTask.reference, paper air path"),
            "guidance water sample": stats_us(time_calls(lambda k: water.sample((k * DT_S) % plan.water_s), n),
                                              "PoseTrajectory.sample, paper water path (2 per step)")}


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
        qp_share = np.mean([s != "exact" for s in status])
        results[f"allocation {name}"] = stats_us(t, f"QpAllocator.allocate, {role}s; QP path {qp_share:.0%}")
    eff = time_calls(lambda k: compute_effectiveness(drives, beta, kappa), n)
    results["effectiveness B(beta)"] = stats_us(eff, "compute_effectiveness")
    results.update(bench_bevel_optimizer(desc, wrenches, n))
    return results


def bench_bevel_optimizer(desc, wrenches: dict, n: int) -> dict:
    """CA_BEVEL_OPT = 1 (docs/allocation.md §6): per control step `BevelOptimizer.update` (an outer step every
    `period_steps` calls), B at the bevels it reached and `QpAllocator.allocate`, the SMC's wrenches; the bevels
    follow the target at once (the servo within one outer step). Also the outer step alone."""
    from autopilot.allocation.bevels import BevelOptimizer
    from autopilot.allocation.effectiveness import compute_effectiveness, role_moment_constant, thrust_limits
    from autopilot.allocation.qp import QpAllocator
    from autopilot.modes.navigation import Domain

    drives = desc.drives
    results = {}
    for name, domain, role in (("fly", Domain.FLY, "rotor"), ("swim", Domain.SWIM, "thruster")):
        kappa = role_moment_constant(drives, role)
        lim, alloc = thrust_limits(drives, role), QpAllocator()
        optimizer = BevelOptimizer(drives, role, DT_S)
        taus = wrenches[domain]
        beta = [drives.bevel_for_domain(domain)]
        outer_ns: list[int] = []

        def step(k: int, o=optimizer, a=alloc, w=taus, lo=lim.min_n, hi=lim.max_n, kap=kappa, b=beta,
                 outer=outer_ns) -> None:
            t0 = time.perf_counter_ns()
            target = o.update(b[0], w[k], lo, hi)
            if k % o.settings.period_steps == 0:
                outer.append(time.perf_counter_ns() - t0)
            a.allocate(compute_effectiveness(drives, b[0], kap), lo, hi, w[k])
            b[0] = target

        t = time_calls(step, n)
        period = optimizer.settings.period_steps
        results[f"allocation {name}, energy bevels"] = stats_us(
            t, f"BevelOptimizer.update + B + QpAllocator.allocate, {role}s; outer step every {period}")
        results[f"bevel optimiser outer step {name}"] = stats_us(outer_ns, "linearisation + OSQP (6.5)")
    return results


def main(argv: list[str] | None = None) -> int:
    """`python -m avvms.bench.autopilot_stages [--calls N]`: the IK, controller and allocation stages alone (the
    estimator and the whole step: `avvms.bench.autopilot`); prints one row per stage and a BENCH_JSON line."""
    import argparse
    import json
    import logging
    import sys

    parser = argparse.ArgumentParser(prog="python -m avvms.bench.autopilot_stages", description=main.__doc__)
    parser.add_argument("--calls", type=int, default=3000, help="calls per stage (default 3000)")
    parser.add_argument("--seed", type=int, default=1, help="plant and noise seed")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR, stream=sys.stderr)
    from autopilot.vehicle.loader import load_description

    desc = load_description()
    rng = np.random.default_rng(args.seed)
    n = args.calls
    _, p_start = bench_estimate(sitl_stepper(args.seed, truth_link=True)[0], desc, 1)
    ik, water_refs = bench_ik(desc, n)
    land_refs, air_refs = air_references(desc, p_start, n)
    cases = {name: (refs, perturbed_states(refs, rng)) for name, refs in
             (("land", land_refs), ("air", air_refs), ("water", water_refs))}
    control, wrenches = bench_control(desc, cases, n)
    stages = {**bench_guidance(desc, p_start, n), **ik, **control, **bench_allocation(desc, wrenches, n, rng)}
    width = max(len(k) for k in stages) + 2
    print(f"{'stage':{width}s}  {'median_us':>10s}  {'p99_us':>10s}  {'calls':>6s}  note")
    for name, s in stages.items():
        print(f"{name:{width}s}  {s['median_us']:10.1f}  {s['p99_us']:10.1f}  {s['calls']:6d}  {s['note']}")
    print("BENCH_JSON " + json.dumps({"stages": stages}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

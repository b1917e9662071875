"""Per-call timings of the allocation and IK stages (median and p99, microseconds).

Run: `python -m autopilot.bench_stages`. A script, not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def timing_us(samples_ns: list[int]) -> dict[str, float]:
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)), "calls": int(a.size)}


def time_calls(fn: Callable[[int], object], n: int) -> dict[str, float]:
    samples = []
    for k in range(n):
        t0 = time.perf_counter_ns()
        fn(k)
        samples.append(time.perf_counter_ns() - t0)
    return timing_us(samples)


def bench_allocation(n: int = 3000) -> dict[str, dict[str, float]]:
    """QP allocator in FLY: a feasible hover sequence (exact fast path) and a saturated one (OSQP path)."""
    from autopilot.allocation.effectiveness import compute_effectiveness, thrust_limits
    from autopilot.allocation.qp import QpAllocator
    from autopilot.vehicle.loader import load_description

    desc = load_description()
    drives = desc.drives
    weight = desc.total_mass_kg * desc.environment.gravity_m_s2
    beta = drives.bevel_for_domain("fly")
    lim = thrust_limits(drives, "rotor")
    alloc = QpAllocator()

    def effectiveness(k: int) -> np.ndarray:
        return compute_effectiveness(drives, beta + 0.01 * np.sin(0.01 * k), drives.rotor_moment_constant_m)

    def feasible(k: int) -> None:
        tau = np.array([0.5 * np.sin(0.02 * k), 0.3, -weight, 0.05 * np.cos(0.03 * k), 0.02, 0.01])
        alloc.allocate(effectiveness(k), lim.min_n, lim.max_n, tau)

    def saturated(k: int) -> None:
        tau = np.array([0.5, 0.0, -2.0 * weight * (1 + 0.1 * np.sin(0.01 * k)), 0.2 * np.sin(0.02 * k), 0.0, 0.1])
        alloc.allocate(effectiveness(k), lim.min_n, lim.max_n, tau)

    return {"allocation_feasible": time_calls(feasible, n), "allocation_saturated": time_calls(saturated, n),
            "effectiveness": time_calls(effectiveness, n)}


def bench_ik(duration_s: float = 10.0) -> dict[str, dict[str, float]]:
    """IK stages along the paper's water trajectory (end effector +[2.5, -0.5, -0.2] m in 30 s)."""
    import pinocchio as pin

    from autopilot.ik.exact import solve_arm_exact
    from autopilot.ik.solver import IkSolver, target_se3
    from autopilot.ik.wpi import build_ik_model, make_ik_data, wpi_step
    from autopilot.trajectory.orientation import PoseTrajectory, SlerpTrajectory
    from autopilot.trajectory.spline import SplineTrajectory
    from autopilot.vehicle.loader import load_description
    from autopilot.vehicle.rigid_body import neutral_configuration

    ik = build_ik_model(load_description())
    q0 = neutral_configuration(ik.model, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.6, -1.2, 0.0, 0.6, 0.0]))
    data = ik.model.createData()
    pin.framesForwardKinematics(ik.model, data, q0)
    start = data.oMf[ik.ee_frame]
    traj = PoseTrajectory(SplineTrajectory([0.0, 30.0], [start.translation, start.translation + [2.5, -0.5, -0.2]]),
                          SlerpTrajectory([0.0, 30.0], [start.rotation, start.rotation]))
    n = int(round(duration_s / ik.dt_s))
    samples = [traj.sample(k * ik.dt_s) for k in range(n + 1)]
    results: dict[str, dict[str, float]] = {}
    for method in ("wpi+exact", "wpi", "qp+exact", "qp"):
        solver = IkSolver(ik, q0, method)
        results[f"ik_{method}"] = time_calls(lambda k, s=solver: s.step(samples[k], samples[k + 1]), n)
    # the two stages of the paper's scheme alone
    ikd = make_ik_data(ik, q0)
    state = {"q": q0.copy(), "q1": q0.copy()}

    def stage1(k: int) -> None:
        state["q1"] = wpi_step(ik, ikd, state["q"], samples[k].twist())[1]

    def stage2(k: int) -> None:
        state["q"] = solve_arm_exact(ik, ikd, state["q1"], target_se3(samples[k + 1])).q

    s1, s2 = [], []
    for k in range(n):
        t0 = time.perf_counter_ns()
        stage1(k)
        t1 = time.perf_counter_ns()
        stage2(k)
        s1.append(t1 - t0)
        s2.append(time.perf_counter_ns() - t1)
    results["ik_stage1_wpi"] = timing_us(s1)
    results["ik_stage2_exact"] = timing_us(s2)
    return results


def main() -> int:
    for name, t in {**bench_allocation(), **bench_ik()}.items():
        print(f"{name:24s} median {t['median_us']:8.1f} us   p99 {t['p99_us']:8.1f} us   ({t['calls']} calls)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

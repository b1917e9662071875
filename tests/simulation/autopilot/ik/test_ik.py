"""IK (docs/ik.md) over seconds of the water trajectory: two-stage precision, WPI drift, limits, posture term."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from autopilot.ik.solver import IkSolver
from autopilot.trajectory.orientation import PoseTrajectory, SlerpTrajectory
from autopilot.trajectory.spline import SplineTrajectory
from autopilot.vehicle.rigid_body import neutral_configuration
from tests.support.ik_runs import IK, ee_pose, ee_position_errors, run, water_trajectory

Q_ARM0 = np.array([0.0, 0.6, -1.2, 0.0, 0.6, 0.0])


@pytest.fixture(scope="module")
def water_runs():
    q0 = neutral_configuration(IK.model, np.array([0.0, 0.0, 1.0]), Q_ARM0)
    traj = water_trajectory(q0)
    return traj, {m: run(IkSolver(IK, q0, m), traj, 30.0) for m in ("wpi+exact", "wpi")}


def test_two_stage_ee_error_stays_at_machine_precision(water_runs):
    traj, runs = water_runs
    outs = runs["wpi+exact"]
    err = ee_position_errors(outs, traj)
    assert err.max() < 1e-11  # the whole 30 s: the error does not grow
    assert all(o.exact_used for o in outs)
    assert max(o.exact_iterations for o in outs) <= 3
    rot_err = max(np.linalg.norm(pin.log3(ee_pose(o.xi_d).rotation.T @ traj.sample(k * IK.dt_s).rotation))
                  for k, o in enumerate(outs[::50]))
    assert rot_err < 1e-11


def test_wpi_alone_drifts_but_stays_bounded(water_runs):
    traj, runs = water_runs
    err = ee_position_errors(runs["wpi"], traj)
    assert err.max() > 1e-6  # open-loop integration drifts ...
    assert err.max() < 2e-3  # ... but stays bounded (0.5 mm here over 2.5 m)


@pytest.mark.parametrize("method", ["wpi+exact", "wpi"])
def test_limits_respected_and_vehicle_level(water_runs, method):
    _, runs = water_runs
    q_arm = np.array([o.xi_d[7:] for o in runs[method]])
    assert np.all(q_arm > IK.q_min) and np.all(q_arm < IK.q_max)
    rpy = np.array([pin.rpy.matrixToRpy(pin.Quaternion(o.xi_d[6], *o.xi_d[3:6]).matrix()) for o in runs[method]])
    assert np.abs(rpy[:, :2]).max() < np.deg2rad(1.0)
    # the vehicle carries most of the 2.5 m translation
    assert np.linalg.norm(runs[method][-1].xi_d[:3] - [0.0, 0.0, 1.0]) > 2.0


def test_outputs_differenced_consistently(water_runs):
    _, runs = water_runs
    outs = runs["wpi+exact"]
    dt = IK.dt_s
    for k in (0, 100, 1800, 3000):
        q_next = pin.integrate(IK.model, outs[k].xi_d, outs[k].zeta_d * dt)
        np.testing.assert_allclose(q_next, outs[k + 1].xi_d, atol=1e-12)
        np.testing.assert_allclose(outs[k + 1].zeta_dot_d, (outs[k + 1].zeta_d - outs[k].zeta_d) / dt, atol=1e-9)
    # smooth trajectory -> smooth accelerations (no differencing noise blow-up)
    acc = np.array([o.zeta_dot_d for o in outs[1:]])
    assert np.abs(acc).max() < 1.0


def test_hover_windows_arm_only_with_posture_term():
    """Paper water phase with the vehicle hovering in 0-5 s and 13-20 s: only the arm moves there.

    The arm (reach ~0.43 m) can absorb ~0.1 m along the task from a bent-elbow pose. The null-space posture
    term brings it back to that pose while the vehicle is free; without it the arm arrives at the second
    window stretched out and the exact stage cannot follow.
    """
    q_arm = np.array([0.0, 1.0, -3.0, 0.0, 0.9, 0.0])
    q0 = neutral_configuration(IK.model, np.array([0.0, 0.0, 1.0]), q_arm)
    t0 = ee_pose(q0)
    d = np.array([2.5, -0.5, -0.2])
    fractions = [0.0, 0.04, 0.48, 0.52, 1.0]
    traj = PoseTrajectory(SplineTrajectory([0.0, 5.0, 13.0, 20.0, 30.0], [t0.translation + f * d for f in fractions],
                                           shape="stop"),
                          SlerpTrajectory([0.0, 30.0], [t0.rotation, t0.rotation]))
    dt = IK.dt_s

    def hover(k):
        return k * dt < 5.0 or 13.0 <= k * dt < 20.0

    results = {}
    for gain in (0.0, 0.5):
        solver = IkSolver(dataclasses.replace(IK, posture_rad=q_arm, posture_gain=gain), q0)
        results[gain] = [solver.step(traj.sample(k * dt), traj.sample((k + 1) * dt), vehicle_free=not hover(k))
                         for k in range(int(round(30.0 / dt)))]
    outs = results[0.5]
    assert ee_position_errors(outs, traj).max() < 1e-11 and all(o.exact_used for o in outs)
    base = np.array([o.xi_d[:7] for o in outs])
    in_first = [k for k in range(len(outs)) if k * dt < 5.0]
    in_second = [k for k in range(len(outs)) if 13.0 + dt < k * dt < 20.0]
    for window in (in_first, in_second):
        assert np.ptp(base[window], axis=0).max() < 1e-12  # the vehicle holds still
    assert not all(o.exact_used for o in results[0.0])


def test_reset_restarts_from_measured_state(water_runs):
    traj, _ = water_runs
    q0 = neutral_configuration(IK.model, np.array([0.0, 0.0, 1.0]), Q_ARM0)
    solver = IkSolver(IK, q0, "qp+exact")
    run(solver, traj, 1.0)
    solver.reset(q0)
    out = solver.step(traj.sample(0.0), traj.sample(IK.dt_s))
    np.testing.assert_array_equal(out.xi_d, q0)
    np.testing.assert_allclose(out.zeta_dot_d, out.zeta_d / IK.dt_s)  # starts from rest again

"""IK stages (docs/ik.md): WPI with Chan-Dubey weights, exact stage 2, QP variant with limits."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from autopilot.ik.exact import solve_arm_exact
from autopilot.ik.solver import IkSolver, vehicle_reference
from autopilot.ik.wpi import limit_gradient, make_ik_data, wpi_velocity
from autopilot.trajectory.orientation import PoseTrajectory, SlerpTrajectory
from autopilot.trajectory.spline import SplineTrajectory
from autopilot.vehicle.rigid_body import neutral_configuration
from tests.support.ik_runs import DESC, IK, ee_pose, run, water_trajectory

Q_ARM0 = np.array([0.0, 0.6, -1.2, 0.0, 0.6, 0.0])


def test_chan_dubey_criterion_matches_reference():
    """H(q_mid) = 6 and the analytic gradient equals finite differences (docs/ik.md §3)."""
    span = IK.q_max - IK.q_min

    def h(q):
        return np.sum(span**2 / (4 * (IK.q_max - q) * (q - IK.q_min)))

    mid = 0.5 * (IK.q_max + IK.q_min)
    assert h(mid) == pytest.approx(6.0)
    np.testing.assert_allclose(limit_gradient(IK, mid), 0.0, atol=1e-12)
    q = mid + 0.3 * span * np.array([0.5, -0.4, 0.2, 0.9, -0.8, 0.1])
    fd = np.array([(h(q + e) - h(q - e)) / 2e-6 for e in np.eye(6) * 1e-6])
    np.testing.assert_allclose(limit_gradient(IK, q), fd, rtol=1e-6)


def test_exact_stage_converges_to_nearest_branch():
    rng = np.random.default_rng(7)
    q_true = neutral_configuration(IK.model, np.array([0.3, -0.2, 1.0]), Q_ARM0)
    target = ee_pose(q_true)
    ikd = make_ik_data(IK, q_true)
    for _ in range(5):
        q_start = q_true.copy()
        q_start[7:] += rng.uniform(-0.1, 0.1, 6)
        res = solve_arm_exact(IK, ikd, q_start, target)
        assert res.converged and res.error_norm < 1e-12 and res.iterations <= 6
        np.testing.assert_allclose(res.q[7:], q_true[7:], atol=1e-9)
        np.testing.assert_array_equal(res.q[:7], q_start[:7])  # vehicle pose frozen


def joint_space_trajectory(q_start, q_end, duration_s, n=9):
    """End-effector trajectory that follows the forward kinematics along a straight joint-space path."""
    times = np.linspace(0.0, duration_s, n)
    poses = [ee_pose(q_start + (q_end - q_start) * (3 * u**2 - 2 * u**3)) for u in times / duration_s]
    return PoseTrajectory(SplineTrajectory(times, [p.translation for p in poses]),
                          SlerpTrajectory(times, np.array([p.rotation for p in poses])))


def test_qp_respects_position_limit_where_wpi_violates():
    """Vehicle locked: the task asks q5 to go 0.25 rad past its limit.

    The arm alone is non-redundant, so an (almost) undamped WPI ignores the Chan-Dubey weights and follows
    the task past the limit; the QP stops at the limit. (With the default lambda = 1e-6 the damping makes
    the weights bite even here and WPI creeps to the limit too; the QP makes it a hard constraint.)
    """
    q0 = neutral_configuration(IK.model, np.zeros(3), np.array([0.0, 0.6, -1.2, 0.0, 1.5, 0.0]))
    q1 = q0.copy()
    q1[11] = IK.q_max[4] + 0.25
    traj = joint_space_trajectory(q0, q1, 2.0)
    undamped = dataclasses.replace(IK, damping=1e-14)
    wpi = run(IkSolver(undamped, q0, "wpi"), traj, 2.5, vehicle_free=False)
    qp = run(IkSolver(IK, q0, "qp"), traj, 2.5, vehicle_free=False)
    assert max(o.xi_d[11] for o in wpi) > IK.q_max[4] + 0.2
    q_qp = np.array([o.xi_d[7:] for o in qp])
    assert np.all(q_qp <= IK.q_max + 1e-9) and np.all(q_qp >= IK.q_min - 1e-9)
    assert q_qp[:, 4].max() > IK.q_max[4] - 0.01  # it does go up to the limit
    np.testing.assert_allclose([o.xi_d[:7] for o in qp], np.tile(q0[:7], (len(qp), 1)), atol=1e-12)


def test_qp_respects_velocity_limit_where_wpi_violates():
    q0 = neutral_configuration(IK.model, np.zeros(3), Q_ARM0)
    q1 = q0.copy()
    q1[7] += 1.5  # joint 1 by 1.5 rad in 0.5 s: peak 4.5 rad/s > 3 rad/s
    traj = joint_space_trajectory(q0, q1, 0.5)
    wpi = run(IkSolver(IK, q0, "wpi"), traj, 0.6, vehicle_free=False)
    assert max(abs(o.zeta_d[6]) for o in wpi) > IK.qdot_max[0] * 1.3
    for method in ("qp", "qp+exact"):
        qp = run(IkSolver(IK, q0, method), traj, 1.5, vehicle_free=False)
        assert max(np.max(np.abs(o.zeta_d[6:]) - IK.qdot_max) for o in qp) <= 1e-6
        assert max(abs(o.zeta_d[6]) for o in qp) > 0.99 * IK.qdot_max[0]  # saturates at the limit
    # after the fast segment the exact stage catches up again
    assert qp[-1].exact_used


def test_joint_limit_weights_shift_motion_to_vehicle():
    """Redundant case near a limit: Chan-Dubey weights slow the joint moving toward its limit."""
    q0 = neutral_configuration(IK.model, np.zeros(3), np.array([0.0, 0.6, -1.2, 0.0, 1.70, 0.0]))
    ikd_a, ikd_b = make_ik_data(IK, q0), make_ik_data(IK, q0)
    twist = np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0])
    ikd_b.grad_prev[:] = np.inf  # "moving away": all weights 1
    z_weighted = wpi_velocity(IK, ikd_a, q0, twist)
    z_plain = wpi_velocity(IK, ikd_b, q0, twist)
    assert abs(z_weighted[10]) < 0.5 * abs(z_plain[10])


def test_bad_target_holds_and_unknown_method_rejected():
    q0 = neutral_configuration(IK.model, np.zeros(3), Q_ARM0)
    solver = IkSolver(IK, q0)
    traj = water_trajectory(q0)
    bad = traj.sample(1.0)
    bad.velocity[0] = np.nan
    out = solver.step(bad, traj.sample(1.008))
    np.testing.assert_array_equal(out.xi_d, q0)
    assert not out.zeta_d.any()
    with pytest.raises(ValueError):
        IkSolver(IK, q0, "magic")


def test_vehicle_reference_matches_finite_differences():
    """Land/air reference: body velocities and their rates equal the differenced configuration."""
    rots = Rotation.from_euler("zyx", [[0.0, 0.0, 0.0], [0.8, 0.1, -0.05], [1.5, -0.05, 0.1]]).as_matrix()
    traj = PoseTrajectory(SplineTrajectory([0.0, 15.0, 30.0], [[-2, 0, -1.0], [-1.0, 0.5, -2.0], [0.0, 0.0, -1.5]]),
                          SlerpTrajectory([0.0, 15.0, 30.0], rots))
    q_arm = np.array(DESC.arm.stow_rad)
    h = 1e-5
    for t in (3.0, 11.0, 22.0):
        ref = vehicle_reference(IK.model, traj.sample(t), q_arm)
        plus, minus = (vehicle_reference(IK.model, traj.sample(t + s), q_arm) for s in (h, -h))
        np.testing.assert_allclose(ref.zeta_d, pin.difference(IK.model, minus.xi_d, plus.xi_d) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(ref.zeta_dot_d, (plus.zeta_d - minus.zeta_d) / (2 * h), atol=1e-6)
        np.testing.assert_array_equal(ref.xi_d[7:], q_arm)



"""Attitude trajectories: yaw spline and smooth-step SLERP, angular rates against finite differences."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from autopilot.trajectory.orientation import PoseTrajectory, SlerpTrajectory, YawTrajectory
from autopilot.trajectory.spline import SplineTrajectory


def finite_difference_omega(traj, t, h=1e-5):
    """World angular velocity from log(R(t+h) R(t-h)^T) / 2h."""
    r_p, r_m = traj.sample(t + h).rotation, traj.sample(t - h).rotation
    return Rotation.from_matrix(r_p @ r_m.T).as_rotvec() / (2 * h)


def test_yaw_trajectory_level_and_rates():
    traj = YawTrajectory([0.0, 10.0, 30.0], [0.0, 1.0, np.pi])
    for t in np.linspace(0.5, 29.5, 15):
        s = traj.sample(t)
        np.testing.assert_allclose(s.rotation[:, 2], [0, 0, 1], atol=1e-15)  # roll = pitch = 0
        np.testing.assert_allclose(s.angular_velocity, finite_difference_omega(traj, t), atol=1e-7)
        assert s.angular_velocity[:2].tolist() == [0.0, 0.0]
    np.testing.assert_allclose(traj.sample(30.0).rotation, Rotation.from_euler("z", np.pi).as_matrix(), atol=1e-12)


def test_yaw_waypoints_unwrapped():
    """Waypoints 170 deg -> -170 deg turn 20 deg through 180, not 340 deg back."""
    traj = YawTrajectory([0.0, 1.0], np.deg2rad([170.0, -170.0]))
    yaw_mid = Rotation.from_matrix(traj.sample(0.5).rotation).as_euler("zyx")[0]
    assert abs(abs(yaw_mid) - np.pi) < 1e-9


def test_slerp_hits_waypoints_and_rates_match():
    rng = np.random.default_rng(3)
    rots = Rotation.random(4, random_state=rng).as_matrix()
    traj = SlerpTrajectory([0.0, 2.0, 5.0, 6.0], rots)
    for t, r in zip([0.0, 2.0, 5.0, 6.0], rots):
        np.testing.assert_allclose(traj.sample(t).rotation, r, atol=1e-12)
        np.testing.assert_allclose(traj.sample(t).angular_velocity, 0.0, atol=1e-12)
    h = 1e-5
    for t in np.linspace(0.1, 5.9, 20):
        if min(abs(t - 2.0), abs(t - 5.0)) < 1e-3:
            continue
        s = traj.sample(t)
        np.testing.assert_allclose(s.angular_velocity, finite_difference_omega(traj, t), atol=1e-6)
        dw = (traj.sample(t + h).angular_velocity - traj.sample(t - h).angular_velocity) / (2 * h)
        np.testing.assert_allclose(s.angular_acceleration, dw, atol=1e-5)


def test_slerp_quaternion_and_validation():
    traj = SlerpTrajectory([0.0, 1.0], [np.eye(3), Rotation.from_euler("x", 90, degrees=True).as_matrix()])
    q = traj.sample(0.5).quaternion_wxyz()
    np.testing.assert_allclose(q, [np.cos(np.pi / 8), np.sin(np.pi / 8), 0, 0], atol=1e-12)
    with pytest.raises(ValueError):
        SlerpTrajectory([0.0, 0.0], [np.eye(3), np.eye(3)])


def test_pose_trajectory_twist():
    pose = PoseTrajectory(SplineTrajectory([0.0, 30.0], [[0, 0, 0], [2.5, -0.5, -0.2]]),
                          YawTrajectory([0.0, 30.0], [0.0, 0.5]))
    s = pose.sample(15.0)
    assert s.twist().shape == (6,) and s.twist_rate().shape == (6,)
    np.testing.assert_allclose(s.twist()[:3], np.array([2.5, -0.5, -0.2]) * 1.5 / 30.0, atol=1e-12)
    np.testing.assert_allclose(s.twist()[3:], [0, 0, 0.5 * 1.5 / 30.0], atol=1e-12)

"""Cubic-spline position trajectories (docs/trajectory.md)."""

import numpy as np
import pytest

from autopilot.trajectory.spline import SplineTrajectory

TIMES = np.array([0.0, 4.0, 9.0, 12.0])
POINTS = np.array([[-6.0, 0.0, 1.0], [-4.5, 0.5, 1.0], [-3.0, -0.2, 1.2], [-2.0, 0.0, 1.0]])


@pytest.mark.parametrize("shape", ["clamped", "stop", "rest"])
def test_passes_waypoints_and_derivatives_consistent(shape):
    traj = SplineTrajectory(TIMES, POINTS, shape)
    for t, p in zip(TIMES, POINTS):
        np.testing.assert_allclose(traj.sample(t).position, p, atol=1e-12)
    h = 1e-5
    for t in np.linspace(0.3, 11.7, 23):
        s, sp, sm = traj.sample(t), traj.sample(t + h), traj.sample(t - h)
        np.testing.assert_allclose(s.velocity, (sp.position - sm.position) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(s.acceleration, (sp.velocity - sm.velocity) / (2 * h), atol=1e-6)


def test_clamped_ends_and_hold_outside():
    traj = SplineTrajectory(TIMES, POINTS)
    np.testing.assert_allclose(traj.sample(0.0).velocity, 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.sample(12.0).velocity, 0.0, atol=1e-12)
    for t, p in ((-3.0, POINTS[0]), (50.0, POINTS[-1])):
        s = traj.sample(t)
        np.testing.assert_array_equal(s.position, p)
        assert not s.velocity.any() and not s.acceleration.any()
    # between the ends the waypoints are passed without stopping
    assert np.linalg.norm(traj.sample(4.0).velocity) > 0.1


def test_two_point_clamped_is_the_cubic_blend():
    """With two waypoints the clamped spline is p0 + (p1 - p0)(3u^2 - 2u^3)."""
    p0, p1 = np.array([0.0, 0.0, 0.0]), np.array([2.5, -0.5, -0.2])
    traj = SplineTrajectory([0.0, 30.0], [p0, p1])
    for t in (5.0, 15.0, 27.0):
        u = t / 30.0
        np.testing.assert_allclose(traj.sample(t).position, p0 + (p1 - p0) * (3 * u**2 - 2 * u**3), atol=1e-12)
    np.testing.assert_allclose(traj.sample(15.0).velocity, (p1 - p0) * 1.5 / 30.0, atol=1e-12)


def test_rest_shape_is_c2_into_and_out_of_its_holds():
    traj = SplineTrajectory(TIMES, POINTS, "rest")
    for t_end in (TIMES[0], TIMES[-1]):  # v = a = 0 at the ends: continuous with the holds outside
        s = traj.sample(t_end)
        np.testing.assert_allclose(s.velocity, 0.0, atol=1e-12)
        np.testing.assert_allclose(s.acceleration, 0.0, atol=1e-10)
    for t_knot in TIMES[1:-1]:  # the acceleration is continuous across the interior waypoints (quintic: C4)
        before, after = traj.sample(t_knot - 1e-9), traj.sample(t_knot + 1e-9)
        np.testing.assert_allclose(before.acceleration, after.acceleration, atol=1e-6)


def test_two_point_rest_is_the_minimum_jerk_step():
    p0, p1, duration = np.array([1.0, -2.0, 0.5]), np.array([3.0, 1.0, 0.5]), 4.0
    traj = SplineTrajectory(np.array([0.0, duration]), np.vstack([p0, p1]), "rest")
    for u in np.linspace(0.0, 1.0, 11):
        s = traj.sample(u * duration)
        blend = 10 * u**3 - 15 * u**4 + 6 * u**5
        np.testing.assert_allclose(s.position, p0 + (p1 - p0) * blend, atol=1e-12)
        np.testing.assert_allclose(s.velocity, (p1 - p0) * (30 * u**2 - 60 * u**3 + 30 * u**4) / duration, atol=1e-12)


def test_stop_shape_holds_repeated_waypoint_exactly():
    """Hover windows: a repeated waypoint is held exactly (velocity zero inside the window)."""
    traj = SplineTrajectory([0.0, 5.0, 13.0, 20.0, 30.0], [[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 1, 0]],
                            shape="stop")
    for t in np.linspace(0.0, 5.0, 11):
        np.testing.assert_array_equal(traj.sample(t).position, [0, 0, 0])
    for t in np.linspace(13.0, 20.0, 11):
        np.testing.assert_allclose(traj.sample(t).position, [1, 0, 0], atol=1e-15)
        np.testing.assert_allclose(traj.sample(t).velocity, 0.0, atol=1e-15)
    # no overshoot between holds
    xs = [traj.sample(t).position[0] for t in np.linspace(5, 13, 50)]
    assert min(xs) >= -1e-12 and max(xs) <= 1 + 1e-12


@pytest.mark.parametrize("times, points", [
    ([0.0], [[0, 0, 0]]),
    ([0.0, 0.0], [[0, 0, 0], [1, 0, 0]]),
    ([0.0, 1.0], [[0, 0, 0], [np.nan, 0, 0]]),
    ([0.0, 1.0, 2.0], [[0, 0, 0], [1, 0, 0]]),
])
def test_rejects_bad_waypoints(times, points):
    with pytest.raises(ValueError):
        SplineTrajectory(times, points)


def test_rejects_non_finite_time():
    with pytest.raises(ValueError):
        SplineTrajectory(TIMES, POINTS).sample(float("nan"))

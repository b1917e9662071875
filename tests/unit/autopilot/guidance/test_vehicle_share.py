"""The vehicle's share of the end-effector motion across hover windows (docs/trajectory.md (4.1)-(4.2)): C2 in task
time, exact 0 and 1 away from the ramps."""

import numpy as np
import pytest

from autopilot.guidance.tasks import HOVER_BLEND_S, quintic_step, vehicle_share

WINDOWS = ((0.0, 5.0), (13.0, 20.0))  # the paper's water phase (s)
T = HOVER_BLEND_S
H = 1e-4  # s, finite-difference step
D2_TOL = 100 * H  # 1/s^2: the one-sided second difference is off by ~S''' h / T^3 (<= 60 h); a C1 step would show ~6


def share(tau: float) -> float:
    return vehicle_share(tau, WINDOWS, T)


def one_sided_derivatives(f, x: float, side: int) -> tuple[float, float]:
    """First and second derivative of f at x from the samples x, x + side h, x + 2 side h (O(h) accurate)."""
    f0, f1, f2 = f(x), f(x + side * H), f(x + 2 * side * H)
    return side * (-3 * f0 + 4 * f1 - f2) / (2 * H), (f0 - 2 * f1 + f2) / H**2


def test_quintic_step_end_values_and_derivatives_are_exact():
    assert quintic_step(0.0) == 0.0 and quintic_step(1.0) == 1.0 and quintic_step(0.5) == 0.5
    assert quintic_step(-3.0) == 0.0 and quintic_step(4.0) == 1.0
    for u in (0.0, 1.0):  # S' = S'' = 0 at both ends, from inside the step
        d1, d2 = one_sided_derivatives(quintic_step, u, 1 if u == 0.0 else -1)
        assert abs(d1) < 1e-6 and abs(d2) < D2_TOL


@pytest.mark.parametrize("knot", [4.5, 5.5, 12.5, 13.5, 19.5, 20.5])
def test_share_is_c2_where_the_ramps_join(knot):
    """At each end of a ramp (edge -/+ T/2) the value and the first two derivatives agree from both sides; one side is
    constant, so all of them are the constant's (0 or 1, 0, 0)."""
    left, right = one_sided_derivatives(share, knot, -1), one_sided_derivatives(share, knot, 1)
    assert share(knot) in (0.0, 1.0)
    assert share(knot - H) == pytest.approx(share(knot + H), abs=1e-10)
    for d_left, d_right, tol in ((left[0], right[0], 1e-6), (left[1], right[1], D2_TOL)):
        assert abs(d_left) < tol and abs(d_right) < tol


@pytest.mark.parametrize("edge", [5.0, 13.0, 20.0])
def test_share_is_smooth_across_the_window_edges(edge):
    """Centred on an edge: 1/2 there, the steepest slope 15/(8T) and no curvature; derivatives equal from both sides."""
    assert share(edge) == pytest.approx(0.5, abs=1e-12)
    (d1_left, d2_left), (d1_right, d2_right) = (one_sided_derivatives(share, edge, s) for s in (-1, 1))
    assert abs(d1_left) == pytest.approx(15.0 / (8.0 * T), rel=1e-6) and d1_left == pytest.approx(d1_right, rel=1e-6)
    assert d2_left == pytest.approx(d2_right, abs=D2_TOL) and abs(d2_left) < D2_TOL


def test_share_is_exactly_zero_in_the_windows_and_one_between():
    tau = np.arange(0.0, 30.0, 0.008)
    values = np.array([share(t) for t in tau])
    held = (tau <= 5.0 - T / 2) | ((tau >= 13.0 + T / 2) & (tau <= 20.0 - T / 2))
    free = ((tau >= 5.0 + T / 2) & (tau <= 13.0 - T / 2)) | (tau >= 20.0 + T / 2)
    assert np.all(values[held] == 0.0) and np.all(values[free] == 1.0)  # a window opening at 0 has no entry ramp
    assert np.all((values >= 0.0) & (values <= 1.0))
    assert np.max(np.abs(np.diff(values))) <= 15.0 / (8.0 * T) * 0.008 * (1 + 1e-9)  # no step larger than the slope

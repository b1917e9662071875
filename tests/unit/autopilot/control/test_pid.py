"""PID baseline (docs/control.md §4): error terms, anti-windup, feed-forward, closed loop on the exact model."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.base import Reference
from autopilot.control.pid import PidController, PidParams, pid_error
from autopilot.dynamics.nominal import law_terms
from autopilot.estimation.base import StateEstimate
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.support.closed_loop import air_model_at_stow

DT = DEFAULT_CONTROL_PERIOD_S


@pytest.fixture(scope="module")
def setup():
    return air_model_at_stow()


def _step_through(pid, reference, q, n, *, saturated, t0=0.0):
    for k in range(n):
        pid.compute(reference, StateEstimate(q, np.zeros(12), t0 + k * DT), saturated=saturated)


def test_error_is_in_body_and_joint_coordinates(setup):
    nm, q0 = setup
    q = q0.copy()
    yaw = np.pi / 2  # body x = world east
    q[3:7] = [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]
    target = q.copy()
    target[:3] += [0.0, 1.0, 0.0]  # 1 m east = 1 m along body x
    target[8] += 0.1
    e, e_dot = pid_error(Reference.hold(target), StateEstimate(q, np.zeros(12)))
    np.testing.assert_allclose(e[:3], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(e[3:6], 0.0, atol=1e-12)
    assert e[7] == pytest.approx(0.1) and np.allclose(e_dot, 0.0)


def test_integral_stops_growing_while_saturated(setup):
    nm, q0 = setup
    pid = PidController(nm, q0)
    target = q0.copy()
    target[:3] += [0.2, 0.0, 0.0]
    ref = Reference.hold(target)
    _step_through(pid, ref, q0, 50, saturated=False)
    grown = pid.state.integral.copy()
    assert grown[0] == pytest.approx(0.2 * 49 * DT)  # first call only starts the clock
    _step_through(pid, ref, q0, 200, saturated=True, t0=50 * DT)
    np.testing.assert_array_equal(pid.state.integral, grown)
    out_sat = pid.compute(ref, StateEstimate(q0, np.zeros(12), 250 * DT), saturated=True)
    assert out_sat.wrench_body[0] == pytest.approx(pid.k_p[0] * 0.2 + pid.k_i[0] * grown[0])


def test_integral_is_clamped_to_its_limit(setup):
    nm, q0 = setup
    pid = PidController(nm, q0)
    target = q0.copy()
    target[:3] += [0.5, 0.0, 0.0]
    _step_through(pid, Reference.hold(target), q0, 3000, saturated=False)
    assert pid.k_i[0] * pid.state.integral[0] == pytest.approx(pid.integral_limit[0])
    assert pid.integral_limit[2] > 45.0  # room for the whole weight in air (no feed-forward)


def test_gravity_feedforward_is_the_nominal_generalized_gravity(setup):
    nm, q0 = setup
    plain = PidController(nm, q0)
    with_g = PidController(nm, q0, PidParams(gravity_feedforward=True))
    est = StateEstimate(q0, np.zeros(12))
    ref = Reference.hold(q0)
    assert np.allclose(plain.compute(ref, est).wrench_body, 0.0)
    zero = np.zeros(12)
    g = law_terms(nm, nm.create_data(), q0, zero, zero, zero, np.zeros(3))
    out = with_g.compute(ref, est)
    np.testing.assert_allclose(np.r_[out.wrench_body, out.joint_torque], g, atol=1e-12)
    assert abs(out.wrench_body[2]) > 40.0  # the weight of the vehicle + arm (N), so the check has teeth



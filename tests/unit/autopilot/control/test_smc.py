"""SMC (docs/control.md §2): the analytic ζ̇_s, the (2.5) identity of docs/control.md and closed-loop tracking on the
exact and a wrong model."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.base import Reference, quat_error
from autopilot.control.smc import SmcController, reference_velocity, smc_params_for
from autopilot.dynamics.nominal import build_nominal_model, inverse_dynamics
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.support.closed_loop import ARM_WORK, P0, smooth_reference

DT = DEFAULT_CONTROL_PERIOD_S


@pytest.fixture(scope="module")
def desc():
    return load_description()


@pytest.fixture(scope="module")
def water(desc):
    return build_nominal_model(desc, "water")


def test_quat_error_is_the_relative_rotation():
    q = np.array([0.1, -0.2, 0.3, 0.9])
    q /= np.linalg.norm(q)
    eta, eps = quat_error(q, q)
    assert eta == pytest.approx(1.0) and np.allclose(eps, 0.0)
    eta, eps = quat_error(q, -q)  # same rotation, other sign: η̃ ≥ 0 by choice
    assert eta == pytest.approx(1.0)
    # desired = current turned by 0.2 rad about body x: ε̃ = sin(0.1) e_x
    turn = np.array([np.sin(0.1), 0.0, 0.0, np.cos(0.1)])
    x1, y1, z1, w1 = q
    x2, y2, z2, w2 = turn
    q_d = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                    w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])
    eta, eps = quat_error(q, q_d)
    np.testing.assert_allclose(eps, [np.sin(0.1), 0.0, 0.0], atol=1e-12)


def test_reference_acceleration_matches_finite_difference():
    """docs/control.md (2.4): the analytic ζ̇_s is the time derivative of ζ_s along any state and reference motion."""
    lam_p, lam_o, lam_q = np.array([1.0, 2.0, 3.0]), np.array([2.0, 1.5, 1.0]), np.linspace(1.0, 3.0, 6)

    def state(t):
        ref = smooth_reference(t + 0.7, P0 + 0.2, ARM_WORK + 0.1, pos_amp=0.4, yaw_amp=0.8, tilt_amp=0.3)
        return StateEstimate(ref.q, ref.v, t)

    def reference(t):
        return smooth_reference(t, P0, ARM_WORK, yaw_amp=0.6, tilt_amp=0.2)

    t, h = 1.3, 1e-5
    _, a_s = reference_velocity(reference(t), state(t), lam_p, lam_o, lam_q)
    v_plus, _ = reference_velocity(reference(t + h), state(t + h), lam_p, lam_o, lam_q)
    v_minus, _ = reference_velocity(reference(t - h), state(t - h), lam_p, lam_o, lam_q)
    np.testing.assert_allclose(a_s, (v_plus - v_minus) / (2 * h), atol=2e-6)


def test_law_on_the_reference_is_inverse_dynamics(desc, water):
    """On the reference (s = 0, ζ_s = ζ) τ_c equals the nominal inverse dynamics M̂ζ̇_d + h (docs/control.md (2.5))."""
    q0 = neutral_configuration(water.pin_model, P0, ARM_WORK)
    smc = SmcController(water, q0, smc_params_for("water", dt_s=DT))
    ref = smooth_reference(2.1, P0, ARM_WORK, tilt_amp=0.2)
    out = smc.compute(ref, StateEstimate(ref.q, ref.v))
    tau = inverse_dynamics(water, water.create_data(), ref.q, ref.v, ref.a, np.zeros(3))
    np.testing.assert_allclose(np.r_[out.wrench_body, out.joint_torque], tau, rtol=0, atol=1e-10)
    assert np.abs(smc.terms.s).max() < 1e-12


def test_boundary_layer_meets_the_loop_gain(water):
    q0 = neutral_configuration(water.pin_model, P0, ARM_WORK)
    for ratio in (0.5, 1.0):
        smc = SmcController(water, q0, smc_params_for("water", dt_s=DT, layer_ratio=ratio))
        assert smc.loop_gain == pytest.approx(ratio, rel=1e-6)
        assert np.all(smc.phi > 0) and np.all(np.isfinite(smc.phi))


def test_non_finite_input_keeps_the_last_output(water):
    q0 = neutral_configuration(water.pin_model, P0, ARM_WORK)
    smc = SmcController(water, q0, smc_params_for("water", dt_s=DT))
    ref = Reference.hold(q0)
    good = smc.compute(ref, StateEstimate(q0, np.zeros(12)))
    bad_v = np.zeros(12)
    bad_v[4] = np.nan
    held = smc.compute(ref, StateEstimate(q0, bad_v))
    assert held is good and np.all(np.isfinite(held.wrench_body))


def test_bad_mode_is_rejected(water):
    with pytest.raises(ValueError, match="mode"):
        SmcController(water, neutral_configuration(water.pin_model, P0, ARM_WORK), smc_params_for("water", dt_s=DT),
                      mode="land")

"""The fair PID `pid` (docs/control.md (4.2)-(4.4)) against the SMC it is matched to, and `pid-plain` kept.

The loop match is checked on the laws themselves: finite differences of each controller's command at hover give its
linear K_p, K_d per row, hence ω_n = √(K_p/G) and ζ = K_d/(2√(K_p G)) of the linearised closed loop G ë + K_d ė + K_p e.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from autopilot.commander import Commander
from autopilot.control.base import Reference
from autopilot.control.gains import SMC_MODE_OF_MEDIUM, ControllerGains
from autopilot.control.pid import MatchedPidParams, PidController, PidParams, plain_gains
from autopilot.control.smc import SmcController, smc_params_for
from autopilot.dynamics.nominal import build_nominal_model, inertia_diagonal, static_load
from autopilot.estimation.base import StateEstimate
from autopilot.modes.navigation import Domain
from autopilot.stack import ControlStack
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.support.closed_loop import run
from tests.unit.autopilot.navigation.harness import DESC, level_q, make_estimate

DT = DEFAULT_CONTROL_PERIOD_S
Q0 = level_q((0.0, 0.0, -3.0))  # 3 m up, level, arm stowed


def fair(medium: str, nm=None, **kw) -> PidController:
    nm = nm or build_nominal_model(DESC, medium)
    return PidController(nm, Q0, MatchedPidParams(smc_params_for(medium, dt_s=DT), SMC_MODE_OF_MEDIUM[medium], **kw))


def linear_gains(ctrl, nm, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Per-row (K_p, K_d) (12,) of a controller at hover by central differences of its command (e = −δq, ė = −δv)."""
    ref = Reference.hold(Q0)

    def tau(q, v):
        ctrl.reset()  # a PID's first step after a reset does not integrate
        out = ctrl.compute(ref, StateEstimate(q, v, 0.0))
        return np.r_[out.wrench_body, out.joint_torque]

    k_p, k_d = np.empty(12), np.empty(12)
    for i in range(12):
        d = np.zeros(12)
        d[i] = h
        k_p[i] = (tau(pin.integrate(nm.pin_model, Q0, -d), np.zeros(12)) - tau(pin.integrate(nm.pin_model, Q0, d),
                                                                                np.zeros(12)))[i] / (2 * h)
        k_d[i] = (tau(Q0, -d) - tau(Q0, d))[i] / (2 * h)
    return k_p, k_d


@pytest.mark.parametrize("medium", ["air", "water"])
def test_fair_pid_has_the_smc_loop_natural_frequency_and_damping(medium):
    nm = build_nominal_model(DESC, medium)
    g = inertia_diagonal(nm, Q0)
    smc = SmcController(nm, Q0, smc_params_for(medium, dt_s=DT), SMC_MODE_OF_MEDIUM[medium])
    (kp_s, kd_s), (kp_f, kd_f) = linear_gains(smc, nm), linear_gains(fair(medium, nm), nm)
    w_s, w_f = np.sqrt(kp_s / g), np.sqrt(kp_f / g)
    np.testing.assert_allclose(w_f, w_s, rtol=1e-6)  # measured ≤ 2e-12 (central differences, h = 1e-6)
    np.testing.assert_allclose(kd_f / (2 * w_f * g), kd_s / (2 * w_s * g), rtol=1e-6)
    assert np.all(w_s[:3] > 15.0)  # the SMC's position loop: ω_n ≈ 17-21 rad/s, ζ ≈ 2.2-2.7 (poles −Λ, −K/G)
    plain = plain_gains(nm, Q0, PidParams())
    assert np.all(kp_f[:3] / plain.k_p[:3] > 15.0)  # the paper's PID is ~20-27x softer in position (issue 11)


def test_fair_pid_hovers_on_the_feedforward_without_an_integral():
    """Exact nominal plant, no integral (K_I = 0): from the first step the command holds the hover load."""
    ctrl = fair("air", integral_ratio=0.0)
    nm = ctrl.nominal
    first = ctrl.compute(Reference.hold(Q0), StateEstimate(Q0, np.zeros(12), 0.0))
    np.testing.assert_allclose(np.r_[first.wrench_body, first.joint_torque], static_load(nm, nm.create_data(), Q0),
                               atol=1e-9)
    ctrl.reset()
    worst = run(ctrl, nm, lambda t: Reference.hold(Q0), Q0, np.zeros(12), t_end=2.0)
    assert worst[0] < 1e-6 and worst[1] < 1e-4  # m, deg (measured ~1e-12)
    plain = PidController(nm, Q0)  # the paper's PID: nothing until its integral winds up
    assert np.allclose(plain.compute(Reference.hold(Q0), StateEstimate(Q0, np.zeros(12), 0.0)).wrench_body, 0.0)


def test_fair_pid_integral_removes_a_mass_mismatch():
    """Plant 10 % heavier than the model: the feed-forward leaves 0.1 m g unbalanced; the integral (corner a decade
    below the 4 1/s position pole) removes the steady error, inside its anti-windup limit K_s."""
    plant = build_nominal_model(DESC, "air", mass_scale=1.1)
    hold = lambda t: Reference.hold(Q0)  # noqa: E731
    no_i, with_i = fair("air", integral_ratio=0.0), fair("air")
    err_no_i = run(no_i, plant, hold, Q0, np.zeros(12), t_end=15.0, t_settle=10.0)[0]
    err_i = run(with_i, plant, hold, Q0, np.zeros(12), t_end=15.0, t_settle=10.0)[0]
    assert 1e-3 < err_no_i < 5e-3  # 0.1 m g / K_p: measured 2.3 mm
    assert err_i < 0.1 * err_no_i  # measured 0.04 mm after 10 s
    assert np.all(np.abs(with_i.k_i * with_i.state.integral) <= with_i.integral_limit + 1e-9)


def test_fair_pid_integral_is_bounded_and_frozen_under_saturation():
    ctrl = fair("water")
    target = Q0.copy()
    target[:3] += [2.0, 0.0, 0.0]  # a large error: the integral runs into its limit, the SMC's K_s
    ref = Reference.hold(target)
    for k in range(5000):
        ctrl.compute(ref, StateEstimate(Q0, np.zeros(12), k * DT))
    np.testing.assert_allclose(ctrl.k_i[0] * ctrl.state.integral[0], smc_params_for("water", dt_s=DT).k_s[0])
    ctrl.reset()
    for k in range(500):  # the allocator saturated: nothing is integrated
        ctrl.compute(ref, StateEstimate(Q0, np.zeros(12), k * DT), saturated=True)
    np.testing.assert_array_equal(ctrl.state.integral, 0.0)


def test_drive_to_fly_the_fair_pid_starts_with_the_hover_load():
    """Real Commander + ControlStack: after the DRIVE->FLY transition the FLY controller's integral restarts at zero
    (the commander resets the stack at every domain entry) and its first command already carries the hover load
    (feed-forward), where the paper's PID commands nothing and waits for its integral (the 12 s on the ground)."""
    first = {}
    for kind in ("pid", "pid-plain"):
        stack = ControlStack(DESC, controller="pid", dt_s=DT)
        fly = PidController(stack._nominal["air"], stack._q0, ControllerGains.defaults(kind, DT).pid_for("air"))
        stack.controllers[Domain.FLY] = fly  # the FLY controller `ControlStack.rebuild` builds for `kind`
        c = Commander(DESC, stack, Domain.DRIVE, swim_submerged_fraction=lambda: 0.5)
        q, t = level_q(), 0.0
        c.step(make_estimate(q, t))
        assert c.arm().allowed and c.request_domain(Domain.FLY).allowed
        measured = np.asarray(DESC.drives.bevel_for_domain(Domain.DRIVE), float)
        while c.transition is not None and t < 10.0:
            t += DT
            out, _ = c.step(make_estimate(q, t, Domain.DRIVE, bevel=measured))
            measured = out.bevel_rad
        assert c.domain == Domain.FLY
        np.testing.assert_array_equal(fly.state.integral, 0.0)
        t += DT
        c.step(make_estimate(q, t, Domain.FLY, bevel=measured))
        first[kind] = fly._last.wrench_body
    weight = static_load(stack._nominal["air"], stack._nominal["air"].create_data(), level_q())[:3]
    np.testing.assert_allclose(first["pid"][:3], weight, rtol=1e-6, atol=1e-6)
    assert abs(first["pid"][2]) > 40.0 and abs(first["pid-plain"][2]) < 1.0  # N


def test_pid_plain_is_the_paper_pid_unchanged():
    gains = ControllerGains.defaults("pid-plain", DT)
    assert gains.pid_for("air") == gains.pid_for("water") == PidParams(dt_s=DT)
    nm = build_nominal_model(DESC, "water")
    ctrl = PidController(nm, Q0, gains.pid_for("water"))
    g = inertia_diagonal(nm, Q0)
    w = np.r_[np.full(3, 4.0), np.full(9, 8.0)]
    np.testing.assert_array_equal(ctrl.k_p, g * w * w)  # docs/control.md (4.1), bit for bit
    np.testing.assert_array_equal(ctrl.k_d, g * 2.0 * 1.0 * w)
    np.testing.assert_array_equal(ctrl.k_i, 0.2 * w * ctrl.k_p)
    assert ctrl.feedforward(Reference.hold(Q0), StateEstimate(Q0, np.zeros(12), 0.0)) is None

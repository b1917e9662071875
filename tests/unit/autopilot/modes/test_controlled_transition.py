"""The commander's controlled FLY -> SWIM transition with the real control stack (docs/paper.md §3.1): motors off
while the bevels settle, then the SWIM law on the units whose bevels have arrived, the turning ones at zero thrust;
no stack reset when it completes."""

from __future__ import annotations

import numpy as np

from autopilot.commander import Commander
from autopilot.modes.navigation import Domain
from autopilot.modes.transition import TransitionSettings, TransitionState
from autopilot.stack import ControlStack
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.unit.autopilot.navigation.harness import DESC, level_q, make_estimate

DT_S = DEFAULT_CONTROL_PERIOD_S


def test_the_swim_law_flies_on_the_arrived_units_while_the_others_turn():
    stack = ControlStack(DESC, controller="smc", dt_s=DT_S)
    c = Commander(DESC, stack, Domain.FLY, TransitionSettings(settle_s=0.3), swim_submerged_fraction=lambda: 0.5)
    fly, swim = (np.asarray(DESC.drives.bevel_for_domain(d), float) for d in (Domain.FLY, Domain.SWIM))
    c.step(make_estimate(level_q((0.0, 0.0, 0.6)), 0.0, Domain.FLY, contact=False, submerged=1.0))
    c.disarm()  # motors off at t = 0 (the touchdown)
    t, measured = 0.2, fly.copy()
    c.step(make_estimate(level_q((0.0, 0.0, 0.6)), t, Domain.FLY, contact=False, submerged=1.0, bevel=measured))
    assert c.request_domain(Domain.SWIM).allowed and c.arm().allowed
    np.testing.assert_allclose(c.task.q[:3], [0.0, 0.0, 0.6])  # holds where the transition started
    partly = [], []  # steps with some units arrived: (thrusts, turning mask)
    while c.transition is not None:
        tr = c.transition
        turning = tr.turning(t, measured)
        p = level_q((0.05, 0.0, 0.55))  # off the hold point: the law must push
        out, _ = c.step(make_estimate(p, t, Domain.FLY, contact=False, submerged=1.0, bevel=measured))
        if t < 0.3:
            assert turning.all() and not np.any(out.motor)  # settling since the disarm
        elif not turning.all():
            partly[0].append(out.thrust_n)
            partly[1].append(turning)
        step = np.clip(np.angle(np.exp(1j * (out.bevel_rad - measured))), -2.0 * DT_S, 2.0 * DT_S)  # servo, 2 rad/s
        measured, t = measured + step, t + DT_S
        assert t < 3.0
    assert c.domain == Domain.SWIM and c.last_transition_state == TransitionState.DONE
    thrust, turning = np.array(partly[0]), np.array(partly[1])
    assert len(thrust) > 100  # most of the ~1.4 s turn of the two long-travel units is flown
    assert np.all(thrust[turning] == 0.0) and np.abs(thrust[~turning]).max() > 1.0
    np.testing.assert_array_equal(stack.failed, np.zeros(6, dtype=bool))  # the mask is the step's only
    np.testing.assert_allclose(c.task.q[:3], [0.0, 0.0, 0.6])  # the hold goes on after the transition
    np.testing.assert_allclose(measured, swim, atol=0.03)

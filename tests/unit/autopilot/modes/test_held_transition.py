"""The commander's FLY -> SWIM transition with the real control stack (docs/paper.md §3.1): held first, the SWIM
law flying on all six units at the FLY bevels until the vehicle is level and still; then the motors stop and the
bevels turn; at the end the hold's task goes on, in SWIM."""

from __future__ import annotations

import numpy as np

from autopilot.commander import Commander
from autopilot.modes.navigation import Domain
from autopilot.modes.transition import TransitionSettings, TransitionState
from autopilot.stack import ControlStack
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.unit.autopilot.navigation.harness import DESC, level_q, make_estimate

DT_S = DEFAULT_CONTROL_PERIOD_S


def servo(measured: np.ndarray, command: np.ndarray) -> np.ndarray:
    """The bevel servos over one control period at 2 rad/s, the shortest way round."""
    return measured + np.clip(np.angle(np.exp(1j * (command - measured))), -2.0 * DT_S, 2.0 * DT_S)


def test_the_swim_law_holds_the_vehicle_on_the_fly_bevels_until_level_and_still_then_the_bevels_turn():
    c = Commander(DESC, ControlStack(DESC, controller="smc", dt_s=DT_S), Domain.FLY,
                  TransitionSettings(settle_s=0.3), swim_submerged_fraction=lambda: 0.5)
    fly, swim = (np.asarray(DESC.drives.bevel_for_domain(d), float) for d in (Domain.FLY, Domain.SWIM))
    p0 = level_q((0.0, 0.0, 0.6))
    c.step(make_estimate(p0, 0.0, Domain.FLY, contact=False, submerged=1.0, bevel=fly))
    assert c.request_domain(Domain.SWIM).allowed and c.arm().allowed
    np.testing.assert_allclose(c.task.q[:3], [0.0, 0.0, 0.6])  # holds where the transition started
    t, measured = DT_S, fly.copy()
    rolling = np.r_[0.0, 0.0, 0.1, 0.3, 0.0, 0.0, np.zeros(6)]  # sinking at 0.1 m/s, rolling at 0.3 rad/s
    for _ in range(50):  # not still: held, the SWIM law on all six units at the FLY bevels
        out, _ = c.step(make_estimate(p0, t, Domain.FLY, contact=False, submerged=1.0, bevel=measured, v=rolling))
        assert c.transition.held
        np.testing.assert_array_equal(out.bevel_rad, np.asarray(c.stack.wrapped_bevel(fly)))
        assert out.wrench_body[3] < 0.0 and np.count_nonzero(out.thrust_n) == 6  # against the roll, every unit
        t += DT_S
    while c.transition is not None:  # still: released, motors off while the bevels turn
        out, _ = c.step(make_estimate(p0, t, Domain.FLY, contact=False, submerged=1.0, bevel=measured))
        if c.transition is not None:
            assert not c.transition.held and not np.any(out.motor)
        measured, t = servo(measured, out.bevel_rad), t + DT_S
        assert t < 4.0
    assert c.domain == Domain.SWIM and c.last_transition_state == TransitionState.DONE
    np.testing.assert_allclose(c.task.q[:3], [0.0, 0.0, 0.6])  # the hold goes on after the transition
    np.testing.assert_allclose(measured, swim, atol=0.03)

"""The physical domain transition state machine (autopilot/modes/transition.py)."""

import numpy as np

from autopilot.modes.navigation import Domain
from autopilot.modes.transition import DomainTransition, TransitionSettings, TransitionState
from autopilot.vehicle.angles import wrap_angle


def _servo(beta, target, rate, dt):
    err = wrap_angle(target - beta)
    return beta + np.clip(err, -rate * dt, rate * dt)


def test_transition_holds_during_settle_then_completes_when_bevels_arrive():
    start, target = np.full(6, np.pi), np.full(6, 1.0)
    tr = DomainTransition(Domain.DRIVE, Domain.FLY, start, target, 10.0, TransitionSettings(settle_s=0.3))
    np.testing.assert_array_equal(tr.bevel_command(10.1), start)
    beta, t = start.copy(), 10.0
    while tr.update(t, beta) == TransitionState.IN_PROGRESS:
        beta = _servo(beta, tr.bevel_command(t), 2.0, 0.008)
        t += 0.008
        assert t < 13.0
    assert tr.state == TransitionState.DONE and tr.progress == 1.0
    assert t - 10.0 > 0.3 + (np.pi - 1.0) / 2.0 - 0.05  # settle + slew at 2 rad/s


def test_transition_fails_after_its_timeout_when_a_servo_is_stuck():
    tr = DomainTransition(Domain.FLY, Domain.SWIM, np.zeros(6), np.ones(6), 0.0, TransitionSettings(timeout_s=2.0))
    stuck = np.r_[np.ones(5), 0.0]
    assert tr.update(1.0, stuck) == TransitionState.IN_PROGRESS
    assert tr.update(2.1, stuck) == TransitionState.FAILED
    assert 0.0 <= tr.progress < 1.0


def test_wrap_angle_range():
    a = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.1]))
    assert np.all(a >= -np.pi) and np.all(a < np.pi)
    np.testing.assert_allclose(np.cos(a), np.cos([np.pi, -np.pi, 3 * np.pi, 0.1]), atol=1e-12)



def test_into_swim_the_bevels_stay_until_the_release_then_turn_after_the_settle():
    start, target = np.zeros(6), np.ones(6)
    tr = DomainTransition(Domain.FLY, Domain.SWIM, start, target, 5.0, TransitionSettings(settle_s=0.3))
    assert tr.holds_first and tr.held
    np.testing.assert_array_equal(tr.bevel_command(8.0), start)
    assert tr.update(8.0, target) == TransitionState.IN_PROGRESS  # held: not done even with the bevels there
    tr.release(8.0)
    assert not tr.held
    np.testing.assert_array_equal(tr.bevel_command(8.2), start)  # the motors settle first
    np.testing.assert_array_equal(tr.bevel_command(8.35), target)
    assert tr.update(8.2, target) == TransitionState.IN_PROGRESS
    assert tr.update(8.35, target) == TransitionState.DONE


def test_a_held_transition_times_out_from_its_start():
    tr = DomainTransition(Domain.FLY, Domain.SWIM, np.zeros(6), np.ones(6), 0.0, TransitionSettings(timeout_s=2.0))
    assert tr.update(1.9, np.zeros(6)) == TransitionState.IN_PROGRESS
    assert tr.update(2.1, np.zeros(6)) == TransitionState.FAILED


def test_only_fly_to_swim_is_held():
    b = np.zeros(6)
    assert DomainTransition(Domain.FLY, Domain.SWIM, b, b, 0.0).held
    for source, target in ((Domain.DRIVE, Domain.FLY), (Domain.FLY, Domain.DRIVE), (Domain.SWIM, Domain.FLY),
                           (Domain.DRIVE, Domain.SWIM)):
        tr = DomainTransition(source, target, b, b, 0.0)
        assert not tr.holds_first and not tr.held

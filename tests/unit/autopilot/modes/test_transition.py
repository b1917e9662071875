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


def test_turning_masks_every_unit_while_the_motors_settle_then_the_units_not_yet_arrived():
    start, target = np.zeros(6), np.r_[np.full(4, 0.3), np.full(2, 2.8)]
    tr = DomainTransition(Domain.FLY, Domain.SWIM, start, target, 5.0, TransitionSettings(settle_s=0.3))
    assert tr.turning(5.2, start).all()  # settling: the arrived-looking start angles do not count
    half_way = np.r_[target[:4], np.full(2, 1.4)]
    np.testing.assert_array_equal(tr.turning(5.4, half_way), [False] * 4 + [True] * 2)
    assert not tr.turning(5.4, target).any()


def test_the_settle_counts_from_when_the_motors_were_switched_off():
    start, target = np.zeros(6), np.ones(6)
    early = DomainTransition(Domain.FLY, Domain.SWIM, start, target, 10.0, TransitionSettings(settle_s=0.3),
                             motors_off_s=9.8)
    np.testing.assert_array_equal(early.bevel_command(10.12), target)  # off for 0.32 s by then: the bevels turn
    now = DomainTransition(Domain.FLY, Domain.SWIM, start, target, 10.0, TransitionSettings(settle_s=0.3))
    np.testing.assert_array_equal(now.bevel_command(10.12), start)
    assert early.update(10.15, target) == TransitionState.DONE
    assert now.update(10.15, target) == TransitionState.IN_PROGRESS


def test_only_the_transition_into_swim_is_controlled():
    b = np.zeros(6)
    assert DomainTransition(Domain.FLY, Domain.SWIM, b, b, 0.0).controlled
    for source, target in ((Domain.DRIVE, Domain.FLY), (Domain.FLY, Domain.DRIVE), (Domain.SWIM, Domain.FLY)):
        assert not DomainTransition(source, target, b, b, 0.0).controlled

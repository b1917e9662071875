"""Commander, socket-free: arming, the domain guard with DOM_SWIM_SUBM, transitions, tasks, motors off."""

from __future__ import annotations

import numpy as np

from autopilot.commander import Commander
from autopilot.guidance.motion import move_task
from autopilot.guidance.tasks import HoldTask, VehicleTrajectoryTask
from autopilot.modes.navigation import Domain
from autopilot.modes.transition import TransitionSettings, TransitionState
from tests.unit.autopilot.navigation.harness import DESC, DT_S, FakeStack, level_q, make_estimate


def commander(domain: Domain = Domain.DRIVE, swim: float = 0.5, **kw) -> tuple[Commander, FakeStack, dict]:
    stack, params = FakeStack(), {"DOM_SWIM_SUBM": swim}
    return Commander(DESC, stack, domain, swim_submerged_fraction=lambda: params["DOM_SWIM_SUBM"], **kw), stack, params


def bevel(domain: Domain) -> np.ndarray:
    return np.asarray(DESC.drives.bevel_for_domain(domain), float)


def test_arm_needs_an_estimate_then_holds_where_it_is():
    c, stack, _ = commander()
    guard = c.arm()
    assert not guard.allowed and guard.temporary and guard.reason == "no state estimate yet"
    c.step(make_estimate(level_q((1.0, 2.0, 0.0)), 0.0))
    assert c.arm().allowed and c.armed and stack.resets == 1
    assert isinstance(c.task, HoldTask)
    np.testing.assert_allclose(c.task.q[:3], [1.0, 2.0, 0.0])


def test_disarmed_the_stack_does_not_run_and_motors_are_off():
    c, stack, _ = commander()
    out, reference = c.step(make_estimate(level_q(), 0.0))
    assert stack.steps == 0 and not np.any(out.motor) and reference is not None
    c.arm()
    c.step(make_estimate(level_q(), DT_S))
    assert stack.steps == 1


def test_request_domain_reads_dom_swim_subm_at_each_request():
    c, _, params = commander(Domain.DRIVE, swim=0.8)
    c.step(make_estimate(level_q(), 0.0, submerged=0.6))
    guard = c.request_domain(Domain.SWIM)
    assert not guard.allowed and "submerged 0.60 < 0.80" in guard.reason and c.transition is None
    params["DOM_SWIM_SUBM"] = 0.5
    assert c.request_domain(Domain.SWIM).allowed and c.transition is not None


def test_leaving_fly_needs_landed_or_water():
    c, _, _ = commander(Domain.FLY)
    c.step(make_estimate(level_q((0.0, 0.0, -3.0)), 0.0, Domain.FLY, contact=False))
    guard = c.request_domain(Domain.DRIVE)
    assert not guard.allowed and "landed or on water" in guard.reason
    c.step(make_estimate(level_q(), DT_S, Domain.FLY, contact=True))
    assert c.request_domain(Domain.DRIVE).allowed


def test_transition_turns_the_bevels_with_motors_off_then_changes_the_domain():
    c, stack, _ = commander(Domain.DRIVE)
    c.step(make_estimate(level_q(), 0.0))
    c.arm()
    assert c.request_domain(Domain.FLY).allowed
    t, measured = DT_S, bevel(Domain.DRIVE)
    while c.transition is not None and t < 5.0:
        out, _ = c.step(make_estimate(level_q(), t, Domain.DRIVE, bevel=measured))
        assert not np.any(out.motor)
        measured, t = out.bevel_rad, t + DT_S
    assert c.domain == Domain.FLY and c.last_transition_state == TransitionState.DONE and stack.idles > 0
    assert c.status().domain == Domain.FLY and isinstance(c.task, HoldTask)


def test_transition_fails_when_the_bevels_do_not_arrive():
    c, _, _ = commander(Domain.DRIVE, transition_settings=TransitionSettings(timeout_s=0.5))
    c.step(make_estimate(level_q(), 0.0))
    c.arm()
    c.request_domain(Domain.FLY)
    t = DT_S
    while c.transition is not None and t < 2.0:
        c.step(make_estimate(level_q(), t, bevel=bevel(Domain.DRIVE)))  # stuck servos
        t += DT_S
    assert c.domain == Domain.DRIVE and c.last_transition_state == TransitionState.FAILED


def test_a_finished_task_becomes_a_hold_at_its_last_reference():
    c, _, _ = commander(Domain.DRIVE)
    c.step(make_estimate(level_q(), 0.0))
    c.arm()
    task = move_task(level_q(), np.array([1.0, 0.0, 0.0]), float("nan"), 1.0, 0.0)
    c.start_task(task)
    assert isinstance(c.task, VehicleTrajectoryTask)
    end = task.trajectory.position.end_s
    c.step(make_estimate(level_q(), end + DT_S))
    assert isinstance(c.task, HoldTask)
    np.testing.assert_allclose(c.task.q[:3], [1.0, 0.0, 0.0], atol=1e-9)

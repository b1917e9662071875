"""CA_BEVEL_OPT in the control stack and the commander, socket-free: ENERGY bevels creep, stay put in a transition and
with a failed unit, and the domain transitions start from wherever the optimiser left the bevels (docs/allocation.md
§7)."""

from __future__ import annotations

import numpy as np

from autopilot.commander import Commander
from autopilot.modes.navigation import Domain
from autopilot.modes.transition import TransitionState
from autopilot.stack import BEVEL_CREEP_RAD, DEGRADED_FLY_BEVEL_RAD, BevelMode, ControlStack
from autopilot.vehicle.angles import wrap_angle
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S as DT_S
from tests.unit.autopilot.navigation.harness import DESC, level_q, make_estimate

FLY = DESC.drives.bevel_for_domain(Domain.FLY)
SERVO_STEP = DESC.drives.servo_rate_rad_s * DT_S  # the servo's travel in one control step (rad)


def servo(measured: np.ndarray, command: np.ndarray) -> np.ndarray:
    """The bevels one control step later: towards the command at the servo rate (docs/drives.md §2)."""
    return wrap_angle(measured + np.clip(wrap_angle(command - measured), -SERVO_STEP, SERVO_STEP))


def energy_stack() -> ControlStack:
    stack = ControlStack(DESC, dt_s=DT_S)
    stack.configure_bevels(BevelMode.ENERGY, 1.5, 0.5)
    return stack


def hover(stack: ControlStack, steps: int, bevel: np.ndarray = FLY) -> tuple[np.ndarray, list[np.ndarray]]:
    """`steps` FLY steps holding 3 m up, the bevels following the commands; (last bevels, the commands)."""
    commander = Commander(DESC, stack, Domain.FLY, swim_submerged_fraction=lambda: 0.5)
    q = level_q((0.0, 0.0, -3.0))
    commander.step(make_estimate(q, 0.0, Domain.FLY, contact=False, bevel=bevel))
    commander.arm()
    commands = []
    for k in range(steps):
        out, _ = commander.step(make_estimate(q, k * DT_S, Domain.FLY, contact=False, bevel=bevel))
        assert np.all(np.abs(wrap_angle(out.bevel_rad - bevel)) <= BEVEL_CREEP_RAD + 1e-12)  # never a TRANSITION
        commands.append(out.bevel_rad)
        bevel = servo(bevel, out.bevel_rad)
    return bevel, commands


def test_fixed_mode_passes_the_domain_bevels_through():
    _, commands = hover(ControlStack(DESC, dt_s=DT_S), 5)
    for command in commands:
        np.testing.assert_allclose(command, wrap_angle(FLY))


def test_energy_bevels_creep_away_from_the_fixed_set():
    bevel, _ = hover(energy_stack(), 120)  # ~1 s
    assert np.max(np.abs(wrap_angle(bevel - FLY))) > 0.3  # measured 0.46 rad: the optimiser turns them


def test_in_a_held_transition_the_command_is_passed_through():
    stack = energy_stack()
    est = make_estimate(level_q((0.0, 0.0, -3.0)), 0.0, Domain.FLY, contact=False)
    commander = Commander(DESC, stack, Domain.FLY, swim_submerged_fraction=lambda: 0.5)
    commander.step(est)
    reference = commander.task.reference(0.0)
    start = np.radians([50.0, -40.0, 20.0, -45.0, 20.0, 40.0])
    out = stack.step(Domain.SWIM, est, reference, start, in_transition=True)
    np.testing.assert_allclose(out.bevel_rad, start)


def test_a_failed_rotor_keeps_the_degraded_creep():
    stack = energy_stack()
    stack.failed[2] = True
    bevel, _ = hover(stack, 3)
    est = make_estimate(level_q((0.0, 0.0, -3.0)), 0.0, Domain.FLY, contact=False, bevel=bevel)
    commander = Commander(DESC, stack, Domain.FLY, swim_submerged_fraction=lambda: 0.5)
    commander.step(est)
    out = stack.step(Domain.FLY, est, commander.task.reference(0.0), FLY)
    healthy = ~stack.failed
    towards = np.clip(wrap_angle(DEGRADED_FLY_BEVEL_RAD - bevel), -BEVEL_CREEP_RAD, BEVEL_CREEP_RAD)
    np.testing.assert_allclose(out.bevel_rad[healthy], wrap_angle(bevel + towards)[healthy])


def run_transition(commander: Commander, bevel: np.ndarray, target: Domain, **estimate) -> tuple[int, np.ndarray]:
    """Request `target` from FLY at `bevel` and step (bevels following) until the transition ends; (steps, the
    start command seen by the transition)."""
    q = level_q((0.0, 0.0, 0.0))
    t = 1.0
    commander.step(make_estimate(q, t, Domain.FLY, bevel=bevel, **estimate))
    assert commander.request_domain(target).allowed
    start = commander.transition.start_bevel_rad.copy()
    for k in range(1, 2000):
        out, _ = commander.step(make_estimate(q, t + k * DT_S, Domain.FLY, bevel=bevel, **estimate))
        if commander.transition is None:
            return k, start
        bevel = servo(bevel, out.bevel_rad)
    raise AssertionError("the transition did not end")


def optimised_commander() -> tuple[Commander, np.ndarray]:
    stack = energy_stack()
    bevel, commands = hover(stack, 120)
    commander = Commander(DESC, stack, Domain.FLY, swim_submerged_fraction=lambda: 0.5)
    commander.step(make_estimate(level_q((0.0, 0.0, -3.0)), 0.0, Domain.FLY, contact=False, bevel=bevel))
    commander.arm()
    out, _ = commander.step(make_estimate(level_q((0.0, 0.0, -3.0)), DT_S, Domain.FLY, contact=False, bevel=bevel))
    return commander, servo(bevel, out.bevel_rad)


def test_fly_to_drive_starts_from_the_optimised_bevels_and_arrives():
    commander, bevel = optimised_commander()
    steps, start = run_transition(commander, bevel, Domain.DRIVE, contact=True)
    assert np.max(np.abs(wrap_angle(start - bevel))) <= BEVEL_CREEP_RAD + 1e-12  # where they were, not the FLY set
    assert commander.last_transition_state == TransitionState.DONE and commander.domain == Domain.DRIVE
    assert steps * DT_S < 3.0  # settle 0.3 s + at most pi / 2 rad/s; measured 1.50 s


def test_fly_to_swim_holds_on_the_optimised_bevels_then_arrives():
    commander, bevel = optimised_commander()
    steps, start = run_transition(commander, bevel, Domain.SWIM, contact=False, submerged=0.6)
    assert np.max(np.abs(wrap_angle(start - bevel))) <= BEVEL_CREEP_RAD + 1e-12  # the hold keeps every unit a thruster
    assert commander.last_transition_state == TransitionState.DONE and commander.domain == Domain.SWIM
    assert steps * DT_S < 3.5  # level and still at once, settle 0.3 s, the turn; measured 1.53 s


def test_unreadable_encoders_give_the_commanded_set_not_nan():
    stack = energy_stack()
    hover(stack, 10)
    est = make_estimate(level_q((0.0, 0.0, -3.0)), 0.1, Domain.FLY, contact=False, bevel=np.full(6, np.nan))
    commander = Commander(DESC, stack, Domain.FLY, swim_submerged_fraction=lambda: 0.5)
    commander.step(est)
    out = stack.step(Domain.FLY, est, commander.task.reference(0.1), FLY)
    np.testing.assert_allclose(out.bevel_rad, wrap_angle(FLY))
    assert np.all(np.isfinite(out.motor))

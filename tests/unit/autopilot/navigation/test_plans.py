"""Pure plan builders and preconditions: legs from a PlanContext, refusals from values (no navigator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.modes.navigation import Domain
from autopilot.navigation import plans
from autopilot.navigation import preconditions as pre
from autopilot.navigation.plans import PlanContext
from autopilot.vehicle.rigid_body import end_effector_pose
from autopilot.vehicle_api import Result
from tests.unit.autopilot.navigation.harness import DESC, DT_S, PointVehicle, level_q, make_estimate

STOW = tuple(DESC.arm.stow_rad)


def ctx(domain: Domain, home=(0.0, 0.0, 0.0), speed: float = 1.0, swim: float = 0.5) -> PlanContext:
    return PlanContext(domain, home, speed, STOW, swim, 10.0, DT_S)


def test_q_here_is_level_and_stows_the_arm_outside_swim():
    q = level_q((1.0, 2.0, -3.0), 0.4)
    q[3:7] = [0.1, 0.0, np.sin(0.2), np.cos(0.2)]
    q[3:7] /= np.linalg.norm(q[3:7])
    q[7:] = 0.3
    est = make_estimate(q, 0.0, Domain.FLY, contact=False)
    here = plans.q_here(ctx(Domain.FLY), est)
    assert here[3] == 0.0 and here[4] == 0.0
    np.testing.assert_allclose(here[7:], STOW)
    np.testing.assert_allclose(plans.q_here(ctx(Domain.SWIM), est)[7:], 0.3)


def test_takeoff_climbs_to_the_altitude_above_home():
    (leg,) = plans.takeoff_legs(ctx(Domain.FLY, home=(0.0, 0.0, 1.0)), 2.5)
    task = leg.start(make_estimate(level_q((0.0, 0.0, 1.0)), 0.0, Domain.FLY))
    assert task.name == "climb"
    end = task.trajectory.position.end_s
    assert task.reference(end).q[2] == pytest.approx(-1.5)


def test_rtl_legs_per_domain():
    here = np.array([5.0, 0.0, -2.0])
    assert len(plans.rtl_legs(ctx(Domain.FLY), here)) == 3  # climb, home, land
    assert len(plans.rtl_legs(ctx(Domain.DRIVE), here)) == 2  # turn, drive
    surface, home = plans.rtl_legs(ctx(Domain.SWIM), here)
    assert not surface.done(make_estimate(level_q(here), 0.0, Domain.SWIM, submerged=1.0))
    assert surface.done(make_estimate(level_q(here), 0.0, Domain.SWIM, submerged=0.9))


def test_land_ends_on_contact_or_in_the_water_above_dom_swim_subm():
    leg = plans.land_leg(ctx(Domain.FLY, swim=0.5))
    air = make_estimate(level_q((0.0, 0.0, -1.0)), 0.0, Domain.FLY, contact=False)
    assert leg.start(air).name == "land" and not leg.done(air)
    assert leg.done(make_estimate(level_q(), 0.0, Domain.FLY, contact=True))
    assert not leg.done(make_estimate(level_q(), 0.0, Domain.FLY, contact=False, submerged=0.55))
    assert leg.done(make_estimate(level_q(), 0.0, Domain.FLY, contact=False, submerged=0.6))


def test_drive_goto_skips_the_turn_when_already_heading_there():
    turn, drive = plans.goto_legs(ctx(Domain.DRIVE), np.array([3.0, 0.0, 0.0]))
    est = make_estimate(level_q(), 0.0)
    assert turn.start(est) is None  # heading north already
    task = drive.start(est)
    assert task.reference(task.trajectory.position.end_s).q[0] == pytest.approx(3.0)
    assert len(plans.goto_legs(ctx(Domain.FLY), np.array([3.0, 0.0, -1.0]))) == 1


def test_preconditions_and_the_landed_rule():
    assert pre.is_landed(Domain.FLY, None)  # nothing moved yet
    assert not pre.is_landed(Domain.FLY, make_estimate(level_q(), 0.0, Domain.FLY, contact=False))
    assert pre.is_landed(Domain.DRIVE, make_estimate(level_q(), 0.0, contact=False))
    est = make_estimate(level_q(), 0.0, gps=False, submerged=0.6)
    assert pre.prearm_failure(est, False, 0.5) is None  # under water: no GPS needed
    assert pre.prearm_failure(est, False, 0.8) == "no GPS fix"
    assert pre.prearm_failure(est, True, 0.5) == "domain transition in progress"
    assert pre.takeoff_refusal(Domain.FLY, True, True).result == Result.TEMPORARILY_REJECTED
    assert pre.takeoff_refusal(Domain.FLY, True, False) is None
    assert pre.arm_refusal(None, "no state estimate yet", True).result == Result.TEMPORARILY_REJECTED


def test_ee_pose_unfolds_the_arm_then_moves_the_end_effector():
    v = PointVehicle(Domain.SWIM, (0.0, 0.0, 1.0), submerged=0.95, ground_z=5.0)
    v.step()
    v.navigator.arm(False)
    ik = v.navigator.ik_model()
    assert ik is v.navigator.ik_model()  # built once
    out = v.navigator.ee_pose((0.6, 0.0, 1.6), (math.pi, 0.0, 0.0), 2.0)
    assert out.result == Result.ACCEPTED and v.tasks[-1] == "deploy"
    assert v.run_until(lambda: v.tasks[-1] == "ee_pose", plans.ARM_DEPLOY_S + 1.0)
    np.testing.assert_allclose(v.q[7:], plans.Q_WORK, atol=1e-3)
    assert v.run_until(lambda: not v.navigator.legs.busy(), 4.0)
    ee = end_effector_pose(ik.model, ik.model.createData(), v.q)
    np.testing.assert_allclose(ee[:3], [0.6, 0.0, 1.6], atol=0.02)

"""The in-air restart decision (docs/crash_safety.md §1) on built estimates: each condition refuses alone, the held
answer before the first estimate, and the navigator's take-over (armed, FLY, HOLD, home under the vehicle)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from autopilot.commander import Commander
from autopilot.mission.store import MissionStore
from autopilot.modes import navigation as nav
from autopilot.modes.navigation import Domain
from autopilot.navigation.inair_restart import InAirRestart, rotor_lift_fraction
from autopilot.navigation.navigator import Navigator
from autopilot.params.store import ParamStore, default_specs
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.worlds import world_geometry
from mav_bridge.hil import DriveState
from tests.unit.autopilot.navigation.harness import DESC, DT_S, HOME, FakeStack, level_q, make_estimate

FLY_BEVEL = DESC.drives.bevel_for_domain(Domain.FLY)
ROTORS = (int(DriveRole.ROTOR),) * 6
HOVER_SPEED = float(np.sqrt(1.0 / rotor_lift_fraction(DESC, FLY_BEVEL, np.ones(6), ROTORS)))  # lift = weight


def _estimate(z_m: float = -2.0, speed: float = HOVER_SPEED, role=ROTORS, submerged: float = 0.0):
    est = make_estimate(level_q((0.0, 0.0, z_m)), 1.0, Domain.FLY, contact=True, submerged=submerged)
    return dataclasses.replace(est, motor_speed_rad_s=np.full(6, speed), role=tuple(role))


def _restart() -> InAirRestart:
    return InAirRestart(DESC, world_geometry("flat"), enabled=True)


def test_hovering_rotors_above_the_ground_are_in_the_air():
    restart = _restart()
    verdict = restart.decide(_estimate())
    assert verdict.in_air and verdict.lift_fraction == pytest.approx(1.0) and not restart.pending
    assert verdict.height_m > 1.0  # 2 m body origin, less the units' extent below it


@pytest.mark.parametrize(("estimate", "why"), [
    (_estimate(speed=0.3 * HOVER_SPEED), "lift"),  # 9 % of the weight: resting with the rotors idling
    (_estimate(z_m=-0.25), "above the ground"),  # the wheels a few cm over the ground
    (_estimate(role=(int(DriveRole.WHEEL),) * 6), "not all rotors"),
    (_estimate(submerged=0.2), "water"),
])
def test_each_condition_alone_keeps_the_ground_start(estimate, why):
    verdict = _restart().decide(estimate)
    assert not verdict.in_air and why in verdict.reason


def test_before_the_first_estimate_the_measured_actuators_are_held():
    restart = _restart()
    lifting = DriveState(FLY_BEVEL, np.full(6, HOVER_SPEED), np.zeros(6), ROTORS)
    motor, bevel, torque = restart.bridge(lifting)
    assert np.allclose(motor, HOVER_SPEED / DESC.drives.rotor_max_speed_rad_s) and np.allclose(bevel, FLY_BEVEL)
    assert not torque.any()
    assert restart.bridge(None) is not None  # a frame without drive state: the last one holds
    assert restart.bridge(dataclasses.replace(lifting, motor_speed_rad_s=np.zeros(6))) is None  # idle: not flying
    assert InAirRestart(DESC, world_geometry("flat"), enabled=False).bridge(lifting) is None  # COM_INAIR_RST 0


def test_the_navigator_takes_the_vehicle_over_armed_in_hold():
    params = ParamStore(default_specs())
    commander = Commander(DESC, FakeStack(), Domain.DRIVE, swim_submerged_fraction=lambda: 0.5)
    navigator = Navigator(commander, params, MissionStore(), HOME, DT_S)
    navigator.recover_in_air(_estimate(), (0.0, 0.0, -0.2))  # the first estimate: none before it
    assert commander.armed and commander.domain == Domain.FLY and navigator.mode == nav.HOLD
    assert navigator.home.position_ned_m == (0.0, 0.0, -0.2) and navigator.home_set
    assert commander.task.reference(1.0).q[2] == pytest.approx(-2.0)  # holding where it is
    assert params.get("COM_INAIR_RST") == 1  # on by default

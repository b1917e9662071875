"""MissionExecutor, socket-free: item progress over a fake two-method runner, and the real guard via a navigator."""

from __future__ import annotations

import numpy as np

from autopilot.mission.executor import DOMAIN_RETRY_S, MissionContext, MissionExecutor
from autopilot.mission.store import Cmd, Frame, MissionItem, MissionStore
from autopilot.modes import navigation as nav
from autopilot.modes.domain import GuardResult
from autopilot.modes.navigation import Domain
from autopilot.navigation.plans import PlanContext
from autopilot.vehicle_api import Home, MissionState, Result
from tests.unit.autopilot.navigation.harness import DESC, DT_S, HOME, PointVehicle, level_q, make_estimate

ALLOWED = GuardResult(True)


class FakeRunner:
    """The executor's LegRunner: records leg sequences and domain requests; the test ends the legs."""

    def __init__(self, guard: GuardResult = ALLOWED):
        self.runs: list[tuple[list, object]] = []
        self.requests: list[Domain] = []
        self.guard = guard

    def run_legs(self, legs, on_done) -> None:
        self.runs.append((legs, on_done))

    def request_domain(self, target: Domain) -> GuardResult:
        self.requests.append(target)
        return self.guard

    def finish(self) -> None:
        _, on_done = self.runs[-1]
        if on_done is not None:
            on_done()


def context(domain: Domain = Domain.DRIVE, radius: float = 0.5) -> MissionContext:
    plan = PlanContext(domain, (0.0, 0.0, 0.0), 1.0, tuple(DESC.arm.stow_rad), 0.5, 10.0, DT_S)
    return MissionContext(plan, Home(HOME), radius, lambda: None, lambda t: None)


def local(seq: int, command: int, x_m: float = 0.0, y_m: float = 0.0, z: float = 0.0, **params) -> MissionItem:
    return MissionItem(seq, Frame.LOCAL_NED, command, x=int(x_m * 1e4), y=int(y_m * 1e4), z=z, **params)


def executor(items: list[MissionItem], runner: FakeRunner) -> tuple[MissionExecutor, list[str]]:
    store = MissionStore()
    store.replace(items)
    texts: list[str] = []
    ex = MissionExecutor(runner, store, texts.append)
    ex.start(0, -1)
    return ex, texts


def test_waypoint_is_reached_after_its_legs_within_the_radius_and_the_hold_time():
    runner = FakeRunner()
    ex, texts = executor([local(0, Cmd.NAV_WAYPOINT, 3.0, 0.0, param1=1.0), local(1, Cmd.NAV_WAYPOINT, 3.0, 4.0)],
                         runner)
    ctx = context()
    ex.step(make_estimate(level_q(), 0.0), ctx)
    legs, _ = runner.runs[-1]
    assert len(legs) == 2  # DRIVE: turn, then drive
    ex.step(make_estimate(level_q((3.0, 0.0, 0.0)), 1.0), ctx)
    assert ex.current == 0  # legs still running
    runner.finish()
    ex.step(make_estimate(level_q((3.0, 0.0, 0.0)), 2.0), ctx)
    ex.step(make_estimate(level_q((3.0, 0.0, 0.0)), 2.5), ctx)
    assert (ex.current, ex.reached) == (0, -1)  # holding param1 = 1 s
    ex.step(make_estimate(level_q((3.0, 0.0, 0.0)), 3.0), ctx)
    assert (ex.current, ex.reached) == (1, 0)
    ex.step(make_estimate(level_q((3.0, 0.0, 0.0)), 3.1), ctx)
    runner.finish()
    ex.step(make_estimate(level_q((3.0, 4.0, 0.0)), 4.0), ctx)
    assert ex.reached == 1
    ex.step(make_estimate(level_q((3.0, 4.0, 0.0)), 4.1), ctx)
    assert ex.mission_state() == MissionState.COMPLETE and texts == ["Mission complete"]


def test_nothing_advances_without_a_context_and_a_new_upload_restarts():
    runner = FakeRunner()
    ex, _ = executor([local(0, Cmd.DO_CHANGE_SPEED, param2=0.7), local(1, Cmd.NAV_WAYPOINT, 1.0)], runner)
    ex.step(make_estimate(level_q(), 0.0), None)  # not in MISSION / disarmed / changing domain
    assert ex.current == 0 and not runner.runs
    ex.step(make_estimate(level_q(), 0.1), context())
    assert ex.current == 1 and ex.take_speed_change() == 0.7 and ex.take_speed_change() is None
    ex.missions.replace([local(0, Cmd.NAV_WAYPOINT, 2.0)])
    ex.step(make_estimate(level_q(), 0.2), context())
    assert (ex.current, ex.reached, ex.state) == (0, -1, MissionState.NOT_STARTED)


def test_land_outside_fly_pauses_with_the_reason():
    runner = FakeRunner()
    ex, texts = executor([MissionItem(0, Frame.GLOBAL_RELATIVE_ALT_INT, Cmd.NAV_LAND)], runner)
    ex.step(make_estimate(level_q(), 0.0), context(Domain.DRIVE))
    assert ex.state == MissionState.PAUSED
    assert texts == ["Mission paused at item 0: landing needs FLY (vehicle is in DRIVE)"]
    legs, _ = runner.runs[-1]
    assert len(legs) == 1  # the hold leg


def test_domain_item_requests_through_the_runner_and_pauses_after_the_retry_time():
    runner = FakeRunner(GuardResult(False, "SWIM needs the vehicle at or below the water surface"))
    ex, texts = executor([local(0, Cmd.DO_SET_MODE, param4=float(Domain.SWIM))], runner)
    ex.step(make_estimate(level_q(), 0.0), context())
    ex.step(make_estimate(level_q(), 1.0), context())
    assert runner.requests == [Domain.SWIM, Domain.SWIM] and ex.state == MissionState.ACTIVE
    ex.step(make_estimate(level_q(), DOMAIN_RETRY_S), context())
    assert ex.state == MissionState.PAUSED and "domain change to SWIM refused" in texts[-1]
    ok = FakeRunner()
    ex, _ = executor([local(0, Cmd.DO_SET_MODE, param4=float(Domain.SWIM))], ok)
    ex.step(make_estimate(level_q(), 0.0), context())
    assert ok.requests == [Domain.SWIM]
    ex.step(make_estimate(level_q(), 1.0), context(Domain.SWIM))  # the transition ended in SWIM
    assert ex.reached == 0


def mission_vehicle(items: list[MissionItem], submerged: float) -> PointVehicle:
    v = PointVehicle(Domain.DRIVE, submerged=submerged)
    v.missions.replace(items)
    v.step()
    assert v.navigator.arm(False).result == Result.ACCEPTED
    assert v.navigator.start_mission(0, -1).result == Result.ACCEPTED
    return v


def test_mission_do_set_mode_honours_dom_swim_subm():
    items = [local(0, Cmd.DO_SET_MODE, param4=float(Domain.SWIM)), local(1, Cmd.DO_CHANGE_SPEED, param2=0.2)]
    strict = mission_vehicle(items, submerged=0.6)
    strict.params.set("DOM_SWIM_SUBM", 0.8)  # 0.6 submerged is not enough now
    assert strict.run_until(lambda: strict.navigator.mission.state == MissionState.PAUSED, DOMAIN_RETRY_S + 1.0)
    assert strict.commander.domain == Domain.DRIVE and strict.commander.transition is None
    assert "submerged 0.60 < 0.80" in strict.texts[-1]
    v = mission_vehicle(items, submerged=0.6)  # default DOM_SWIM_SUBM 0.5
    assert v.run_until(lambda: v.navigator.mission.reached == 1, 5.0)
    assert v.commander.domain == Domain.SWIM and v.navigator.mode == nav.MISSION
    assert v.navigator.speed_m_s == 0.2  # DO_CHANGE_SPEED reached the navigator
    assert v.run_until(lambda: v.navigator.mission.state == MissionState.COMPLETE, 1.0)


def test_mission_waypoints_drive_the_point_vehicle():
    v = mission_vehicle([local(0, Cmd.NAV_WAYPOINT, 2.0, 0.0), local(1, Cmd.NAV_WAYPOINT, 2.0, 2.0)], 0.0)
    assert v.run_until(lambda: v.navigator.mission.state == MissionState.COMPLETE, 40.0)
    assert v.navigator.mission.reached == 1 and "Mission complete" in v.texts
    np.testing.assert_allclose(v.q[:2], [2.0, 2.0], atol=0.05)
    assert v.tasks.count("goto") == 2

"""Mission executor: runs the stored mission item by item (PX4's mission block).

A new upload (`missions.version` changes) restarts from item 0. Each item becomes legs from the pure plan
builders (`autopilot.navigation.plans`) run by a `LegRunner` (the navigator); it is "reached" when they end
(waypoints also need NAV_ACC_RAD, horizontal only in DRIVE). DO_SET_MODE items change the domain through the
runner's `request_domain`, i.e. the one guard `check_transition` with DOM_SWIM_SUBM (a refusal is retried for
DOMAIN_RETRY_S of vehicle time, the vehicle may still be settling on the water, then the mission pauses).
DO_CHANGE_SPEED items are handed to the navigator through `take_speed_change`. When the last item is reached
the mission is COMPLETE and the vehicle holds, still in MISSION (as PX4 does). World NED, vehicle time (s).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autopilot.estimation.base import VehicleEstimate
from autopilot.guidance.legs import Leg
from autopilot.ik.wpi import IkModel
from autopilot.mission.store import Cmd, MissionItem, MissionStore
from autopilot.modes.domain import GuardResult
from autopilot.modes.navigation import Domain
from autopilot.navigation import plans
from autopilot.navigation.plans import PlanContext
from autopilot.navigation.preconditions import ee_refusal, land_refusal, takeoff_refusal
from autopilot.vehicle_api import Home, MissionState, Outcome
from mav_bridge.frames import mission_item_to_ned

log = logging.getLogger(__name__)

DOMAIN_RETRY_S = 10.0
WAYPOINT_SETTLE_S = 15.0  # after its trajectory, a waypoint not within the radius is accepted with a warning


class LegRunner(Protocol):
    """What the executor drives: the vehicle's legs and its domain changes (the navigator implements it)."""

    def run_legs(self, legs: list[Leg], on_done: Callable[[], None] | None) -> None:
        """Replace the running legs; `on_done` runs once when the last one has ended."""

    def request_domain(self, target: Domain) -> GuardResult:
        """Start a domain transition if the domain guard allows it."""


@dataclass(frozen=True)
class MissionContext:
    """What the executor reads in a step of a running mission (MISSION, armed, no domain transition).

    plan: the plan builders' context; home: home and the NED origin (for global frames); acceptance_radius_m:
    NAV_ACC_RAD; ik: the IK model of end-effector items (built on first call); tracked_q: the configuration
    the commander tracks at a vehicle time (None without a task).
    """

    plan: PlanContext
    home: Home
    acceptance_radius_m: float
    ik: Callable[[], IkModel]
    tracked_q: Callable[[float], np.ndarray | None]


ItemDone = Callable[[VehicleEstimate, MissionContext], bool]


class MissionExecutor:
    def __init__(self, runner: LegRunner, missions: MissionStore, announce: Callable[[str], None]):
        self.runner = runner
        self.missions = missions
        self.announce = announce
        self.current = 0
        self.reached = -1
        self.last = -1
        self.state = MissionState.NOT_STARTED
        self._version = missions.version
        self._done: ItemDone | None = None
        self._item_t0 = 0.0
        self._speed_change: float | None = None

    def count(self) -> int:
        return self.missions.count()

    def mission_state(self) -> MissionState:
        return self.state if self.count() else MissionState.NO_MISSION

    def start(self, first: int, last: int) -> None:
        n = self.count()
        self.current = first if 0 <= first < n else 0
        self.last = last if 0 <= last < n else n - 1
        if self.current == 0:
            self.reached = -1
        self.state = MissionState.ACTIVE
        self._done = None
        log.info("mission started at item %d (last %d)", self.current, self.last)

    def set_current(self, seq: int) -> Outcome:
        if not 0 <= seq < max(self.count(), 1):
            return Outcome.denied(f"mission item {seq} does not exist ({self.count()} items)")
        self.current, self._done = seq, None
        if self.state == MissionState.COMPLETE:
            self.state = MissionState.ACTIVE
        return Outcome.accepted()

    def restart_item(self) -> None:
        """Begin the current item again at the next running step (its legs were cleared by the navigator)."""
        self._done = None

    def take_speed_change(self) -> float | None:
        """The speed (m/s, DO_CHANGE_SPEED param2) of the last DO_CHANGE_SPEED item since the last call."""
        speed, self._speed_change = self._speed_change, None
        return speed

    def pause(self, why: str, ctx: MissionContext) -> None:
        self.state = MissionState.PAUSED
        self._done = None
        self.announce(f"Mission paused at item {self.current}: {why}")
        self.runner.run_legs([plans.hold_leg(ctx.plan)], None)

    def step(self, est: VehicleEstimate, ctx: MissionContext | None) -> None:
        """Follow uploads; advance the current item when the mission runs (`ctx` given: MISSION, armed, no
        domain transition)."""
        if self.missions.version != self._version:  # a new mission: from its first item
            self._version = self.missions.version
            self.current, self.reached, self.last, self._done = 0, -1, -1, None
            self.state = MissionState.NOT_STARTED
        if ctx is None or self.state != MissionState.ACTIVE:
            return
        items = self.missions.items()
        last = self.last if 0 <= self.last < len(items) else len(items) - 1
        if self.current > last:
            self.state = MissionState.COMPLETE
            self.announce("Mission complete")
            self.runner.run_legs([plans.hold_leg(ctx.plan)], None)
            return
        item = items[self.current]
        if self._done is None:
            self._item_t0 = est.t
            self._done = self._begin(item, est, ctx)
            if self._done is None:
                return
        if self._done(est, ctx):
            log.info("mission item %d (%d) reached", item.seq, item.command)
            self.reached = self.current
            self.current += 1
            self._done = None

    # --- items ---------------------------------------------------------------------------------------------
    @staticmethod
    def _target(item: MissionItem, est: VehicleEstimate, home: Home) -> np.ndarray:
        """The item's x/y/z as local NED (m); lat/lon 0 keep the current horizontal position."""
        return mission_item_to_ned(item.frame, item.x, item.y, item.z, home.origin, home.geo.alt_m, est.position_ned)

    def _begin(self, item: MissionItem, est: VehicleEstimate, ctx: MissionContext) -> ItemDone | None:
        """Start `item`; returns its done-predicate (None when the mission paused on it)."""
        cmd, plan = item.command, ctx.plan
        if cmd in (Cmd.NAV_WAYPOINT, Cmd.NAV_LOITER_TIME):
            target = self._target(item, est, ctx.home)
            yaw = math.radians(item.param4) if math.isfinite(item.param4) else math.nan
            hold = max(item.param1, 0.0) if math.isfinite(item.param1) else 0.0
            return self._arrived(plans.goto_legs(plan, target, yaw), target, hold)
        if cmd == Cmd.NAV_TAKEOFF:
            alt = plan.home_ned_m[2] - self._target(item, est, ctx.home)[2]
            return self._legs(takeoff_refusal(plan.domain, True, False), lambda: plans.takeoff_legs(plan, alt), ctx)
        if cmd == Cmd.NAV_LAND:
            over = None if item.x == 0 and item.y == 0 else self._target(item, est, ctx.home)
            return self._legs(land_refusal(plan.domain), lambda: plans.land_legs(plan, est.position_ned, over), ctx)
        if cmd == Cmd.NAV_RETURN_TO_LAUNCH:
            return self._legs(None, lambda: plans.rtl_legs(plan, est.position_ned), ctx)
        if cmd == Cmd.DO_CHANGE_SPEED:
            self._speed_change = item.param2
            return lambda _est, _ctx: True
        if cmd == Cmd.DO_SET_MODE:
            return self._domain_item(item)
        if cmd == Cmd.AVVMS_EE_POSE:
            duration = item.param4 if math.isfinite(item.param4) else 0.0
            rpy = (item.param1, item.param2, item.param3)
            return self._legs(ee_refusal(plan.domain, True), lambda: plans.ee_pose_legs(
                plan, ctx.ik(), ctx.tracked_q, self._target(item, est, ctx.home), rpy, duration), ctx)
        log.warning("mission item %d: command %d not executed (skipped)", item.seq, cmd)
        return lambda _est, _ctx: True

    def _run(self, legs: list[Leg]) -> dict[str, bool]:
        """Run `legs`; the returned flag turns True when they have all ended."""
        ended = {"legs": False}
        self.runner.run_legs(legs, lambda: ended.update(legs=True))
        return ended

    def _legs(self, refusal: Outcome | None, legs: Callable[[], list[Leg]], ctx: MissionContext) -> ItemDone | None:
        """Run the legs unless refused (then pause); done when they have all ended."""
        if refusal is not None:
            self.pause(refusal.reason, ctx)
            return None
        ended = self._run(legs())
        return lambda _est, _ctx: ended["legs"]

    def _arrived(self, legs: list[Leg], target: np.ndarray, hold_s: float) -> ItemDone:
        """Run the legs to `target`; done `hold_s` after arriving within NAV_ACC_RAD (or late, off the radius)."""
        ended = self._run(legs)
        state = {"at": None}

        def done(est: VehicleEstimate, ctx: MissionContext) -> bool:
            radius = ctx.acceptance_radius_m
            d = target - est.position_ned
            dist = float(np.hypot(d[0], d[1]) if ctx.plan.domain == Domain.DRIVE else np.linalg.norm(d))
            if state["at"] is None:
                if not ended["legs"]:
                    return False
                late = est.t - self._item_t0 > WAYPOINT_SETTLE_S
                if dist > radius and not late:
                    return False
                if dist > radius:
                    log.warning("waypoint %d accepted %.2f m off (radius %.2f m)", self.current, dist, radius)
                state["at"] = est.t
            return est.t - state["at"] >= hold_s
        return done

    def _domain_item(self, item: MissionItem) -> ItemDone:
        if not (math.isfinite(item.param4) and int(item.param4) in (1, 2, 3)):
            return lambda _est, _ctx: True  # no domain in the item: nothing to change inside a mission
        target = Domain(int(item.param4))
        state = {"requested": False}

        def done(est: VehicleEstimate, ctx: MissionContext) -> bool:
            if ctx.plan.domain == target:
                return True
            if state["requested"]:  # the transition ended in another domain: the bevels did not arrive
                self.pause(f"domain change to {target.name} failed", ctx)
                return False
            guard = self.runner.request_domain(target)
            if guard.allowed:
                state["requested"] = True
            elif est.t - self._item_t0 >= DOMAIN_RETRY_S:
                self.pause(f"domain change to {target.name} refused: {guard.reason}", ctx)
            return False
        return done

"""Mission executor: runs the stored mission item by item through the navigator (PX4's mission block).

A new upload (`missions.version` changes) restarts from item 0. Each item becomes navigator legs; it is
"reached" when they end (waypoints also need NAV_ACC_RAD, horizontal only in DRIVE). DO_SET_MODE items
change the domain (the guards of `check_transition` apply; a refusal is retried for DOMAIN_RETRY_S of
vehicle time, the vehicle may still be settling on the water, then the mission pauses). When the last
item is reached the mission is COMPLETE and the vehicle holds, still in MISSION (as PX4 does).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from autopilot.estimation.base import VehicleEstimate
from autopilot.mission.store import GLOBAL_FRAMES, Cmd, MissionItem, MissionStore
from autopilot.modes.navigation import MISSION as MISSION_MODE
from autopilot.modes.navigation import Domain
from autopilot.vehicle_api import GeoPoint, MissionState, Outcome, geo_to_ned

if TYPE_CHECKING:
    from autopilot.navigator import Navigator

log = logging.getLogger(__name__)

DOMAIN_RETRY_S = 10.0
WAYPOINT_SETTLE_S = 15.0  # after its trajectory, a waypoint not within the radius is accepted with a warning


class MissionExecutor:
    def __init__(self, nav: Navigator, missions: MissionStore):
        self.nav = nav
        self.missions = missions
        self.current = 0
        self.reached = -1
        self.last = -1
        self.state = MissionState.NOT_STARTED
        self._version = missions.version
        self._done: Callable[[VehicleEstimate], bool] | None = None
        self._item_t0 = 0.0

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

    def pause(self, why: str) -> None:
        self.state = MissionState.PAUSED
        self._done = None
        self.nav.announce(f"Mission paused at item {self.current}: {why}")
        self.nav.c.hold_here()

    def step(self, est: VehicleEstimate) -> None:
        """Follow uploads; advance the current item while in MISSION, armed and not changing domain."""
        if self.missions.version != self._version:  # a new mission: from its first item
            self._version = self.missions.version
            self.current, self.reached, self.last, self._done = 0, -1, -1, None
            self.state = MissionState.NOT_STARTED
        c = self.nav.c
        if self.nav.mode != MISSION_MODE or self.state != MissionState.ACTIVE or not c.armed or c.transition:
            return
        items = self.missions.items()
        last = self.last if 0 <= self.last < len(items) else len(items) - 1
        if self.current > last:
            self.state = MissionState.COMPLETE
            self.nav.announce("Mission complete")
            self.nav.c.hold_here()
            return
        item = items[self.current]
        if self._done is None:
            self._item_t0 = est.t
            self._done = self._begin(item, est)
            if self._done is None:
                return
        if self._done(est):
            log.info("mission item %d (%d) reached", item.seq, item.command)
            self.reached = self.current
            self.current += 1
            self._done = None

    # --- items ---------------------------------------------------------------------------------------------
    def _target(self, item: MissionItem, est: VehicleEstimate) -> np.ndarray:
        """The item's x/y/z as local NED (m); lat/lon 0 (or NaN) keep the current horizontal position."""
        nav = self.nav
        if item.frame in GLOBAL_FRAMES:
            if item.x == 0 and item.y == 0:
                n, e = est.position_ned[:2]
                geo = None
            else:
                geo = (item.x / 1e7, item.y / 1e7)
            rel = item.frame not in (0, 5)
            alt = (nav.home.geo.alt_m + item.z) if rel else item.z
            if geo is None:
                return np.array([n, e, nav.home.origin.alt_m - alt])
            return np.array(geo_to_ned(nav.home.origin, GeoPoint(geo[0], geo[1], alt)))
        return np.array([item.x / 1e4, item.y / 1e4, item.z])

    def _begin(self, item: MissionItem, est: VehicleEstimate) -> Callable[[VehicleEstimate], bool] | None:
        """Start `item`; returns its done-predicate (None when the mission paused on it)."""
        nav, cmd = self.nav, item.command
        if cmd in (Cmd.NAV_WAYPOINT, Cmd.NAV_LOITER_TIME):
            target = self._target(item, est)
            yaw = math.radians(item.param4) if math.isfinite(item.param4) else math.nan
            nav.run_legs(nav.goto_legs(target, yaw), None)
            hold = max(item.param1, 0.0) if math.isfinite(item.param1) else 0.0
            return self._arrived(target, hold)
        if cmd == Cmd.NAV_TAKEOFF:
            alt = nav.home.position_ned_m[2] - self._target(item, est)[2]
            return self._legs(nav.takeoff_refusal(), lambda: nav.takeoff_legs(alt))
        if cmd == Cmd.NAV_LAND:
            if nav.c.domain != Domain.FLY:
                return self._pause_on(Outcome.denied(f"landing needs FLY (vehicle is in {nav.c.domain.name})"))
            target = self._target(item, est)
            legs = [] if item.x == 0 and item.y == 0 else [nav.goto_leg(np.r_[target[:2], est.position_ned[2]])]
            nav.run_legs(legs + [nav.land_leg()], None)
            return lambda _est: not nav.busy()
        if cmd == Cmd.NAV_RETURN_TO_LAUNCH:
            nav.run_legs(nav.rtl_legs(), None)
            return lambda _est: not nav.busy()
        if cmd == Cmd.DO_CHANGE_SPEED:
            nav.change_speed(item.param2)
            return lambda _est: True
        if cmd == Cmd.DO_SET_MODE:
            return self._domain_item(item)
        if cmd == Cmd.AVVMS_EE_POSE:
            duration = item.param4 if math.isfinite(item.param4) else 0.0
            rpy = (item.param1, item.param2, item.param3)
            return self._legs(nav.ee_refusal(), lambda: nav.ee_legs(self._target(item, est), rpy, duration))
        log.warning("mission item %d: command %d not executed (skipped)", item.seq, cmd)
        return lambda _est: True

    def _legs(self, refusal: Outcome | None, legs: Callable[[], list]) -> Callable[[VehicleEstimate], bool] | None:
        """Run the legs unless refused (then pause); done when they have all ended."""
        if refusal is not None:
            return self._pause_on(refusal)
        self.nav.run_legs(legs(), None)
        return lambda _est: not self.nav.busy()

    def _pause_on(self, outcome: Outcome) -> None:
        self.pause(outcome.reason)
        return None

    def _arrived(self, target: np.ndarray, hold_s: float) -> Callable[[VehicleEstimate], bool]:
        nav = self.nav
        radius = nav.params.get("NAV_ACC_RAD")
        state = {"at": None}

        def done(est: VehicleEstimate) -> bool:
            d = target - est.position_ned
            dist = float(np.hypot(d[0], d[1]) if nav.c.domain == Domain.DRIVE else np.linalg.norm(d))
            if state["at"] is None:
                if nav.busy():
                    return False
                late = est.t - self._item_t0 > WAYPOINT_SETTLE_S and not nav.busy()
                if dist > radius and not late:
                    return False
                if dist > radius:
                    log.warning("waypoint %d accepted %.2f m off (radius %.2f m)", self.current, dist, radius)
                state["at"] = est.t
            return est.t - state["at"] >= hold_s
        return done

    def _domain_item(self, item: MissionItem) -> Callable[[VehicleEstimate], bool]:
        nav = self.nav
        if not (math.isfinite(item.param4) and int(item.param4) in (1, 2, 3)):
            return lambda _est: True  # no domain in the item: nothing to change inside a mission
        target = Domain(int(item.param4))
        state = {"requested": False}

        def done(est: VehicleEstimate) -> bool:
            if nav.c.domain == target and nav.c.transition is None:
                return True
            if state["requested"]:
                if nav.c.transition is None:  # ended in another domain: the bevels did not arrive
                    self.pause(f"domain change to {target.name} failed")
                return False
            guard = nav.c.request_domain(target)
            if guard.allowed:
                state["requested"] = True
            elif est.t - self._item_t0 >= DOMAIN_RETRY_S:
                self.pause(f"domain change to {target.name} refused: {guard.reason}")
            return False
        return done

"""Navigator: the mode machine, the `VehicleCommander` the GCS services call, over the `Commander` (PX4's navigator).

Each navigation mode becomes tasks for the commander, per domain (docs/interfaces.md §3): HOLD holds the pose,
TAKEOFF/LAND (FLY only) climb to MIS_TAKEOFF_ALT / descend until contact or water, RTL climbs to
RTL_RETURN_ALT and lands (FLY), drives home (DRIVE) or surfaces first and swims home (SWIM), MISSION runs
the `MissionExecutor`, OFFBOARD and MANUAL/POSCTL move a set-point task (`navigation.offboard`).
Motion is a `LegSequence` of legs built by the pure `navigation.plans` from a `PlanContext`; the refusals
live in `navigation.preconditions`. Vehicle time (s) from the estimate; world NED, body FRD.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from autopilot.commander import Commander
from autopilot.estimation.base import VehicleEstimate
from autopilot.guidance.legs import Leg, LegSequence
from autopilot.ik.wpi import IkModel, build_ik_model
from autopilot.mission.executor import MissionContext, MissionExecutor
from autopilot.mission.store import MissionStore
from autopilot.modes import navigation as nav
from autopilot.modes.domain import GuardResult
from autopilot.modes.navigation import Domain, NavMode
from autopilot.modes.transition import TransitionState
from autopilot.navigation import plans
from autopilot.navigation import preconditions as pre
from autopilot.navigation.offboard import SetpointSwitch
from autopilot.navigation.plans import PlanContext
from autopilot.params.store import ParamStore
from autopilot.vehicle_api import (
    AttitudeSetpoint,
    GeoPoint,
    Home,
    Outcome,
    RepositionTarget,
    Result,
    Setpoint,
    StickInput,
    VehicleSnapshot,
    geo_to_ned,
)

log = logging.getLogger(__name__)

DOMAIN_MAX_SPEED_M_S = {Domain.DRIVE: 1.0, Domain.FLY: 3.0, Domain.SWIM: 0.4}


class Navigator:
    """Mode logic on top of the Commander; `step(est)` runs before `Commander.step` every control step."""

    def __init__(self, commander: Commander, params: ParamStore, missions: MissionStore, origin: GeoPoint,
                 dt_s: float, announce: Callable[[str], None] = lambda text: None):
        self.commander = commander
        self.params = params
        self.dt_s = dt_s
        self.announce = announce
        self.mode: NavMode = nav.HOLD
        self.home = Home(origin)
        self.home_set = False
        self.speed_m_s = math.nan  # DO_CHANGE_SPEED; NaN = MPC_XY_CRUISE
        self.est: VehicleEstimate | None = None
        self.legs = LegSequence()
        self.setpoints = SetpointSwitch(commander, lambda text: self.announce(text))
        self._pending: tuple[NavMode, Domain] | None = None
        self._ik: IkModel | None = None
        self.mission = MissionExecutor(self, missions, lambda text: self.announce(text))

    # --- state used by the snapshot ---------------------------------------------------------------------------
    def intended_mode(self) -> NavMode | None:
        """The mode to enter when the running domain transition ends (None when none is pending)."""
        return self._pending[0] if self._pending else None

    def ik_model(self) -> IkModel:
        """The IK model for end-effector moves (docs/control.md §1), built on first use (pinocchio model build)."""
        if self._ik is None:
            self._ik = build_ik_model(self.commander.desc, self.dt_s, posture_rad=np.array(plans.Q_WORK),
                                      posture_gain=plans.POSTURE_GAIN)
        return self._ik

    def speed(self) -> float:
        """Horizontal speed (m/s): DO_CHANGE_SPEED or MPC_XY_CRUISE, at most the domain's limit."""
        base = self.params.get("MPC_XY_CRUISE") if math.isnan(self.speed_m_s) else self.speed_m_s
        return min(base, DOMAIN_MAX_SPEED_M_S[self.commander.domain])

    def plan_context(self) -> PlanContext:
        """The values the plan builders take, as they are now."""
        c = self.commander
        return PlanContext(c.domain, tuple(self.home.position_ned_m), self.speed(), tuple(c.q_stow),
                           self.params.get("DOM_SWIM_SUBM"), self.params.get("RTL_RETURN_ALT"), self.dt_s)

    def prearm_failure(self) -> str | None:
        return pre.prearm_failure(self.est, self.commander.transition is not None, self.params.get("DOM_SWIM_SUBM"))

    # --- LegRunner (the mission executor's view) ---------------------------------------------------------------
    def run_legs(self, legs: list[Leg], on_done: Callable[[], None] | None) -> None:
        self.legs.set(legs, on_done)
        if self.est is not None:
            self._advance_legs(self.est)

    def request_domain(self, target: Domain) -> GuardResult:
        return self.commander.request_domain(target)

    # --- VehicleCommander ---------------------------------------------------------------------------------
    def arm(self, force: bool) -> Outcome:
        if (refusal := pre.arm_refusal(self.est, self.prearm_failure(), force)) is not None:
            return refusal
        guard = self.commander.arm()
        if not guard.allowed:
            return Outcome.denied(guard.reason)
        if not self.home_set:
            self._set_home_here()
        self._enter(nav.HOLD)
        return Outcome.accepted()

    def disarm(self, force: bool) -> Outcome:
        if (refusal := pre.disarm_refusal(self.commander.domain, self.est, force)) is not None:
            return refusal
        self.commander.disarm()
        self.legs.clear()
        self.mode = nav.HOLD
        return Outcome.accepted()

    def set_mode(self, mode: NavMode, domain: Domain | None) -> Outcome:
        if domain is None or domain == self.commander.domain:
            return self._mode_outcome(mode)
        guard = self.request_domain(domain)
        if not guard.allowed:
            return Outcome(Result.TEMPORARILY_REJECTED if guard.temporary else Result.DENIED, guard.reason)
        self.legs.clear()
        if self.mode == nav.MISSION:
            self.mission.restart_item()  # its legs are gone: begin the item again after the transition
        self._pending = (mode, domain)
        return Outcome(Result.IN_PROGRESS, poll=self._poll_domain(domain))

    def _poll_domain(self, domain: Domain) -> Callable[[VehicleSnapshot], Outcome | None]:
        def poll(_snap: VehicleSnapshot) -> Outcome | None:
            if self.commander.transition is not None:
                return None
            if self.commander.domain == domain:
                return Outcome.accepted()
            return Outcome(Result.FAILED, f"domain transition to {domain.name} failed (bevels did not arrive)")
        return poll

    def _mode_outcome(self, mode: NavMode) -> Outcome:
        if mode == nav.TAKEOFF:
            return self.takeoff(self.params.get("MIS_TAKEOFF_ALT"))
        if mode == nav.LAND:
            return self.land()
        if mode == nav.RTL:
            return self.rtl()
        if mode == nav.MISSION:
            return self.start_mission(self.mission.current, -1)
        self._enter(mode)
        return Outcome.accepted()

    def takeoff(self, altitude_m: float) -> Outcome:
        c = self.commander
        if (refusal := pre.takeoff_refusal(c.domain, c.armed, c.transition is not None)) is not None:
            return refusal
        self._enter(nav.TAKEOFF)
        self.run_legs(plans.takeoff_legs(self.plan_context(), altitude_m), lambda: self._enter(nav.HOLD))
        return Outcome.accepted()

    def land(self) -> Outcome:
        if (refusal := pre.land_refusal(self.commander.domain)) is not None:
            return refusal
        self._enter(nav.LAND)
        self.run_legs([plans.land_leg(self.plan_context())], self._landed)
        return Outcome.accepted()

    def _landed(self) -> None:
        """End of LAND/RTL: on the ground the motors stop (disarm, as PX4 does); on the water hold, armed."""
        if self.est is not None and self.est.in_contact and self.est.submerged_fraction == 0.0:
            self.commander.disarm()
            self.announce("Landed: disarmed")
        self._enter(nav.HOLD)

    def rtl(self) -> Outcome:
        if (refusal := pre.armed_refusal("return", self.commander.armed)) is not None:
            return refusal
        self._enter(nav.RTL)
        after = self._landed if self.commander.domain == Domain.FLY else lambda: self._enter(nav.HOLD)
        self.run_legs(plans.rtl_legs(self.plan_context(), self.est.position_ned), after)
        return Outcome.accepted()

    def reposition(self, target: RepositionTarget) -> Outcome:
        if (refusal := pre.armed_refusal("reposition", self.commander.armed)) is not None:
            return refusal
        if math.isfinite(target.speed_m_s) and target.speed_m_s > 0:
            self.speed_m_s = target.speed_m_s
        self._enter(nav.HOLD)
        position = np.asarray(target.position_ned_m, dtype=float)
        self.run_legs(plans.goto_legs(self.plan_context(), position, target.yaw_rad), None)
        return Outcome.accepted()

    def change_speed(self, speed_m_s: float) -> Outcome:
        if speed_m_s > 0:
            self.speed_m_s = speed_m_s
        elif speed_m_s == -1:
            self.speed_m_s = math.nan  # back to the default
        return Outcome.accepted()

    def set_home(self, home: GeoPoint | None) -> Outcome:
        if home is None:
            if self.est is None:
                return Outcome(Result.TEMPORARILY_REJECTED, "no state estimate yet")
            self._set_home_here()
        else:
            self.home = Home(self.home.origin, geo_to_ned(self.home.origin, home))
            self.home_set = True
        return Outcome.accepted()

    def start_mission(self, first: int, last: int) -> Outcome:
        if self.mission.count() == 0:
            return Outcome.denied("no mission uploaded")
        if (refusal := pre.armed_refusal("mission start", self.commander.armed)) is not None:
            return refusal
        self._enter(nav.MISSION)
        self.mission.start(first, last)
        return Outcome.accepted()

    def set_mission_current(self, seq: int) -> Outcome:
        return self.mission.set_current(seq)

    def ee_pose(self, position_ned_m, rpy_rad, duration_s: float) -> Outcome:
        if (refusal := pre.ee_refusal(self.commander.domain, self.commander.armed)) is not None:
            return refusal
        self._enter(nav.HOLD)
        legs = plans.ee_pose_legs(self.plan_context(), self.ik_model(), self._tracked_q, position_ned_m, rpy_rad,
                                  duration_s)
        self.run_legs(legs, None)
        return Outcome.accepted()

    def recover_in_air(self, est: VehicleEstimate, home_ned_m: tuple[float, float, float]) -> None:
        """In-air restart (docs/crash_safety.md §1): take the flying vehicle over armed in HOLD where `est` (the first
        estimate) has it; home is `home_ned_m` (the ground under it: the launch point is lost with the process that
        knew it)."""
        self.commander.take_over_in_flight(est)
        self.home = Home(self.home.origin, tuple(float(v) for v in home_ned_m))
        self.home_set = True
        self._enter(nav.HOLD)

    def reboot(self) -> Outcome:
        if (refusal := pre.reboot_refusal(self.commander.armed)) is not None:
            return refusal
        self.legs.clear()
        self.mode = nav.HOLD
        self.speed_m_s = math.nan
        self.commander.stack.reset()
        self.announce("Autopilot restarted (navigation state reset)")
        return Outcome.accepted()

    def set_offboard_setpoint(self, setpoint: Setpoint | AttitudeSetpoint) -> Outcome | None:
        """Track a position/velocity or an attitude set-point in OFFBOARD (see `SetpointSwitch.set_setpoint`)."""
        return self.setpoints.set_setpoint(setpoint, self.plan_context(), self.est, self.mode == nav.OFFBOARD)

    def set_manual_input(self, sticks: StickInput) -> None:
        self.setpoints.set_sticks(sticks)

    # --- per step -------------------------------------------------------------------------------------------
    def step(self, est: VehicleEstimate) -> None:
        """Advance the mode logic one control step (before `Commander.step`)."""
        c = self.commander
        first = self.est is None
        self.est = est
        if first and not self.home_set:
            self._set_home_here()
        if self._pending is not None and c.transition is None:
            mode, domain = self._pending
            self._pending = None
            if c.domain == domain:
                self._mode_outcome(mode)
            elif c.last_transition_state == TransitionState.FAILED:
                self.announce(f"Domain change to {domain.name} failed")
        self.setpoints.step(est, self.mode in (nav.MANUAL, nav.POSCTL), self.dt_s)
        self._advance_legs(est)
        running = self.mode == nav.MISSION and c.armed and c.transition is None
        self.mission.step(est, self._mission_context() if running else None)
        speed = self.mission.take_speed_change()
        if speed is not None:
            self.change_speed(speed)

    def _advance_legs(self, est: VehicleEstimate) -> None:
        if self.commander.armed and self.commander.transition is None:
            self.legs.advance(est, self.commander)

    # --- helpers ------------------------------------------------------------------------------------------
    def _mission_context(self) -> MissionContext:
        return MissionContext(self.plan_context(), self.home, self.params.get("NAV_ACC_RAD"), self.ik_model,
                              self._tracked_q)

    def _tracked_q(self, t_s: float) -> np.ndarray | None:
        """The configuration the commander's task asks for at `t_s` (None without a task)."""
        task = self.commander.task
        return None if task is None else task.reference(t_s).q

    def _enter(self, mode: NavMode) -> None:
        """Switch the mode; HOLD, OFFBOARD and the stick modes start their task at once."""
        if mode != self.mode:
            log.info("mode %s -> %s", self.mode.name, mode.name)
        self.mode = mode
        self.legs.clear()
        self.setpoints.clear()
        if mode == nav.HOLD:
            self.commander.hold_here()
        elif mode == nav.OFFBOARD and self.est is not None:
            self.setpoints.start_offboard(self.plan_context(), self.est)
        elif mode in (nav.MANUAL, nav.POSCTL) and self.est is not None:
            self.setpoints.start_manual(self.plan_context(), self.est)

    def _set_home_here(self) -> None:
        self.home = Home(self.home.origin, tuple(float(v) for v in self.est.position_ned))
        self.home_set = True

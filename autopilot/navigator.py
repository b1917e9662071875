"""Navigator: the `VehicleCommander` the GCS services call, over the real `Commander` (PX4's navigator role).

Each navigation mode becomes tasks for the commander, per domain (DESIGN.md §3): HOLD holds the pose,
TAKEOFF/LAND (FLY only) climb to MIS_TAKEOFF_ALT / descend until contact or water, RTL climbs to
RTL_RETURN_ALT and lands (FLY), drives home (DRIVE) or surfaces first and swims home (SWIM), MISSION runs
the `MissionExecutor`, OFFBOARD and MANUAL/POSCTL move a `SetpointTask` from setpoints / sticks (an
`AttitudeTask` for SET_ATTITUDE_TARGET in FLY and SWIM; refused in DRIVE).
Motion is a `LegSequence` (autopilot/guidance/legs.py): each leg starts a task when the previous one ends, so a DRIVE
leg turns in place before it drives. Vehicle time (s) from the estimate; world NED, body FRD.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from autopilot.commander import Commander
from autopilot.estimation.base import VehicleEstimate
from autopilot.guidance.attitude import AttitudeTask, max_collective_n
from autopilot.guidance.legs import Leg, LegSequence
from autopilot.guidance.motion import (
    DescendTask,
    SetpointTask,
    ee_pose_legs,
    move_task,
    turn_task,
)
from autopilot.guidance.tasks import level_quaternion, yaw_of
from autopilot.mission.executor import MissionExecutor
from autopilot.mission.store import MissionStore
from autopilot.modes import navigation as nav
from autopilot.modes.navigation import Domain, NavMode
from autopilot.modes.transition import TransitionState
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
CLIMB_SPEED_M_S = 0.8
LAND_SPEED_M_S = 0.5
SURFACE_SPEED_M_S = 0.3
SURFACED_FRACTION = 0.95  # RTL while swimming: ascend until the hull is this little submerged
TURN_FIRST_RAD = 0.35  # DRIVE: turn in place first when the heading error is larger
STICK_TIMEOUT_S = 0.5
STICK_SPEED_M_S = 1.0
STICK_YAW_RATE_RAD_S = 0.8
class Navigator:
    """Mode logic on top of the Commander; `step(est)` runs before `Commander.step` every control step."""

    def __init__(self, commander: Commander, params: ParamStore, missions: MissionStore, origin: GeoPoint,
                 dt_s: float, announce: Callable[[str], None] = lambda text: None):
        self.c = commander
        self.params = params
        self.dt_s = dt_s
        self.announce = announce
        self.mode: NavMode = nav.HOLD
        self.home = Home(origin)
        self.home_set = False
        self.speed_m_s = math.nan  # DO_CHANGE_SPEED; NaN = MPC_XY_CRUISE
        self.est: VehicleEstimate | None = None
        self.legs = LegSequence()
        self._pending: tuple[NavMode, Domain] | None = None
        self._setpoint: SetpointTask | AttitudeTask | None = None
        self._attitude_refused = False
        self._sticks: StickInput | None = None
        self._last_setpoint: Setpoint | None = None
        self._ik = None
        self.mission = MissionExecutor(self, missions)

    # --- state used by the snapshot and the executor --------------------------------------------------
    def busy(self) -> bool:
        """True while a leg sequence runs (a mission item waits on it)."""
        return self.legs.busy()

    def intended_mode(self) -> NavMode | None:
        """The mode to enter when the running domain transition ends (None when none is pending)."""
        return self._pending[0] if self._pending else None

    def ik_model(self):
        """The IK model for end-effector moves (MATH.md §5), built on first use (pinocchio model build)."""
        if self._ik is None:
            from autopilot.guidance.motion import POSTURE_GAIN, Q_WORK
            from autopilot.ik.wpi import build_ik_model

            self._ik = build_ik_model(self.c.desc, self.dt_s, posture_rad=np.array(Q_WORK), posture_gain=POSTURE_GAIN)
        return self._ik

    def speed(self) -> float:
        base = self.params.get("MPC_XY_CRUISE") if math.isnan(self.speed_m_s) else self.speed_m_s
        return min(base, DOMAIN_MAX_SPEED_M_S[self.c.domain])

    def landed(self) -> bool:
        est = self.est
        if est is None:
            return True
        return self.c.domain != Domain.FLY or est.in_contact or est.submerged_fraction > 0.0

    def prearm_failure(self) -> str | None:
        est = self.est
        if est is None:
            return "no state estimate yet"
        if self.c.transition is not None:
            return "domain transition in progress"
        if not est.gps_fix and est.submerged_fraction < self.params.get("DOM_SWIM_SUBM"):
            return "no GPS fix"
        return None

    # --- VehicleCommander ---------------------------------------------------------------------------------
    def arm(self, force: bool) -> Outcome:
        reason = self.prearm_failure()
        if reason is not None and not (force and self.est is not None):
            return Outcome(Result.TEMPORARILY_REJECTED if self.est is None else Result.DENIED,
                           f"pre-arm check failed: {reason}")
        guard = self.c.arm()
        if not guard.allowed:
            return Outcome.denied(guard.reason)
        if not self.home_set:
            self._set_home_here()
        self._enter(nav.HOLD)
        return Outcome.accepted()

    def disarm(self, force: bool) -> Outcome:
        if not force and not self.landed():
            return Outcome.denied("disarm refused in the air (use force)")
        self.c.disarm()
        self._clear()
        self.mode = nav.HOLD
        return Outcome.accepted()

    def set_mode(self, mode: NavMode, domain: Domain | None) -> Outcome:
        if domain is None or domain == self.c.domain:
            return self._mode_outcome(mode)
        guard = self.c.request_domain(domain)
        if not guard.allowed:
            return Outcome(Result.TEMPORARILY_REJECTED if guard.temporary else Result.DENIED, guard.reason)
        self._clear()
        self._pending = (mode, domain)
        return Outcome(Result.IN_PROGRESS, poll=self._poll_domain(domain))

    def _poll_domain(self, domain: Domain) -> Callable[[VehicleSnapshot], Outcome | None]:
        def poll(_snap: VehicleSnapshot) -> Outcome | None:
            if self.c.transition is not None:
                return None
            if self.c.domain == domain:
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
        refusal = self.takeoff_refusal()
        if refusal is not None:
            return refusal
        self._enter(nav.TAKEOFF)
        self.run_legs(self.takeoff_legs(altitude_m), lambda: self._enter(nav.HOLD))
        return Outcome.accepted()

    def takeoff_refusal(self) -> Outcome | None:
        if self.c.domain != Domain.FLY:
            return Outcome.denied(f"take-off needs FLY (vehicle is in {self.c.domain.name}: change domain first)")
        if not self.c.armed:
            return Outcome.denied("take-off needs the vehicle armed")
        if self.c.transition is not None:
            return Outcome(Result.TEMPORARILY_REJECTED, "domain transition in progress")
        return None

    def takeoff_legs(self, altitude_m: float) -> list[Leg]:
        """Climb straight up to `altitude_m` above home."""
        return [self._climb_leg(self.home.position_ned_m[2] - altitude_m)]

    def land(self) -> Outcome:
        if self.c.domain != Domain.FLY:
            return Outcome.denied(f"landing needs FLY (vehicle is in {self.c.domain.name})")
        self._enter(nav.LAND)
        self.run_legs([self.land_leg()], self._landed)
        return Outcome.accepted()

    def _landed(self) -> None:
        """End of LAND/RTL: on the ground the motors stop (disarm, as PX4 does); on the water hold, armed."""
        if self.est is not None and self.est.in_contact and self.est.submerged_fraction == 0.0:
            self.c.disarm()
            self.announce("Landed: disarmed")
        self._enter(nav.HOLD)

    def rtl(self) -> Outcome:
        if not self.c.armed:
            return Outcome.denied("return needs the vehicle armed")
        self._enter(nav.RTL)
        self.run_legs(self.rtl_legs(), self._landed if self.c.domain == Domain.FLY else lambda: self._enter(nav.HOLD))
        return Outcome.accepted()

    def rtl_legs(self) -> list[Leg]:
        """Per domain: FLY climbs to RTL_RETURN_ALT, flies home and lands; DRIVE drives home; SWIM surfaces first."""
        home = np.asarray(self.home.position_ned_m, dtype=float)
        domain = self.c.domain
        if domain == Domain.FLY:
            z = min(self.est.position_ned[2], home[2] - self.params.get("RTL_RETURN_ALT"))
            return [self._climb_leg(z), self.goto_leg(np.r_[home[:2], z]), self.land_leg()]
        if domain == Domain.DRIVE:
            return self.goto_legs(home)
        surface = Leg(lambda est: DescendTask(self._q_here(est), -SURFACE_SPEED_M_S, est.t, "surface"),
                       lambda est: est.submerged_fraction <= SURFACED_FRACTION)
        return [surface, Leg(lambda est: self._move(est, np.r_[home[:2], est.position_ned[2]]))]

    def reposition(self, target: RepositionTarget) -> Outcome:
        if not self.c.armed:
            return Outcome.denied("reposition needs the vehicle armed")
        if math.isfinite(target.speed_m_s) and target.speed_m_s > 0:
            self.speed_m_s = target.speed_m_s
        self._enter(nav.HOLD)
        self.run_legs(self.goto_legs(np.asarray(target.position_ned_m, dtype=float), target.yaw_rad), None)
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
        if not self.c.armed:
            return Outcome.denied("mission start needs the vehicle armed")
        self._enter(nav.MISSION)
        self.mission.start(first, last)
        return Outcome.accepted()

    def set_mission_current(self, seq: int) -> Outcome:
        return self.mission.set_current(seq)

    def ee_pose(self, position_ned_m, rpy_rad, duration_s: float) -> Outcome:
        refusal = self.ee_refusal()
        if refusal is not None:
            return refusal
        self._enter(nav.HOLD)
        self.run_legs(self.ee_legs(position_ned_m, rpy_rad, duration_s), None)
        return Outcome.accepted()

    def ee_refusal(self) -> Outcome | None:
        if self.c.domain != Domain.SWIM:
            return Outcome.denied(f"end-effector pose needs SWIM (vehicle is in {self.c.domain.name})")
        if not self.c.armed:
            return Outcome.denied("end-effector pose needs the vehicle armed")
        return None

    def ee_legs(self, position_ned_m, rpy_rad, duration_s: float) -> list[Leg]:
        return ee_pose_legs(self, np.asarray(position_ned_m, float), np.asarray(rpy_rad, float), duration_s)

    def reboot(self) -> Outcome:
        if self.c.armed:
            return Outcome.denied("reboot denied while armed")
        self._clear()
        self.mode = nav.HOLD
        self.speed_m_s = math.nan
        self.c.stack.reset()
        self.announce("Autopilot restarted (navigation state reset)")
        return Outcome.accepted()

    def set_offboard_setpoint(self, setpoint: Setpoint | AttitudeSetpoint) -> Outcome | None:
        """Track a position/velocity or an attitude set-point in OFFBOARD (switching the task when the kind changes).

        SET_ATTITUDE_TARGET is refused in DRIVE (a rover has no attitude or thrust to give): announced once per
        refused stream, and a refused set-point does not keep OFFBOARD alive.
        """
        attitude = isinstance(setpoint, AttitudeSetpoint)
        if attitude and self.c.domain == Domain.DRIVE:
            if not self._attitude_refused:
                self.announce("SET_ATTITUDE_TARGET denied in DRIVE (use SET_POSITION_TARGET_*)")
            self._attitude_refused = True
            return Outcome.denied("attitude set-points need FLY or SWIM")
        self._attitude_refused = False
        self._last_setpoint = setpoint
        if self.mode == nav.OFFBOARD and self.est is not None:
            if isinstance(self._setpoint, AttitudeTask) != attitude:
                self._start_offboard_task(self.est)
            else:
                self._setpoint.set_target(setpoint)
        return None

    def set_manual_input(self, sticks: StickInput) -> None:
        self._sticks = sticks

    # --- per step -------------------------------------------------------------------------------------------
    def step(self, est: VehicleEstimate) -> None:
        """Advance the mode logic one control step (before `Commander.step`)."""
        first = self.est is None
        self.est = est
        if first and not self.home_set:
            self._set_home_here()
        if self._pending is not None and self.c.transition is None:
            mode, domain = self._pending
            self._pending = None
            if self.c.domain == domain:
                self._mode_outcome(mode)
            elif self.c.last_transition_state == TransitionState.FAILED:
                self.announce(f"Domain change to {domain.name} failed")
        if self.mode in (nav.MANUAL, nav.POSCTL) and self._setpoint is not None:
            self._setpoint.set_sticks(self._sticks, est, self.c.domain)
        if isinstance(self._setpoint, AttitudeTask) and self.c.task is self._setpoint:
            self._setpoint.advance(est, self.dt_s)
        elif self._setpoint is not None and self.c.task is self._setpoint:
            self._setpoint.advance(est.t, self.dt_s)
        self._advance_legs(est)
        self.mission.step(est)

    def _advance_legs(self, est: VehicleEstimate) -> None:
        if self.c.armed and self.c.transition is None:
            self.legs.advance(est, self.c)

    # --- helpers ------------------------------------------------------------------------------------------
    def run_legs(self, legs: list[Leg], after: Callable[[], None] | None) -> None:
        self.legs.set(legs, after)
        if self.est is not None:
            self._advance_legs(self.est)

    def _clear(self) -> None:
        self.legs.clear()

    def _enter(self, mode: NavMode) -> None:
        """Switch the mode; HOLD, OFFBOARD and the stick modes start their task at once."""
        if mode != self.mode:
            log.info("mode %s -> %s", self.mode.name, mode.name)
        self.mode = mode
        self._clear()
        self._setpoint = None
        if mode == nav.HOLD:
            self.c.hold_here()
        elif mode == nav.OFFBOARD and self.est is not None:
            self._start_offboard_task(self.est)
        elif mode in (nav.MANUAL, nav.POSCTL) and self.est is not None:
            self._setpoint = SetpointTask.at(self._q_here(self.est), self.speed())
            self.c.start_task(self._setpoint)

    def _start_offboard_task(self, est: VehicleEstimate) -> None:
        """OFFBOARD task from where the vehicle is: an AttitudeTask for attitude set-points, else a SetpointTask."""
        sp = self._last_setpoint
        if isinstance(sp, AttitudeSetpoint) and self.c.domain == Domain.DRIVE:
            sp = None  # e.g. OFFBOARD asked with a domain change to DRIVE: hold until a position set-point comes
        if isinstance(sp, AttitudeSetpoint):
            q = est.state.q.copy()
            if self.c.domain != Domain.SWIM:
                q[7:] = self.c.q_stow
            self._setpoint = AttitudeTask(q, max_collective_n(self.c.desc, self.c.domain), self.c.domain)
        else:
            self._setpoint = SetpointTask.at(self._q_here(est), self.speed())
        if sp is not None:
            self._setpoint.set_target(sp)
        self.c.start_task(self._setpoint)

    def _set_home_here(self) -> None:
        self.home = Home(self.home.origin, tuple(float(v) for v in self.est.position_ned))
        self.home_set = True

    def _q_here(self, est: VehicleEstimate) -> np.ndarray:
        """The current configuration, level; arm stowed outside SWIM."""
        q = est.state.q.copy()
        q[3:7] = level_quaternion(yaw_of(q[3:7]))
        if self.c.domain != Domain.SWIM:
            q[7:] = self.c.q_stow
        return q

    def _move(self, est: VehicleEstimate, target: np.ndarray, yaw: float = math.nan):
        return move_task(self._q_here(est), target, yaw, self.speed(), est.t)

    def _climb_leg(self, z: float) -> Leg:
        def start(est):
            p = est.position_ned
            return move_task(self._q_here(est), np.array([p[0], p[1], z]), math.nan, CLIMB_SPEED_M_S, est.t, "climb")
        return Leg(start)

    def goto_leg(self, target: np.ndarray, yaw: float = math.nan) -> Leg:
        return Leg(lambda est: self._move(est, target, yaw))

    def land_leg(self) -> Leg:
        swim = self.params.get("DOM_SWIM_SUBM")
        return Leg(lambda est: DescendTask(self._q_here(est), LAND_SPEED_M_S, est.t, "land"),
                    lambda est: est.in_contact or est.submerged_fraction >= min(1.0, swim + 0.1))

    def goto_legs(self, target: np.ndarray, yaw: float = math.nan) -> list[Leg]:
        """Legs to `target` (NED; z ignored in DRIVE): DRIVE turns toward it first when needed."""
        if self.c.domain != Domain.DRIVE:
            return [self.goto_leg(target, yaw)]

        def heading(est) -> float:
            d = target[:2] - est.position_ned[:2]
            return float(math.atan2(d[1], d[0])) if np.hypot(*d) > 0.3 else yaw_of(est.state.q[3:7])

        def turn(est):
            err = (heading(est) - yaw_of(est.state.q[3:7]) + math.pi) % (2 * math.pi) - math.pi
            return turn_task(self._q_here(est), heading(est), est.t) if abs(err) > TURN_FIRST_RAD else None
        return [Leg(turn), Leg(lambda est: self._move(est, np.r_[target[:2], est.position_ned[2]], heading(est)))]

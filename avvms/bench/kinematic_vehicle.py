"""A kinematic stand-in vehicle implementing `VehicleCommander`, for the GCS benchmark and protocol tests.

It moves a point toward its target at a fixed speed, runs missions item by item and takes 1 s of
vehicle time per domain transition. The real autopilot loop (`autopilot/loop.py`) replaces it; it
exists so the protocol layer can be tested over real sockets without the plant and controller.
World: flat ground at down = 0 (home at the NED origin); `submerged_fraction` is set by the test.
"""

from __future__ import annotations

import math

from autopilot.mission.store import Cmd, MissionStore
from autopilot.modes import navigation as nav
from autopilot.modes.navigation import Domain, NavMode
from autopilot.params.store import ParamStore
from autopilot.vehicle_api import (
    Battery,
    DomainTransition,
    GeoPoint,
    Home,
    LandedState,
    MissionState,
    Outcome,
    RepositionTarget,
    Result,
    SensorHealth,
    TransitionState,
    VehicleSnapshot,
    geo_to_ned,
)
from mav_bridge.defaults import DEFAULT_HOME
from mav_bridge.frames import mission_item_to_ned

TRANSITION_S = 1.0
HOME = GeoPoint(*DEFAULT_HOME)


class KinematicVehicle:
    def __init__(self, params: ParamStore, missions: MissionStore, domain: Domain = Domain.FLY,
                 home: GeoPoint = HOME) -> None:
        self.params, self.missions = params, missions
        self.t = 0.0
        self.pos = [0.0, 0.0, 0.0]
        self.vel = (0.0, 0.0, 0.0)
        self.yaw = 0.0
        self.armed = False
        self.domain = domain
        self.mode: NavMode = nav.HOLD
        self.home = Home(home)
        self.target: list[float] | None = None
        self.speed = params.get("MPC_XY_CRUISE")
        self.submerged_fraction = 0.0
        self.health = SensorHealth()
        self.battery_remaining = 1.0
        self.transition: tuple[Domain, float] | None = None
        self.last_transition: DomainTransition | None = None
        self.mission_seq, self.mission_reached, self.mission_last = 0, -1, -1
        self.mission_state = MissionState.NO_MISSION
        self._mission_version = missions.version
        self.loiter_until: float | None = None
        self.calls: list[tuple] = []
        self.setpoint = None
        self.sticks = None
        self.ee_target = None

    # -- VehicleCommander ----------------------------------------------------------------------------
    def arm(self, force: bool) -> Outcome:
        self.calls.append(("arm", force))
        self.armed = True
        return Outcome.accepted()

    def disarm(self, force: bool) -> Outcome:
        self.calls.append(("disarm", force))
        if not force and self.domain == Domain.FLY and not self._on_ground():
            return Outcome.denied("disarm refused in the air (use force)")
        self.armed = False
        return Outcome.accepted()

    def set_mode(self, mode: NavMode, domain: Domain | None) -> Outcome:
        self.calls.append(("set_mode", mode, domain))
        self._enter(mode)
        if domain is None:
            return Outcome.accepted()
        self.transition = (domain, self.t)

        def poll(snap: VehicleSnapshot) -> Outcome | None:
            return Outcome.accepted() if snap.domain == domain and self.transition is None else None
        return Outcome(Result.IN_PROGRESS, poll=poll)

    def _enter(self, mode: NavMode) -> None:
        self.mode = mode
        if mode == nav.HOLD:
            self.target = list(self.pos)
        elif mode == nav.RTL:
            self.target = [0.0, 0.0, self.pos[2]]
        elif mode == nav.LAND:
            self.target = [self.pos[0], self.pos[1], 0.0]
        elif mode == nav.MISSION:
            self.mission_state = MissionState.ACTIVE if self.missions.count() else MissionState.NO_MISSION

    def takeoff(self, altitude_m: float) -> Outcome:
        self.calls.append(("takeoff", altitude_m))
        if not self.armed:
            return Outcome.denied("take-off needs the vehicle armed")
        self.mode = nav.TAKEOFF
        self.target = [self.pos[0], self.pos[1], -altitude_m]
        return Outcome.accepted()

    def land(self) -> Outcome:
        self.calls.append(("land",))
        self._enter(nav.LAND)
        return Outcome.accepted()

    def rtl(self) -> Outcome:
        self.calls.append(("rtl",))
        self._enter(nav.RTL)
        return Outcome.accepted()

    def reposition(self, target: RepositionTarget) -> Outcome:
        self.calls.append(("reposition", target))
        self.mode = nav.HOLD
        self.target = list(target.position_ned_m)
        return Outcome.accepted()

    def change_speed(self, speed_m_s: float) -> Outcome:
        self.calls.append(("change_speed", speed_m_s))
        self.speed = speed_m_s
        return Outcome.accepted()

    def set_home(self, home: GeoPoint | None) -> Outcome:
        self.calls.append(("set_home", home))
        ned = tuple(self.pos) if home is None else geo_to_ned(self.home.origin, home)
        self.home = Home(self.home.origin, ned)
        return Outcome.accepted()

    def start_mission(self, first: int, last: int) -> Outcome:
        self.calls.append(("start_mission", first, last))
        self.mission_seq, self.mission_last = first, last
        self._enter(nav.MISSION)
        return Outcome.accepted()

    def set_mission_current(self, seq: int) -> Outcome:
        self.calls.append(("set_mission_current", seq))
        self.mission_seq = seq
        return Outcome.accepted()

    def ee_pose(self, position_ned_m, rpy_rad, duration_s: float) -> Outcome:
        self.calls.append(("ee_pose", position_ned_m, rpy_rad, duration_s))
        self.ee_target = (position_ned_m, rpy_rad)
        return Outcome.accepted()

    def reboot(self) -> Outcome:
        self.calls.append(("reboot",))
        return Outcome.accepted()

    def set_offboard_setpoint(self, setpoint) -> None:
        self.setpoint = setpoint
        if self.mode == nav.OFFBOARD and hasattr(setpoint, "position_ned_m"):
            self.target = [c if math.isnan(p) else p for p, c in zip(setpoint.position_ned_m, self.pos)]

    def set_manual_input(self, sticks) -> None:
        self.sticks = sticks

    # -- kinematics ------------------------------------------------------------------------------------
    def _on_ground(self) -> bool:
        return self.pos[2] >= -0.01

    def _move(self, dt: float) -> bool:
        """Step toward the target; True when there."""
        if self.target is None or not self.armed:
            self.vel = (0.0, 0.0, 0.0)
            return self.target is None
        d = [t - p for t, p in zip(self.target, self.pos)]
        dist = math.sqrt(sum(x * x for x in d))
        step = min(dist, self.speed * dt)
        if dist > 1e-9:
            self.pos = [p + x / dist * step for p, x in zip(self.pos, d)]
            self.vel = tuple(x / dist * step / dt for x in d)
        else:
            self.vel = (0.0, 0.0, 0.0)
        return dist - step <= self.params.get("NAV_ACC_RAD") * 0.2

    def _item_target(self, it) -> list[float]:
        return mission_item_to_ned(it.frame, it.x, it.y, it.z, self.home.origin, self.home.geo.alt_m, self.pos).tolist()

    def _run_mission(self, dt: float) -> None:
        items = self.missions.items()
        last = self.mission_last if self.mission_last >= 0 else len(items) - 1
        if self.mission_seq > last or not items:
            self.mission_state = MissionState.COMPLETE  # stays in MISSION, holding, as PX4 does
            self.target = list(self.pos)
            self._move(dt)
            return
        it = items[self.mission_seq]
        done = True
        if it.command in (Cmd.NAV_WAYPOINT, Cmd.NAV_TAKEOFF, Cmd.NAV_LAND, Cmd.NAV_LOITER_TIME):
            self.target = self._item_target(it)
            done = self._move(dt)
            if done and it.command == Cmd.NAV_LOITER_TIME:
                self.loiter_until = self.loiter_until or self.t + it.param1
                done = self.t >= self.loiter_until
        elif it.command == Cmd.DO_SET_MODE and it.param4 in (1, 2, 3):
            if self.transition is None and self.domain != Domain(int(it.param4)):
                self.transition = (Domain(int(it.param4)), self.t)
            done = self.transition is None
        elif it.command == Cmd.DO_CHANGE_SPEED and it.param2 > 0:
            self.speed = it.param2
        elif it.command == Cmd.AVVMS_EE_POSE:
            self.ee_target = ((it.x / 1e4, it.y / 1e4, it.z), (it.param1, it.param2, it.param3))
        if done:
            self.loiter_until = None
            self.mission_reached = self.mission_seq
            self.mission_seq += 1

    def step(self, dt: float) -> VehicleSnapshot:
        self.t += dt
        if self.missions.version != self._mission_version:  # a new mission starts from its first item
            self._mission_version = self.missions.version
            self.mission_seq, self.mission_reached, self.mission_last = 0, -1, -1
            self.mission_state = MissionState.NOT_STARTED
        if self.transition is not None and self.t - self.transition[1] >= TRANSITION_S:
            self.domain, self.transition = self.transition[0], None
            self.last_transition = DomainTransition(self.domain, TransitionState.DONE, 1.0)
        if self.mode == nav.MISSION and self.armed:
            self._run_mission(dt)
        elif self._move(dt) and self.mode == nav.TAKEOFF:
            self.mode = nav.HOLD
        if self.transition is not None:
            progress = (self.t - self.transition[1]) / TRANSITION_S
            trans = DomainTransition(self.transition[0], TransitionState.IN_PROGRESS, progress)
        else:
            trans = self.last_transition
        on_ground = self._on_ground()
        landed = LandedState.ON_GROUND if on_ground or self.domain != Domain.FLY else LandedState.IN_AIR
        return VehicleSnapshot(
            time_s=self.t, position_ned_m=tuple(self.pos), velocity_ned_m_s=self.vel,
            q_wxyz=(math.cos(self.yaw / 2), 0.0, 0.0, math.sin(self.yaw / 2)),
            angular_velocity_frd_rad_s=(0.0, 0.0, 0.0),
            armed=self.armed, domain=self.domain, nav_mode=self.mode, landed_state=landed,
            ground_contact=on_ground and self.submerged_fraction < 0.5, submerged_fraction=self.submerged_fraction,
            home=self.home, health=self.health, transition=trans,
            battery=Battery(remaining=self.battery_remaining),
            mission_current_seq=self.mission_seq, mission_reached_seq=self.mission_reached,
            mission_state=self.mission_state if self.missions.count() else MissionState.NO_MISSION)

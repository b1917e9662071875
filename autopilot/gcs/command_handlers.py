"""The command handlers: what each MAV_CMD does, as `VehicleCommander` calls, and the table with its param rules.

Each handler is (context, request, snapshot) → (Outcome, messages to send after the ACK); the protocol
around them (ACKs, IN_PROGRESS, resends) is `commands.CommandService`. What a command means in each domain
comes from `modes.navigation` and `modes.domain`; positions go through `mav_bridge.frames`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.gcs.commands import CommandRequest, CommandSpec, Handled, ParamRule
from autopilot.gcs.failure import INJECT_FAILURE_RULES, FailureService, inject_failure
from autopilot.gcs.streams import StreamService
from autopilot.mission.store import MissionStore
from autopilot.modes import navigation as nav
from autopilot.modes.domain import DomainSituation, check_transition
from autopilot.params.store import ParamStore
from autopilot.vehicle_api import (
    GeoPoint,
    Outcome,
    RepositionTarget,
    Result,
    TransitionState,
    VehicleCommander,
    VehicleSnapshot,
)
from mav_bridge import dialect
from mav_bridge.frames import Frame, altitude_amsl, is_global, position_to_ned

mavlink = dialect.load()
ARM_FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: arm/disarm even if the checks fail (PX4, ArduPilot)


@dataclass
class HandlerContext:
    """What the handlers use: the commander, parameters, streams (per link), missions, offboard readiness, the
    failure-injection service."""

    commander: VehicleCommander
    params: ParamStore
    streams: StreamService
    missions: MissionStore
    offboard_ready: Callable[[float], bool]
    failure: FailureService | None = None


def _ok() -> Outcome:
    return Outcome.accepted()


def _arm(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    force = req.p(2) == ARM_FORCE_MAGIC
    if req.p(1) == 1:
        if not force and not snap.health.prearm:  # PX4: TEMPORARILY_REJECTED while the estimator converges
            result = Result.DENIED if snap.estimator.converged else Result.TEMPORARILY_REJECTED
            return Outcome(result, f"Preflight Fail: {snap.health.prearm_reason or 'pre-arm checks failed'}"), []
        return ctx.commander.arm(force), []
    return ctx.commander.disarm(force), []


def _target_domain(value: float) -> nav.Domain | None:
    return None if math.isnan(value) or value == 0 else nav.Domain(int(value))


def _set_mode_to(ctx: HandlerContext, mode: nav.NavMode, domain: nav.Domain | None, snap: VehicleSnapshot) -> Outcome:
    target = domain or snap.domain
    reason = nav.mode_available(mode, target)
    if reason:
        return Outcome.denied(reason)
    if mode == nav.OFFBOARD and not ctx.offboard_ready(snap.time_s):
        return Outcome.denied("OFFBOARD needs a recent setpoint first")
    if domain is not None and domain != snap.domain:
        busy = snap.transition is not None and snap.transition.state == TransitionState.IN_PROGRESS
        situation = DomainSituation.of(snap.domain, busy, snap.ground_contact, snap.submerged_fraction)
        guard = check_transition(domain, situation, ctx.params.get("DOM_SWIM_SUBM"))
        if not guard.allowed:
            return Outcome(Result.TEMPORARILY_REJECTED if guard.temporary else Result.DENIED, guard.reason)
    return ctx.commander.set_mode(mode, domain if domain != snap.domain else None)


def _set_mode(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    if not int(req.p(1)) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return Outcome.denied("only custom modes are supported (param1 bit 0)"), []
    mode = nav.parse_mode(req.p(2), req.p(3))
    if mode is None:
        sub = 0 if math.isnan(req.p(3)) else int(req.p(3))
        return Outcome.denied(f"unknown mode {nav.mode_name(int(req.p(2)), sub)}"), []
    return _set_mode_to(ctx, mode, _target_domain(req.p(4)), snap), []


def _set_standard_mode(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    mode = nav.mode_for_standard(int(req.p(1)), snap.domain)
    if mode is None:
        return Outcome(Result.FAILED, f"standard mode {int(req.p(1))} not available in {snap.domain.name}"), []
    return _set_mode_to(ctx, mode, None, snap), []


def _needs_fly(action: str, snap: VehicleSnapshot) -> Outcome | None:
    if snap.domain != nav.Domain.FLY:
        return Outcome.denied(f"{action} needs FLY (vehicle is in {snap.domain.name})")
    return None


def _takeoff(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    denied = _needs_fly("take-off", snap)
    alt = ctx.params.get("MIS_TAKEOFF_ALT") if math.isnan(req.p(7)) else req.p(7)
    return (denied or ctx.commander.takeoff(alt)), []


def _land(ctx: HandlerContext, _req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    return (_needs_fly("landing", snap) or ctx.commander.land()), []


def _rtl(ctx: HandlerContext, _req: CommandRequest, _snap: VehicleSnapshot) -> Handled:
    return ctx.commander.rtl(), []


def _frame(req: CommandRequest) -> int:
    """The request's MAV_FRAME; COMMAND_LONG positions are global with altitude AMSL."""
    return Frame.GLOBAL if req.frame is None else req.frame


def _reposition(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    frame = _frame(req)
    if frame != Frame.LOCAL_NED and not is_global(frame):
        return Outcome.denied(f"DO_REPOSITION: frame {frame} not supported"), []
    speed = req.p(1) if req.p(1) > 0 else math.nan
    change_mode = math.isnan(req.p(2)) or bool(int(req.p(2)) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
    ned = position_to_ned(frame, req.p(5), req.p(6), req.p(7), snap.home.origin, snap.home.geo.alt_m,
                          snap.position_ned_m)  # NaN axes keep the current position
    target = RepositionTarget(tuple(float(v) for v in ned), req.p(4), speed, change_mode)
    return ctx.commander.reposition(target), []


def _change_speed(ctx: HandlerContext, req: CommandRequest, _snap: VehicleSnapshot) -> Handled:
    speed = req.p(2)
    if math.isnan(speed) or speed < 0:  # -1: no change, -2: back to default
        speed = ctx.params.get("MPC_XY_CRUISE") if speed == -2 else math.nan
    return (ctx.commander.change_speed(speed) if not math.isnan(speed) else _ok()), []


def _set_home(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    if req.p(1) == 1:
        return ctx.commander.set_home(None), []
    for i, label in ((5, "latitude"), (6, "longitude"), (7, "altitude")):
        if math.isnan(req.p(i)):
            return Outcome.denied(f"DO_SET_HOME: param{i} ({label}) is NaN"), []
    frame = _frame(req)
    if not is_global(frame):
        return Outcome.denied(f"DO_SET_HOME: frame {frame} not supported"), []
    alt = altitude_amsl(frame, req.p(7), snap.home.geo.alt_m)
    return ctx.commander.set_home(GeoPoint(req.p(5), req.p(6), alt)), []


def _mission_start(ctx: HandlerContext, req: CommandRequest, _snap: VehicleSnapshot) -> Handled:
    n = ctx.missions.count()
    if n == 0:
        return Outcome.denied("no mission uploaded"), []
    first = 0 if math.isnan(req.p(1)) else int(req.p(1))
    last = n - 1 if math.isnan(req.p(2)) or req.p(2) < 0 else int(req.p(2))
    if first >= n:
        return Outcome.denied(f"MISSION_START: param1 (first item) = {first} beyond the {n} items"), []
    return ctx.commander.start_mission(first, min(last, n - 1)), []


def _set_mission_current(ctx: HandlerContext, req: CommandRequest, _snap: VehicleSnapshot) -> Handled:
    n = ctx.missions.count()
    seq = int(req.p(1))
    if seq >= n:
        return Outcome.denied(f"DO_SET_MISSION_CURRENT: param1 (seq) = {seq} beyond the {n} items"), []
    return ctx.commander.set_mission_current(seq), []


def _message_interval(ctx: HandlerContext, req: CommandRequest, _snap: VehicleSnapshot) -> Handled:
    reason = ctx.streams.set_interval(req.link, int(req.p(1)), req.p(2))
    return (Outcome.denied(reason) if reason else _ok()), []


def _request_message(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    index = 0 if math.isnan(req.p(2)) else int(req.p(2))
    msgs = ctx.streams.build(int(req.p(1)), snap, index)
    if not msgs:
        return Outcome(Result.DENIED, ""), []
    return _ok(), msgs


def _home_position(ctx: HandlerContext, _req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    return _ok(), ctx.streams.build(mavlink.MAVLINK_MSG_ID_HOME_POSITION, snap) or []


def _capabilities(ctx: HandlerContext, _req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    return _ok(), ctx.streams.build(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, snap) or []


def _reboot(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    what = int(req.p(1))
    if what == mavlink.REBOOT_SHUTDOWN_ACTION_NONE:
        return _ok(), []
    if what != mavlink.REBOOT_SHUTDOWN_ACTION_REBOOT:
        return Outcome.denied("only reboot (param1 = 1) is supported"), []
    if snap.armed:
        return Outcome.denied("reboot denied while armed"), []
    return ctx.commander.reboot(), []


def _ee_pose(ctx: HandlerContext, req: CommandRequest, _snap: VehicleSnapshot) -> Handled:
    duration = 0.0 if math.isnan(req.p(4)) else req.p(4)
    return ctx.commander.ee_pose((req.p(5), req.p(6), req.p(7)), (req.p(1), req.p(2), req.p(3)), duration), []


_TWO_PI = 2 * math.pi
_YAW = ParamRule(4, "yaw", -_TWO_PI, _TWO_PI)
_LAT, _LON = ParamRule(5, "latitude", -90, 90), ParamRule(6, "longitude", -180, 180)
_ALT = ParamRule(7, "altitude", -1e4, 1e5)


def _spec(command: int, handler: Callable[[HandlerContext, CommandRequest, VehicleSnapshot], Handled],
          *rules: ParamRule) -> tuple[int, CommandSpec[HandlerContext]]:
    """A table entry named after the dialect's MAV_CMD entry (without the prefix)."""
    name = mavlink.enums["MAV_CMD"][command].name.removeprefix("MAV_CMD_")
    return command, CommandSpec(name, handler, rules)


HANDLERS: dict[int, CommandSpec[HandlerContext]] = dict([
    _spec(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, _arm, ParamRule(1, "arm", 0, 1, False, True)),
    _spec(mavlink.MAV_CMD_DO_SET_MODE, _set_mode, ParamRule(1, "base mode", 0, 255, False, True),
          ParamRule(2, "main mode", 0, 255, False, True), ParamRule(3, "sub mode", 0, 255, True, True),
          ParamRule(4, "domain", 0, 3, True, True)),
    _spec(mavlink.MAV_CMD_DO_SET_STANDARD_MODE, _set_standard_mode,
          ParamRule(1, "standard mode", 0, 255, False, True)),
    _spec(mavlink.MAV_CMD_NAV_TAKEOFF, _takeoff, _YAW, ParamRule(7, "altitude", 0.5, 100.0)),
    _spec(mavlink.MAV_CMD_NAV_LAND, _land, _YAW, _LAT, _LON),
    _spec(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, _rtl),
    _spec(mavlink.MAV_CMD_DO_REPOSITION, _reposition, ParamRule(1, "ground speed", -1, 50),
          ParamRule(2, "flags", 0, 255), _YAW, _LAT, _LON, _ALT),
    _spec(mavlink.MAV_CMD_DO_CHANGE_SPEED, _change_speed, ParamRule(1, "speed type", 0, 3),
          ParamRule(2, "speed", -2, 50)),
    _spec(mavlink.MAV_CMD_DO_SET_HOME, _set_home, ParamRule(1, "use current", 0, 1, False, True), _LAT, _LON, _ALT),
    _spec(mavlink.MAV_CMD_MISSION_START, _mission_start, ParamRule(1, "first item", 0, 65535, True, True),
          ParamRule(2, "last item", -1, 65535, True, True)),
    _spec(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, _set_mission_current, ParamRule(1, "seq", 0, 65535, False, True)),
    _spec(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, _message_interval, ParamRule(1, "message id", 0, 2**24, False, True),
          ParamRule(2, "interval", -1, 1e8, False)),
    _spec(mavlink.MAV_CMD_REQUEST_MESSAGE, _request_message, ParamRule(1, "message id", 0, 2**24, False, True)),
    _spec(mavlink.MAV_CMD_GET_HOME_POSITION, _home_position),
    _spec(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, _capabilities),
    _spec(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, _reboot, ParamRule(1, "autopilot", 0, 3, False, True)),
    _spec(mavlink.MAV_CMD_AVVMS_EE_POSE, _ee_pose,
          ParamRule(1, "roll", -_TWO_PI, _TWO_PI, False), ParamRule(2, "pitch", -_TWO_PI, _TWO_PI, False),
          ParamRule(3, "yaw", -_TWO_PI, _TWO_PI, False), ParamRule(4, "duration", 0, 600),
          ParamRule(5, "north", -1e4, 1e4, False), ParamRule(6, "east", -1e4, 1e4, False),
          ParamRule(7, "down", -1e4, 1e4, False)),
    _spec(mavlink.MAV_CMD_INJECT_FAILURE, inject_failure, *INJECT_FAILURE_RULES),
])

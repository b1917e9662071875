"""COMMAND_LONG / COMMAND_INT service: validation, the command → handler table and COMMAND_ACKs.

Accepts target component 1 or 0 (MAVProxy sends 0), ACKs the requester at once on the link it came on;
long actions (a domain change) get IN_PROGRESS, repeated every 0.5 s, then the final result. Unknown
commands: UNSUPPORTED. NaN (where not "default"), inf or out-of-range parameters: DENIED plus a
STATUSTEXT naming the parameter. Handlers turn MAVLink semantics into `VehicleCommander` calls;
what a command means in each domain comes from `modes.navigation` and `modes.domain`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.gcs.streams import StreamService
from autopilot.mission.store import MissionStore
from autopilot.modes import navigation as nav
from autopilot.modes.domain import DomainSituation, check_transition
from autopilot.params.store import ParamStore
from autopilot.vehicle_api import (
    GeoPoint,
    LandedState,
    Outcome,
    RepositionTarget,
    Result,
    TransitionState,
    VehicleCommander,
    VehicleSnapshot,
    geo_to_ned,
)
from mav_bridge import dialect

log = logging.getLogger(__name__)

PROGRESS_RESEND_S = 0.5  # wall seconds: MAVSDK waits 3 s after each progress ACK
PENDING_TIMEOUT_S = 60.0  # vehicle seconds before a long action is reported FAILED
INT32_MAX = 2**31 - 1


@dataclass(frozen=True)
class CommandRequest:
    """A command normalised from COMMAND_LONG or COMMAND_INT.

    `params` p1..p7; for COMMAND_INT p5/p6 are converted to degrees (global frames) or metres (local),
    INT32_MAX → NaN. `frame` is None for COMMAND_LONG.
    """

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None
    source: tuple[int, int]
    link: str

    def p(self, i: int) -> float:
        return self.params[i - 1]


@dataclass
class _Pending:
    request: CommandRequest
    poll: Callable[[VehicleSnapshot], Outcome | None]
    started_vehicle_s: float
    last_progress_wall_s: float


def request_from_message(msg, link: str) -> CommandRequest:
    """CommandRequest from a COMMAND_LONG or COMMAND_INT message."""
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    if msg.get_type() == "COMMAND_LONG":
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return CommandRequest(msg.command, tuple(float(v) for v in p), None, src, link)
    scale = 1e7 if msg.frame in (0, 3, 5, 6, 10, 11) else (1e4 if msg.frame in (1, 7, 8, 9) else 1.0)
    x = math.nan if msg.x == INT32_MAX else msg.x / scale
    y = math.nan if msg.y == INT32_MAX else msg.y / scale
    p = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
    return CommandRequest(msg.command, tuple(float(v) for v in p), int(msg.frame), src, link)


class CommandService:
    """Receives commands, ACKs them and tracks the long ones until their final result."""

    def __init__(self, sysid: int, ctx: HandlerContext,
                 send: Callable[[str, object], None], statustext: Callable[[int, str], None]) -> None:
        self.sysid = sysid
        self.ctx = ctx
        self._send = send
        self._statustext = statustext
        self._pending: dict[tuple[int, tuple[int, int]], _Pending] = {}

    def handle(self, msg, link: str, snap: VehicleSnapshot, wall_s: float) -> None:
        """Process one COMMAND_LONG / COMMAND_INT received on `link`."""
        if msg.target_system not in (self.sysid, 0) or msg.target_component not in (1, 0):
            log.debug("command %d for %d/%d ignored", msg.command, msg.target_system, msg.target_component)
            return
        req = request_from_message(msg, link)
        key = (req.command, req.source)
        if key in self._pending:  # a retransmission while the action runs
            self._ack(req, Result.IN_PROGRESS, self._progress(snap))
            return
        spec = HANDLERS.get(req.command)
        if spec is None:
            log.info("command %d from %s: unsupported", req.command, req.source)
            self._ack(req, Result.UNSUPPORTED)
            return
        problem = check_params(spec, req)
        if problem:
            log.warning("command %s denied: %s", spec.name, problem)
            self._ack(req, Result.DENIED)
            self._statustext(4, problem)
            return
        try:
            outcome, after = spec.handler(self.ctx, req, snap)
        except Exception:
            log.exception("command %s failed", spec.name)
            outcome, after = Outcome(Result.FAILED, f"{spec.name}: internal error"), []
        if outcome.result == Result.IN_PROGRESS and outcome.poll is None:
            log.error("command %s: IN_PROGRESS without a poll function, reported ACCEPTED", spec.name)
            outcome = Outcome(Result.ACCEPTED, outcome.reason)
        self._finish(req, spec.name, outcome)
        if outcome.result == Result.IN_PROGRESS:
            self._pending[key] = _Pending(req, outcome.poll, snap.time_s, wall_s)
        for m in after:
            self._send(req.link, m)

    def step(self, snap: VehicleSnapshot, wall_s: float) -> None:
        """Resolve or refresh long actions."""
        for key, pend in list(self._pending.items()):
            name = HANDLERS[pend.request.command].name
            final = pend.poll(snap)
            if final is None and snap.time_s - pend.started_vehicle_s > PENDING_TIMEOUT_S:
                final = Outcome(Result.FAILED, f"{name}: timed out after {PENDING_TIMEOUT_S:g} s")
            if final is not None:
                del self._pending[key]
                self._finish(pend.request, name, final)
            elif wall_s - pend.last_progress_wall_s >= PROGRESS_RESEND_S:
                pend.last_progress_wall_s = wall_s
                self._ack(pend.request, Result.IN_PROGRESS, self._progress(snap))

    def _finish(self, req: CommandRequest, name: str, outcome: Outcome) -> None:
        self._ack(req, outcome.result)  # the ACK first: the client's 0.5 s timer is running
        if outcome.result in (Result.DENIED, Result.TEMPORARILY_REJECTED, Result.FAILED) and outcome.reason:
            self._statustext(4, outcome.reason if name in outcome.reason else f"{name}: {outcome.reason}")

    @staticmethod
    def _progress(snap: VehicleSnapshot) -> int:
        """COMMAND_ACK.progress (0..100) of a running action: the domain transition's, the only long one."""
        if snap.transition is None:
            return 0
        return max(0, min(100, int(snap.transition.progress * 100)))

    def _ack(self, req: CommandRequest, result: Result, progress: int = 0) -> None:
        ack = dialect.load().MAVLink_command_ack_message(req.command, int(result), progress, 0, *req.source)
        self._send(req.link, ack)


# ---- handlers -------------------------------------------------------------------------------------------


@dataclass
class HandlerContext:
    """What the handlers use: the commander, parameters, streams (per link), missions, offboard readiness."""

    commander: VehicleCommander
    params: ParamStore
    streams: StreamService
    missions: MissionStore
    offboard_ready: Callable[[float], bool]


@dataclass(frozen=True)
class ParamRule:
    """Parameter `index` (1..7) named `label`: finite within [lo, hi]; NaN allowed (= default) if `nan_ok`."""

    index: int
    label: str
    lo: float
    hi: float
    nan_ok: bool = True
    integer: bool = False


Handled = tuple[Outcome, list]
HandlerFn = Callable[[HandlerContext, CommandRequest, VehicleSnapshot], Handled]


@dataclass(frozen=True)
class CommandSpec:
    name: str
    handler: HandlerFn
    rules: tuple[ParamRule, ...] = ()


def check_params(spec: CommandSpec, req: CommandRequest) -> str:
    """Empty string, or the STATUSTEXT naming the first bad parameter."""
    for rule in spec.rules:
        v = req.p(rule.index)
        if math.isnan(v):
            if not rule.nan_ok:
                return f"{spec.name}: param{rule.index} ({rule.label}) is NaN"
            continue
        if math.isinf(v):
            return f"{spec.name}: param{rule.index} ({rule.label}) is infinite"
        if not rule.lo <= v <= rule.hi or (rule.integer and not v.is_integer()):
            kind = "an integer in " if rule.integer else ""
            return f"{spec.name}: param{rule.index} ({rule.label}) = {v:g} not {kind}[{rule.lo:g}, {rule.hi:g}]"
    return ""


def _ok() -> Outcome:
    return Outcome.accepted()


def _arm(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    force = req.p(2) == 21196
    if req.p(1) == 1:
        if not force and not snap.health.prearm:
            return Outcome.denied("arming denied: pre-arm checks failed"), []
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
        situation = DomainSituation(snap.domain, busy, snap.ground_contact, snap.landed_state == LandedState.ON_GROUND,
                                    snap.submerged_fraction)
        guard = check_transition(domain, situation, ctx.params.get("DOM_SWIM_SUBM"))
        if not guard.allowed:
            return Outcome(Result.TEMPORARILY_REJECTED if guard.temporary else Result.DENIED, guard.reason)
    return ctx.commander.set_mode(mode, domain if domain != snap.domain else None)


def _set_mode(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    if not int(req.p(1)) & 1:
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


def _local_target(req: CommandRequest, snap: VehicleSnapshot) -> tuple[float, float, float]:
    """p5/p6/p7 in the command's frame → local NED; NaN axes keep the current position."""
    frame = 0 if req.frame is None else req.frame
    cur, home = snap.position_ned_m, snap.home
    x, y, z = req.p(5), req.p(6), req.p(7)
    if frame == 1:
        return (cur[0] if math.isnan(x) else x, cur[1] if math.isnan(y) else y, cur[2] if math.isnan(z) else z)
    geo = snap.geo
    lat, lon = (geo.lat_deg if math.isnan(x) else x), (geo.lon_deg if math.isnan(y) else y)
    if math.isnan(z):
        alt = geo.alt_m
    elif frame in (0, 5):
        alt = z
    else:  # relative to home (terrain frames too: no terrain model)
        alt = home.geo.alt_m + z
    return geo_to_ned(home.origin, GeoPoint(lat, lon, alt))


def _reposition(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    speed = req.p(1) if req.p(1) > 0 else math.nan
    change_mode = math.isnan(req.p(2)) or bool(int(req.p(2)) & 1)  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    target = RepositionTarget(_local_target(req, snap), req.p(4), speed, change_mode)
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
    frame = 0 if req.frame is None else req.frame
    alt = req.p(7) if frame in (0, 5) else snap.home.geo.alt_m + req.p(7)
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
    return _ok(), ctx.streams.build(242, snap) or []


def _capabilities(ctx: HandlerContext, _req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    return _ok(), ctx.streams.build(148, snap) or []


def _reboot(ctx: HandlerContext, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    what = int(req.p(1))
    if what == 0:
        return _ok(), []
    if what != 1:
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
HANDLERS: dict[int, CommandSpec] = {
    400: CommandSpec("COMPONENT_ARM_DISARM", _arm, (ParamRule(1, "arm", 0, 1, False, True),)),
    176: CommandSpec("DO_SET_MODE", _set_mode, (ParamRule(1, "base mode", 0, 255, False, True),
                                                ParamRule(2, "main mode", 0, 255, False, True),
                                                ParamRule(3, "sub mode", 0, 255, True, True),
                                                ParamRule(4, "domain", 0, 3, True, True))),
    262: CommandSpec("DO_SET_STANDARD_MODE", _set_standard_mode, (ParamRule(1, "standard mode", 0, 255, False, True),)),
    22: CommandSpec("NAV_TAKEOFF", _takeoff, (_YAW, ParamRule(7, "altitude", 0.5, 100.0))),
    21: CommandSpec("NAV_LAND", _land, (_YAW, _LAT, _LON)),
    20: CommandSpec("NAV_RETURN_TO_LAUNCH", _rtl),
    192: CommandSpec("DO_REPOSITION", _reposition, (ParamRule(1, "ground speed", -1, 50), ParamRule(2, "flags", 0, 255),
                                                    _YAW, _LAT, _LON, _ALT)),
    178: CommandSpec("DO_CHANGE_SPEED", _change_speed, (ParamRule(1, "speed type", 0, 3),
                                                        ParamRule(2, "speed", -2, 50))),
    179: CommandSpec("DO_SET_HOME", _set_home, (ParamRule(1, "use current", 0, 1, False, True), _LAT, _LON, _ALT)),
    300: CommandSpec("MISSION_START", _mission_start, (ParamRule(1, "first item", 0, 65535, True, True),
                                                       ParamRule(2, "last item", -1, 65535, True, True))),
    224: CommandSpec("DO_SET_MISSION_CURRENT", _set_mission_current, (ParamRule(1, "seq", 0, 65535, False, True),)),
    511: CommandSpec("SET_MESSAGE_INTERVAL", _message_interval, (ParamRule(1, "message id", 0, 2**24, False, True),
                                                                 ParamRule(2, "interval", -1, 1e8, False))),
    512: CommandSpec("REQUEST_MESSAGE", _request_message, (ParamRule(1, "message id", 0, 2**24, False, True),)),
    410: CommandSpec("GET_HOME_POSITION", _home_position),
    520: CommandSpec("REQUEST_AUTOPILOT_CAPABILITIES", _capabilities),
    246: CommandSpec("PREFLIGHT_REBOOT_SHUTDOWN", _reboot, (ParamRule(1, "autopilot", 0, 3, False, True),)),
    46100: CommandSpec("AVVMS_EE_POSE", _ee_pose, (
        ParamRule(1, "roll", -_TWO_PI, _TWO_PI, False), ParamRule(2, "pitch", -_TWO_PI, _TWO_PI, False),
        ParamRule(3, "yaw", -_TWO_PI, _TWO_PI, False), ParamRule(4, "duration", 0, 600),
        ParamRule(5, "north", -1e4, 1e4, False), ParamRule(6, "east", -1e4, 1e4, False),
        ParamRule(7, "down", -1e4, 1e4, False))),
}

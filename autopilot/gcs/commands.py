"""COMMAND_LONG / COMMAND_INT protocol: request parsing, parameter checks, COMMAND_ACKs and long actions.

Accepts target component 1 or 0 (MAVProxy sends 0), ACKs the requester at once on the link it came on;
long actions (a domain change) get IN_PROGRESS, repeated every 0.5 s, then the final result. Unknown
commands: UNSUPPORTED. NaN (where not "default"), inf or out-of-range parameters: DENIED plus a
STATUSTEXT naming the parameter. What each command does is in `command_handlers` (the handler table);
this module knows none of it.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Generic, TypeVar

from autopilot.gcs.dispatcher import addressed_to_us
from autopilot.vehicle_api import Outcome, Result, VehicleSnapshot
from mav_bridge import dialect
from mav_bridge.frames import xy_scale

log = logging.getLogger(__name__)

mavlink = dialect.load()
PROGRESS_RESEND_S = 0.5  # wall seconds: MAVSDK waits 3 s after each progress ACK
PENDING_TIMEOUT_S = 60.0  # vehicle seconds before a long action is reported FAILED
INT32_MAX = 2**31 - 1  # COMMAND_INT x/y: "not given"
REFUSED = (Result.DENIED, Result.TEMPORARILY_REJECTED, Result.FAILED, Result.UNSUPPORTED)  # with a STATUSTEXT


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


def request_from_message(msg, link: str) -> CommandRequest:
    """CommandRequest from a COMMAND_LONG or COMMAND_INT message."""
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    if msg.get_type() == "COMMAND_LONG":
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return CommandRequest(msg.command, tuple(float(v) for v in p), None, src, link)
    scale = xy_scale(msg.frame)
    x = math.nan if msg.x == INT32_MAX else msg.x / scale
    y = math.nan if msg.y == INT32_MAX else msg.y / scale
    p = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
    return CommandRequest(msg.command, tuple(float(v) for v in p), int(msg.frame), src, link)


@dataclass(frozen=True)
class ParamRule:
    """Parameter `index` (1..7) named `label`: finite within [lo, hi]; NaN allowed (= default) if `nan_ok`."""

    index: int
    label: str
    lo: float
    hi: float
    nan_ok: bool = True
    integer: bool = False


Handled = tuple[Outcome, list]  # the outcome, and the messages to send back on the request's link after the ACK
Ctx = TypeVar("Ctx")


@dataclass(frozen=True)
class CommandSpec(Generic[Ctx]):
    """One command: its name (for STATUSTEXTs), handler (context, request, snapshot) and parameter rules."""

    name: str
    handler: Callable[[Ctx, CommandRequest, VehicleSnapshot], Handled]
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


@dataclass
class _Pending:
    request: CommandRequest
    poll: Callable[[VehicleSnapshot], Outcome | None]
    started_vehicle_s: float
    last_progress_wall_s: float


class CommandService(Generic[Ctx]):
    """Receives commands, ACKs them and tracks the long ones until their final result.

    `handlers` maps MAV_CMD ids to their `CommandSpec`; each handler gets `ctx`. `send(link, msg)` sends on
    one link, `statustext(severity, text)` announces on all.
    """

    def __init__(self, sysid: int, handlers: Mapping[int, CommandSpec[Ctx]], ctx: Ctx,
                 send: Callable[[str, object], None], statustext: Callable[[int, str], None]) -> None:
        self.sysid = sysid
        self.handlers = handlers
        self.ctx = ctx
        self._send = send
        self._statustext = statustext
        self._pending: dict[tuple[int, tuple[int, int]], _Pending] = {}

    def handle(self, msg, link: str, snap: VehicleSnapshot, wall_s: float) -> None:
        """Process one COMMAND_LONG / COMMAND_INT received on `link`."""
        if not addressed_to_us(msg, self.sysid):
            log.debug("command %d for %d/%d ignored", msg.command, msg.target_system, msg.target_component)
            return
        req = request_from_message(msg, link)
        key = (req.command, req.source)
        if key in self._pending:  # a retransmission while the action runs
            self._ack(req, Result.IN_PROGRESS, self._progress(snap))
            return
        spec = self.handlers.get(req.command)
        if spec is None:
            log.info("command %d from %s: unsupported", req.command, req.source)
            self._ack(req, Result.UNSUPPORTED)
            return
        problem = check_params(spec, req)
        if problem:
            log.warning("command %s denied: %s", spec.name, problem)
            self._ack(req, Result.DENIED)
            self._statustext(mavlink.MAV_SEVERITY_WARNING, problem)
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
            name = self.handlers[pend.request.command].name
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
        if outcome.result in REFUSED and outcome.reason:
            reason = outcome.reason if name in outcome.reason else f"{name}: {outcome.reason}"
            self._statustext(mavlink.MAV_SEVERITY_WARNING, reason)

    @staticmethod
    def _progress(snap: VehicleSnapshot) -> int:
        """COMMAND_ACK.progress (0..100) of a running action: the domain transition's, the only long one."""
        if snap.transition is None:
            return 0
        return max(0, min(100, int(snap.transition.progress * 100)))

    def _ack(self, req: CommandRequest, result: Result, progress: int = 0) -> None:
        ack = mavlink.MAVLink_command_ack_message(req.command, int(result), progress, 0, *req.source)
        self._send(req.link, ack)

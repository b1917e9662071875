"""MAV_CMD_INJECT_FAILURE (PX4's failure injection, docs/faults.md §1): checked here, forwarded to the plant.

param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance (0 = every instance, drive units 1..6), as PX4; param4
(our extension) the thrust fraction a FAILURE_TYPE_WRONG motor keeps, NaN = the default
(`mav_bridge.hil.faults.degraded_fraction`). Refused with DENIED unless the parameter SYS_FAILURE_EN is 1 (PX4), with
UNSUPPORTED for what `fault_refusal` names; the command service announces either reason (STATUSTEXT). An accepted
injection becomes an AVVMS_FAULT_INJECT the HIL client sends to the plant before its next step answer (`forward`);
the plant applies it and the autopilot learns of it only from its sensors (docs/faults.md §2).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Protocol

from autopilot.gcs.commands import CommandRequest, Handled, ParamRule
from autopilot.params.store import ParamStore
from autopilot.vehicle_api import Outcome, Result, VehicleSnapshot
from mav_bridge.hil import FaultInjection
from mav_bridge.hil.faults import TYPE_NAMES, UNIT_NAMES, fault_refusal

log = logging.getLogger(__name__)

INJECT_FAILURE_RULES = (
    ParamRule(1, "failure unit", 0, 255, False, True), ParamRule(2, "failure type", 0, 255, False, True),
    ParamRule(3, "instance", 0, 255, False, True), ParamRule(4, "thrust fraction", 0.0, 0.999))
"""param1..3 integers (NaN denied), param4 a fraction or NaN (`commands.check_params` denies NaN / inf where not
allowed, with a STATUSTEXT naming the parameter)."""


class FailureService:
    """Checks MAV_CMD_INJECT_FAILURE and forwards accepted injections; `forward` None: no plant link (UNSUPPORTED)."""

    def __init__(self, params: ParamStore, forward: Callable[[FaultInjection], None] | None) -> None:
        self.params = params
        self.forward = forward

    def handle(self, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
        """The command's outcome (the ACK) and nothing to send after it."""
        if int(self.params.get("SYS_FAILURE_EN")) != 1:
            return Outcome.denied("failure injection disabled (SYS_FAILURE_EN = 0)"), []
        unit, failure_type, instance = int(req.p(1)), int(req.p(2)), int(req.p(3))
        refusal = fault_refusal(unit, failure_type, instance)
        if refusal is None and self.forward is None:
            refusal = "no plant link to inject into"
        if refusal is not None:
            return Outcome(Result.UNSUPPORTED, refusal), []  # announced after the ACK (`commands.REFUSED`)
        value = req.p(4)
        self.forward(FaultInjection(round(snap.time_s * 1e6), unit, failure_type, instance, value))
        log.info("failure injected: %s %s, instance %d (value %g) at t=%.3f s", UNIT_NAMES[unit],
                 TYPE_NAMES[failure_type], instance, value, snap.time_s)
        return Outcome.accepted(), []


class HasFailureService(Protocol):
    """A handler context with the failure service (`command_handlers.HandlerContext`)."""

    failure: FailureService | None


def inject_failure(ctx: HasFailureService, req: CommandRequest, snap: VehicleSnapshot) -> Handled:
    """The handler-table entry: `ctx.failure` (a `FailureService`, None without one: UNSUPPORTED)."""
    if ctx.failure is None:
        return Outcome(Result.UNSUPPORTED, "failure injection not available"), []
    return ctx.failure.handle(req, snap)

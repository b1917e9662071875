"""Commander: arming, domain and task state of the vehicle (PX4's commander + navigator roles, no maths).

It decides *what* the control stack does each step: nothing (disarmed), turn the bevels (a domain
transition, motors off; into SWIM the arrived units keep the vehicle under the SWIM law, holding where the
transition started), or track the active task's reference in the current domain. Times are vehicle
time (s) from the plant's sensor stamps, so every timeout holds at any speed factor.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.control.base import Reference
from autopilot.estimation.base import VehicleEstimate
from autopilot.guidance.tasks import HoldTask, Task, level_quaternion
from autopilot.modes.domain import DomainSituation, GuardResult, check_transition
from autopilot.modes.navigation import Domain
from autopilot.modes.transition import DomainTransition, TransitionSettings, TransitionState
from autopilot.stack import ControlStack, StackOutput
from autopilot.vehicle.angles import yaw_of
from autopilot.vehicle.description import VehicleDescription

log = logging.getLogger(__name__)


@dataclass
class CommanderStatus:
    """What the commander reports each step (for GCS streams, logs and scenarios)."""

    armed: bool
    domain: Domain
    task: str
    transition: DomainTransition | None
    last_transition_state: TransitionState


class Commander:
    """Holds the armed flag, the domain, the active task and a running transition.

    `swim_submerged_fraction()` gives the DOM_SWIM_SUBM parameter, read at each domain request.
    """

    def __init__(self, desc: VehicleDescription, stack: ControlStack, domain: Domain,
                 transition_settings: TransitionSettings | None = None, *,
                 swim_submerged_fraction: Callable[[], float]):
        self.desc = desc
        self.swim_submerged_fraction = swim_submerged_fraction
        self.stack = stack
        self.domain = domain
        self.armed = False
        self.task: Task | None = None
        self.transition: DomainTransition | None = None
        self.last_transition_state = TransitionState.IDLE
        self.transition_settings = transition_settings or TransitionSettings()
        self.q_stow = np.array(desc.arm.stow_rad)
        self._bevel_targets: dict[Domain, np.ndarray] = {}  # bevel angles (rad, read-only) per domain, built on use
        self._estimate: VehicleEstimate | None = None
        self._motors_off_s: float | None = None  # vehicle time of the last disarm (motors off since), None armed

    # --- actions -------------------------------------------------------------------------------------
    def arm(self) -> GuardResult:
        if self._estimate is None:
            return GuardResult(False, "no state estimate yet", temporary=True)
        if not self.armed:
            self.armed, self._motors_off_s = True, None
            self.stack.reset()
            if self.task is None:
                self.hold_here()
            log.info("armed in %s", self.domain.name)
        return GuardResult(True)

    def disarm(self) -> GuardResult:
        if self.armed or self._motors_off_s is None:
            self._motors_off_s = self._estimate.t if self._estimate is not None else None
        self.armed = False
        log.info("disarmed")
        return GuardResult(True)

    def hold_here(self) -> None:
        """Hold the current position and heading, level, arm at its current (SWIM) or stowed pose."""
        est = self._estimate
        if est is None:
            return
        q = est.state.q.copy()
        q[3:7] = level_quaternion(yaw_of(q[3:7]))
        if self.domain != Domain.SWIM:
            q[7:] = self.q_stow
        self.task = HoldTask(q)

    def start_task(self, task: Task) -> None:
        self.task = task
        log.info("task %s started", task.name)

    def situation(self) -> DomainSituation:
        """The domain guard's view of the last estimate (`landed` by the one rule)."""
        est = self._estimate
        return DomainSituation.of(self.domain, self.transition is not None, bool(est and est.in_contact),
                                  est.submerged_fraction if est else 0.0)

    def request_domain(self, target: Domain) -> GuardResult:
        """Start the physical transition to `target` when the domain guard allows it (with DOM_SWIM_SUBM)."""
        guard = check_transition(target, self.situation(), self.swim_submerged_fraction())
        if not guard.allowed or target == self.domain:
            if not guard.allowed:
                log.warning("domain change to %s refused: %s", target.name, guard.reason)
            return guard
        est = self._estimate
        drives = self.desc.drives
        self.transition = DomainTransition(self.domain, target, drives.bevel_for_domain(self.domain),
                                           drives.bevel_for_domain(target), est.t,
                                           self.transition_settings, motors_off_s=self._motors_off_s)
        if self.transition.controlled:  # hold here, level, under the target's law from a fresh state
            self.stack.reset()
            self.hold_here()
        log.info("domain transition %s -> %s started", self.domain.name, target.name)
        return guard

    def bevel_target(self, domain: Domain) -> np.ndarray:
        """The bevel angles (rad, read-only) of `domain` (`DrivesDescription.bevel_for_domain`), built once."""
        bevel = self._bevel_targets.get(domain)
        if bevel is None:
            bevel = self.desc.drives.bevel_for_domain(domain)
            bevel.flags.writeable = False
            self._bevel_targets[domain] = bevel
        return bevel

    # --- per step --------------------------------------------------------------------------------------
    def step(self, est: VehicleEstimate) -> tuple[StackOutput, Reference | None]:
        """Advance transitions and tasks, then run the control stack; returns the output and reference."""
        self._estimate = est
        t = est.t
        bevel_target = self.bevel_target(self.domain)
        if self.transition is not None:
            state = self.transition.update(t, est.bevel_rad)
            if state != TransitionState.IN_PROGRESS:
                self.last_transition_state = state
                controlled = self.transition.controlled
                if state == TransitionState.DONE:
                    self.domain = self.transition.target
                    log.info("domain transition done: now %s", self.domain.name)
                else:
                    log.warning("domain transition to %s failed (bevels did not arrive)", self.transition.target.name)
                self.transition = None
                if not (controlled and state == TransitionState.DONE):  # a controlled one flies on, no reset
                    self.stack.reset()
                    self.hold_here()
                bevel_target = self.bevel_target(self.domain)
        if self.task is None:
            self.hold_here()
        reference = self.task.reference(t)
        if self.task.done(t) and not isinstance(self.task, HoldTask):
            log.info("task %s done", self.task.name)
            self.task = HoldTask(reference.q.copy())
        if not self.armed:
            bevel = self.transition.bevel_command(t) if self.transition else bevel_target
            return StackOutput(np.zeros(6), bevel, np.zeros(6)), reference
        if self.transition is not None:
            return self._transition_step(est, reference), reference
        return self.stack.step(self.domain, est, reference, bevel_target), reference

    def _transition_step(self, est: VehicleEstimate, reference: Reference) -> StackOutput:
        """One step of a running transition: motors off, or (controlled) the target's law on the arrived units,
        the turning ones masked as the stack masks failed units."""
        tr = self.transition
        bevel = tr.bevel_command(est.t)
        turning = tr.turning(est.t, est.bevel_rad) if tr.controlled else None
        if turning is None or np.all(turning):
            return self.stack.idle(self.domain, est, reference, bevel)
        failed = self.stack.failed
        self.stack.failed = failed | turning
        try:
            return self.stack.step(tr.target, est, reference, bevel)
        finally:
            self.stack.failed = failed

    def status(self) -> CommanderStatus:
        return CommanderStatus(self.armed, self.domain, self.task.name if self.task else "none", self.transition,
                               self.last_transition_state)

"""Commander: arming, domain and task state of the vehicle (PX4's commander + navigator roles, no maths).

It decides *what* the control stack does each step: nothing (disarmed), turn the bevels (a domain
transition, motors off; into SWIM the vehicle is first held level under the SWIM law on the start bevels,
modes/transition.py), or track the active task's reference in the current domain. Times are vehicle time
(s) from the plant's sensor stamps, so every timeout holds at any speed factor.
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
from autopilot.modes.transition import DomainTransition, TransitionSettings, TransitionState, level_and_still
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
        self._last_bevel: np.ndarray | None = None  # the last bevel command (rad): where a transition starts from

    # --- actions -------------------------------------------------------------------------------------
    def arm(self) -> GuardResult:
        if self._estimate is None:
            return GuardResult(False, "no state estimate yet", temporary=True)
        if not self.armed:
            self.armed = True
            self.stack.reset()
            if self.task is None:
                self.hold_here()
            log.info("armed in %s", self.domain.name)
        return GuardResult(True)

    def disarm(self) -> GuardResult:
        self.armed = False
        log.info("disarmed")
        return GuardResult(True)

    def take_over_in_flight(self, est: VehicleEstimate) -> None:
        """In-air restart (docs/crash_safety.md §1): FLY, armed, holding at `est` (the first estimate), without the
        pre-arm checks (the vehicle flies already: refusing would drop it)."""
        self._estimate = est
        self.domain = Domain.FLY
        self.transition = None
        self.armed = True
        self.stack.reset()
        self.hold_here()
        log.warning("in-air restart: armed in FLY, holding")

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
        start = drives.bevel_for_domain(self.domain) if self._last_bevel is None else self._last_bevel.copy()
        self.transition = DomainTransition(self.domain, target, start, drives.bevel_for_domain(target), est.t,
                                           self.transition_settings)
        if self.transition.held:  # hold here, level, under the target's law from a fresh state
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
        out, reference = self._step(est)
        self._last_bevel = out.bevel_rad
        return out, reference

    def _step(self, est: VehicleEstimate) -> tuple[StackOutput, Reference | None]:
        self._estimate = est
        t = est.t
        bevel_target = self.bevel_target(self.domain)
        if self.transition is not None:
            if self.transition.held and (level_and_still(est, self.transition.settings)
                                         or t - self.transition.t_start_s >= self.transition.settings.hold_timeout_s):
                self.transition.release(t)
            state = self.transition.update(t, est.bevel_rad)
            if state != TransitionState.IN_PROGRESS:
                self.last_transition_state = state
                held_first = self.transition.holds_first
                if state == TransitionState.DONE:
                    self.domain = self.transition.target
                    log.info("domain transition done: now %s", self.domain.name)
                else:
                    log.warning("domain transition to %s failed (bevels did not arrive)", self.transition.target.name)
                self.transition = None
                if not (held_first and state == TransitionState.DONE):  # after a hold: the hold's task and law go on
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
        """One step of a running transition: held, the target's law on the start bevels; else motors off."""
        tr = self.transition
        if tr.held:
            return self.stack.step(tr.target, est, reference, tr.bevel_command(est.t), in_transition=True)
        return self.stack.idle(self.domain, est, reference, tr.bevel_command(est.t))

    def status(self) -> CommanderStatus:
        return CommanderStatus(self.armed, self.domain, self.task.name if self.task else "none", self.transition,
                               self.last_transition_state)

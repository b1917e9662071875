"""Leg sequences: a motion as steps, each starting its task when the previous one has ended.

A `Leg` builds its task from the estimate when it starts (so a leg starts from where the vehicle is
then) and ends by its own predicate or, by default, when its task is done or replaced by the commander
(finished tasks become a HoldTask there). `after` runs once when the whole sequence has ended.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from autopilot.estimation.base import VehicleEstimate

TaskBuilder = Callable[[VehicleEstimate], object]  # builds a leg's task (None: nothing to do)


@dataclass
class Leg:
    """One step of a motion: `start(est)` builds its task; `done(est)` ends it (default: the task's own end)."""

    start: TaskBuilder
    done: Callable[[VehicleEstimate], bool] | None = None
    task: object | None = None


class LegSequence:
    """The running sequence of one navigator; `advance` once per control step while armed."""

    def __init__(self) -> None:
        self._legs: list[Leg] = []
        self._leg: Leg | None = None
        self._after: Callable[[], None] | None = None

    def busy(self) -> bool:
        return self._leg is not None or bool(self._legs)

    def set(self, legs: list[Leg], after: Callable[[], None] | None) -> None:
        self._legs, self._leg, self._after = list(legs), None, after

    def clear(self) -> None:
        self.set([], None)

    def advance(self, est: VehicleEstimate, commander) -> None:
        """End the current leg if it is done, start the next ones (several in one step if they end at once)."""
        while True:
            if self._leg is not None:
                task = self._leg.task
                if self._leg.done is not None:
                    done = self._leg.done(est)
                else:
                    done = task is None or commander.task is not task or task.done(est.t)
                if not done:
                    return
                self._leg = None
            if not self._legs:
                if self._after is not None:
                    after, self._after = self._after, None
                    after()
                return
            self._leg = self._legs.pop(0)
            self._leg.task = self._leg.start(est)
            if self._leg.task is not None:
                commander.start_task(self._leg.task)

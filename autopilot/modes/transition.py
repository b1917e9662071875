"""The physical domain transition (docs/interfaces.md §3): motors off, six bevel servos turn, motors change role.

A small state machine in vehicle time. The motors stop for `settle_s`, then the bevels are commanded to the
target domain's angles; it completes when every measured bevel angle is within `tolerance_rad` of its
target, or fails after `timeout_s`. On the ground (to DRIVE or FLY) the units give no thrust throughout.
Into SWIM the transition is *controlled* (docs/paper.md §3.1): a unit whose bevel has arrived is a
thruster in the water, so the SWIM law flies with the arrived units while the others still turn
(`turning`); the floating vehicle is never left passive for the whole turn.
The guards (may the transition start?) live in `modes/domain.py`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from autopilot.modes.navigation import Domain
from autopilot.vehicle.angles import wrap_angle


class TransitionState(IntEnum):
    """The dialect's AVVMS_TRANSITION_STATE."""

    IDLE = 0
    IN_PROGRESS = 1
    DONE = 2
    FAILED = 3


@dataclass(frozen=True)
class TransitionSettings:
    settle_s: float = 0.3  # motors off before the bevels turn (s), counted from when they were switched off
    tolerance_rad: float = 0.02  # bevel angle error at which a unit counts as arrived
    timeout_s: float = 10.0


class DomainTransition:
    """One transition from `source` to `target`, driven by `update(t, measured_bevel)` each control step."""

    def __init__(self, source: Domain, target: Domain, start_bevel_rad: np.ndarray, target_bevel_rad: np.ndarray,
                 t_start_s: float, settings: TransitionSettings | None = None, motors_off_s: float | None = None):
        """`motors_off_s`: when the motors were switched off (s; default `t_start_s`: they stop now)."""
        self.source, self.target = source, target
        self.settings = settings or TransitionSettings()
        self.t_start_s = t_start_s
        off_s = t_start_s if motors_off_s is None else min(motors_off_s, t_start_s)
        self.t_settled_s = off_s + self.settings.settle_s  # motors settled, the bevels may turn
        self.start_bevel_rad = np.asarray(start_bevel_rad, dtype=float)
        self.target_bevel_rad = np.asarray(target_bevel_rad, dtype=float)
        self.state = TransitionState.IN_PROGRESS
        self.progress = 0.0
        self.controlled = target == Domain.SWIM  # the arrived units thrust with the SWIM law (docstring)

    def bevel_command(self, t_s: float) -> np.ndarray:
        """Bevel set-points: hold the start angles while the motors settle, then the target angles."""
        return self.start_bevel_rad if t_s < self.t_settled_s else self.target_bevel_rad

    def turning(self, t_s: float, measured_bevel_rad: np.ndarray) -> np.ndarray:
        """(6,) bool: units that give no thrust yet (all while the motors settle, then those whose measured bevel
        is not within `tolerance_rad` of its target)."""
        if t_s < self.t_settled_s:
            return np.ones(len(self.target_bevel_rad), dtype=bool)
        error = np.abs(wrap_angle(self.target_bevel_rad - np.asarray(measured_bevel_rad)))
        return error >= self.settings.tolerance_rad

    def update(self, t_s: float, measured_bevel_rad: np.ndarray) -> TransitionState:
        if self.state != TransitionState.IN_PROGRESS:
            return self.state
        error = np.abs(wrap_angle(self.target_bevel_rad - np.asarray(measured_bevel_rad)))
        total = np.abs(wrap_angle(self.target_bevel_rad - self.start_bevel_rad))
        travel = float(np.max(total)) if np.max(total) > 0 else 1.0
        self.progress = float(np.clip(1.0 - np.max(error) / travel, 0.0, 1.0))
        if t_s >= self.t_settled_s and np.all(error < self.settings.tolerance_rad):
            self.state, self.progress = TransitionState.DONE, 1.0
        elif t_s - self.t_start_s > self.settings.timeout_s:
            self.state = TransitionState.FAILED
        return self.state

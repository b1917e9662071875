"""The physical domain transition (docs/interfaces.md §3): motors off, six bevel servos turn, motors change role.

A small state machine in vehicle time. The motors stop for `settle_s`, then the bevels are commanded to the
target domain's angles; it completes when every measured bevel angle is within `tolerance_rad` of its
target, or fails after `timeout_s`. While the bevels turn the units give no thrust (the vehicle rests on
the ground or floats). FLY -> SWIM starts *held* (docs/paper.md §3.1): a unit in the water at its commanded
angle is a thruster whatever that angle, so the SWIM law flies on all six units at the FLY bevels until the
vehicle is level and still (`level_and_still`) or `hold_timeout_s` has passed (`release`, the commander's
call); then the motors stop and the bevels turn as above.
The guards (may the transition start?) live in `modes/domain.py`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from autopilot.estimation.base import VehicleEstimate
from autopilot.modes.navigation import Domain
from autopilot.vehicle.angles import euler_of, wrap_angle


class TransitionState(IntEnum):
    """The dialect's AVVMS_TRANSITION_STATE."""

    IDLE = 0
    IN_PROGRESS = 1
    DONE = 2
    FAILED = 3


@dataclass(frozen=True)
class TransitionSettings:
    settle_s: float = 0.3  # motors off before the bevels turn (s)
    tolerance_rad: float = 0.02  # bevel angle error at which a unit counts as arrived
    timeout_s: float = 10.0
    hold_timeout_s: float = 6.0  # longest hold on the start bevels (into SWIM)
    level_tolerance_rad: float = 0.035  # level: roll and pitch within 2 deg ...
    still_rate_rad_s: float = 0.1  # ... still: body rates and ...
    still_speed_m_s: float = 0.05  # ... speed below these


def level_and_still(est: VehicleEstimate, settings: TransitionSettings) -> bool:
    """Roll and pitch within `level_tolerance_rad`, body rates and speed below the `still_*` bounds."""
    roll, pitch, _ = euler_of(est.state.q[3:7])
    v = est.state.v
    return (max(abs(roll), abs(pitch)) < settings.level_tolerance_rad
            and float(np.max(np.abs(v[3:6]))) < settings.still_rate_rad_s
            and float(np.linalg.norm(v[:3])) < settings.still_speed_m_s)


class DomainTransition:
    """One transition from `source` to `target`, driven by `update(t, measured_bevel)` each control step."""

    def __init__(self, source: Domain, target: Domain, start_bevel_rad: np.ndarray, target_bevel_rad: np.ndarray,
                 t_start_s: float, settings: TransitionSettings | None = None):
        self.source, self.target = source, target
        self.settings = settings or TransitionSettings()
        self.t_start_s = t_start_s
        self.start_bevel_rad = np.asarray(start_bevel_rad, dtype=float)
        self.target_bevel_rad = np.asarray(target_bevel_rad, dtype=float)
        self.state = TransitionState.IN_PROGRESS
        self.progress = 0.0
        # the SWIM law holds the vehicle on the FLY bevels (full rank, docs/drives.md §1) first (module docstring)
        self.holds_first = source == Domain.FLY and target == Domain.SWIM
        self.held = self.holds_first
        self.t_release_s = None if self.held else t_start_s  # when the motors stop to turn the bevels

    def release(self, t_s: float) -> None:
        """End the hold: the motors settle, then the bevels turn."""
        if self.held:
            self.held, self.t_release_s = False, t_s

    def bevel_command(self, t_s: float) -> np.ndarray:
        """Bevel set-points: the start angles while held and while the motors settle, then the target angles."""
        if self.held or t_s - self.t_release_s < self.settings.settle_s:
            return self.start_bevel_rad
        return self.target_bevel_rad

    def abort(self) -> None:
        """Give the transition up (a failed bevel servo, docs/faults.md §3): FAILED at the next `update`, so the
        commander keeps the source domain and turns the bevels back to it."""
        self.state = TransitionState.FAILED

    def update(self, t_s: float, measured_bevel_rad: np.ndarray) -> TransitionState:
        if self.state != TransitionState.IN_PROGRESS:
            return self.state
        error = np.abs(wrap_angle(self.target_bevel_rad - np.asarray(measured_bevel_rad)))
        total = np.abs(wrap_angle(self.target_bevel_rad - self.start_bevel_rad))
        travel = float(np.max(total)) if np.max(total) > 0 else 1.0
        self.progress = float(np.clip(1.0 - np.max(error) / travel, 0.0, 1.0))
        if not self.held and t_s - self.t_release_s >= self.settings.settle_s \
                and np.all(error < self.settings.tolerance_rad):
            self.state, self.progress = TransitionState.DONE, 1.0
        elif t_s - self.t_start_s > self.settings.timeout_s:
            self.state = TransitionState.FAILED
        return self.state

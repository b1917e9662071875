"""Bevel servo: tracks its commanded angle the shortest way round at a limited slew rate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.vehicle.angles import wrap_angle


@dataclass(frozen=True)
class BevelServo:
    """Rate-limited angle servo (all six units at once); `rate_rad_s` (rad/s) is one for all units or one per unit
    (6,)."""

    rate_rad_s: float | np.ndarray

    def step(self, beta_rad: np.ndarray, beta_cmd_rad: np.ndarray, dt_s: float) -> np.ndarray:
        """Bevel angles after dt (rad, wrapped): move by at most rate * dt towards the command."""
        if np.count_nonzero(beta_rad != beta_cmd_rad) == 0:
            return beta_rad  # settled
        error = wrap_angle(beta_cmd_rad - beta_rad)
        max_step = np.asarray(self.rate_rad_s) * dt_s
        return wrap_angle(beta_rad + np.clip(error, -max_step, max_step))

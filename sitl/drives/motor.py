"""Motor speed: first-order lag towards the speed setpoint (docs/drives.md §3), within a speed limit."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class MotorLag:
    """tau dw/dt = w_cmd - w, discretised exactly for a setpoint held over the step; `time_constant_s` (s) is one
    for all units or one per unit (6,)."""

    time_constant_s: float | np.ndarray

    def step(self, speed: np.ndarray, speed_cmd: np.ndarray, speed_limit: np.ndarray, dt_s: float) -> np.ndarray:
        """Motor speeds (rad/s) after dt, clipped to +-speed_limit."""
        decay = np.exp(-dt_s / np.asarray(self.time_constant_s))
        low = -speed_limit
        target = np.minimum(np.maximum(speed_cmd, low), speed_limit)
        return np.minimum(np.maximum(target + (speed - target) * decay, low), speed_limit)


@dataclass(frozen=True)
class JointMotors:
    """Arm joint motors: torque limits, viscous friction and spring-damper end stops at the joint limits."""

    torque_limit_n_m: np.ndarray  # (6,)
    viscous_friction_n_m_s: np.ndarray  # (6,)
    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    limit_stiffness_n_m_rad: float
    limit_damping_n_m_s_rad: float
    friction_on: bool = True
    limits_on: bool = True
    _limits: list[tuple[float, float]] = field(init=False, repr=False, compare=False)  # (q_min, q_max) per joint
    _torque_limits: list[float] = field(init=False, repr=False, compare=False)  # torque_limit_n_m as Python floats

    def __post_init__(self) -> None:
        object.__setattr__(self, "_limits", list(zip(np.asarray(self.q_min_rad, dtype=float).tolist(),
                                                     np.asarray(self.q_max_rad, dtype=float).tolist())))
        object.__setattr__(self, "_torque_limits", np.asarray(self.torque_limit_n_m, dtype=float).tolist())

    def clamp(self, torque_cmd_n_m: Sequence[float] | np.ndarray) -> np.ndarray:
        """The torque the motors can apply (N m): each command clipped to +-its limit (np.clip's values, on Python
        floats: no numpy per-call cost for a list)."""
        return np.array([min(max(x, -limit), limit) for x, limit in zip(torque_cmd_n_m, self._torque_limits,
                                                                        strict=True)])

    def joint_torques(self, q: np.ndarray, qdot: np.ndarray, applied_n_m: np.ndarray) -> np.ndarray:
        """Net joint torques (N m): applied − F_v q̇ (docs/models.md (3.1)) − end-stop spring–damper beyond a limit."""
        tau = applied_n_m - self.viscous_friction_n_m_s * qdot if self.friction_on else applied_n_m.copy()
        if self.limits_on and any(not lo <= x <= hi for x, (lo, hi) in zip(q.tolist(), self._limits)):
            over = np.maximum(q - self.q_max_rad, 0.0) + np.minimum(q - self.q_min_rad, 0.0)
            tau -= np.where(over != 0.0, self.limit_stiffness_n_m_rad * over + self.limit_damping_n_m_s_rad * qdot, 0.0)
        return tau

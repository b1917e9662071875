"""Tasks: hold a pose, follow a vehicle trajectory. Each maps vehicle time (s) to a full `Reference`.

A task's own clock starts at `t0_s` (vehicle time when it was started), so trajectories are written in
task time from 0. Frames: world NED, body FRD; arm joints in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from autopilot.control.base import Reference
from autopilot.trajectory.orientation import PoseTrajectory


class Task(Protocol):
    name: str

    def reference(self, t_s: float) -> Reference: ...

    def done(self, t_s: float) -> bool: ...


def yaw_of(quat_xyzw: np.ndarray) -> float:
    """Heading (rad) of a body->NED quaternion (x, y, z, w)."""
    x, y, z, w = quat_xyzw
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def level_quaternion(yaw_rad: float) -> np.ndarray:
    """Quaternion (x, y, z, w) of roll = pitch = 0 and the given heading."""
    return np.array([0.0, 0.0, np.sin(yaw_rad / 2.0), np.cos(yaw_rad / 2.0)])


@dataclass
class HoldTask:
    """Hold a constant configuration q (13): position, attitude and arm joints."""

    q: np.ndarray
    name: str = "hold"

    def reference(self, t_s: float) -> Reference:
        return Reference.hold(self.q)

    def done(self, t_s: float) -> bool:
        return False


@dataclass
class VehicleTrajectoryTask:
    """Follow a vehicle pose trajectory (position spline + attitude) with the arm held at `q_arm`."""

    trajectory: PoseTrajectory
    q_arm: np.ndarray
    t0_s: float
    name: str = "trajectory"

    def reference(self, t_s: float) -> Reference:
        s = self.trajectory.sample(t_s - self.t0_s)
        rot = s.rotation
        quat = pin.Quaternion(rot).coeffs()  # x, y, z, w
        zeros = np.zeros(6)
        return Reference.from_world(s.position, s.velocity, s.acceleration, quat, rot.T @ s.angular_velocity,
                                    rot.T @ s.angular_acceleration, self.q_arm, zeros, zeros)

    def done(self, t_s: float) -> bool:
        return t_s - self.t0_s >= self.trajectory.position.end_s

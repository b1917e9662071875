"""Attitude trajectories (docs/trajectory.md) and the pose trajectory that feeds the IK.

Rotations are R = R_B^I (body -> world); angular velocity and acceleration are given in the world frame,
the convention of pinocchio's LOCAL_WORLD_ALIGNED twist that the IK tracks (docs/models.md (2.3)).
- `YawTrajectory`: yaw psi(t) on a clamped cubic spline, roll = pitch = 0 (R = R_z(psi); NED z down).
- `SlerpTrajectory`: piecewise SLERP between timed rotations; each segment is timed by the smooth step
  s = 3u^2 - 2u^3, so the angular velocity is zero at every waypoint and the axis is fixed per segment:
  R(t) = R_i exp(s theta_i [k_i]x),  omega = R_i k_i theta_i s',  omega_dot = R_i k_i theta_i s''.
- `PoseTrajectory`: position spline + attitude -> `PoseSample` with the 6-D twist V = [v; omega].
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from autopilot.trajectory.spline import SplineTrajectory


@dataclass(frozen=True)
class AttitudeSample:
    rotation: np.ndarray  # (3, 3) body -> world
    angular_velocity: np.ndarray  # rad/s, world frame
    angular_acceleration: np.ndarray  # rad/s^2, world frame

    def quaternion_wxyz(self) -> np.ndarray:
        """Unit quaternion (w, x, y, z) as on the MAVLink wire, w >= 0."""
        x, y, z, w = Rotation.from_matrix(self.rotation).as_quat()
        q = np.array([w, x, y, z])
        return q if w >= 0.0 else -q


def yaw_matrix(yaw_rad: float) -> np.ndarray:
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class YawTrajectory:
    """Heading on a clamped cubic spline (rad, about world z = down), level attitude."""

    def __init__(self, times_s: np.ndarray, yaw_rad: np.ndarray) -> None:
        self._spline = SplineTrajectory(times_s, np.unwrap(np.asarray(yaw_rad, dtype=float)))

    def sample(self, t_s: float) -> AttitudeSample:
        return AttitudeSample(*self.sample_arrays(t_s))

    def sample_arrays(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`sample` as a tuple (R, omega, omega_dot), without the `AttitudeSample`."""
        p, v, a = self._spline.sample_arrays(t_s)
        return yaw_matrix(float(p[0])), np.array([0.0, 0.0, v[0]]), np.array([0.0, 0.0, a[0]])


def smooth_step(u: float) -> tuple[float, float, float]:
    """s(u) = 3u^2 - 2u^3 and its first two derivatives with respect to u."""
    return 3 * u * u - 2 * u**3, 6 * u - 6 * u * u, 6 - 12 * u


class SlerpTrajectory:
    """Timed rotations (3x3 matrices, body -> world) joined by smooth-step SLERP segments."""

    def __init__(self, times_s: np.ndarray, rotations: np.ndarray) -> None:
        t = np.asarray(times_s, dtype=float)
        rots = np.asarray(rotations, dtype=float)
        if t.ndim != 1 or t.size < 2 or rots.shape != (t.size, 3, 3) or np.any(np.diff(t) <= 0.0):
            raise ValueError("need >= 2 rotations (n, 3, 3) with strictly increasing times")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(rots))):
            raise ValueError("waypoint times and rotations must be finite")
        self.times_s = t
        self._times: list[float] = t.tolist()
        self._rots = Rotation.from_matrix(rots).as_matrix()  # re-orthonormalised
        # rotation vector theta * k of each segment, in the segment's start frame (shortest arc), and in the world
        # frame; None for a segment without rotation (a held attitude: R = R_i, omega = omega_dot = 0)
        steps = [Rotation.from_matrix(a.T @ b).as_rotvec() for a, b in zip(self._rots, self._rots[1:])]
        self._steps = [(k, r @ k) if k.any() else None for r, k in zip(self._rots, steps)]

    def sample(self, t_s: float) -> AttitudeSample:
        return AttitudeSample(*self.sample_arrays(t_s))

    def sample_arrays(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`sample` as a tuple (R, omega, omega_dot), without the `AttitudeSample`."""
        if not math.isfinite(t_s):
            raise ValueError(f"time must be finite, got {t_s}")
        times = self._times
        if t_s <= times[0]:
            return self._rots[0].copy(), np.zeros(3), np.zeros(3)
        if t_s >= times[-1]:
            return self._rots[-1].copy(), np.zeros(3), np.zeros(3)
        i = bisect_right(times, t_s) - 1
        step = self._steps[i]
        if step is None:
            return self._rots[i].copy(), np.zeros(3), np.zeros(3)
        step_local, step_world = step  # theta k in the segment's start frame and in the world frame
        duration = times[i + 1] - times[i]
        s, ds, dds = smooth_step((t_s - times[i]) / duration)
        rotation = self._rots[i] @ pin.exp3(s * step_local)  # Rodrigues (scipy's Rotation: ~20x the cost)
        return rotation, step_world * ds / duration, step_world * dds / duration**2


@dataclass(frozen=True)
class PoseSample:
    position: np.ndarray  # m
    velocity: np.ndarray  # m/s
    acceleration: np.ndarray  # m/s^2
    rotation: np.ndarray  # body -> world
    angular_velocity: np.ndarray  # rad/s, world
    angular_acceleration: np.ndarray  # rad/s^2, world

    def twist(self) -> np.ndarray:
        """V = [v; omega] (6,), world-aligned (the IK input V_ed)."""
        return np.concatenate((self.velocity, self.angular_velocity))

    def twist_rate(self) -> np.ndarray:
        return np.concatenate((self.acceleration, self.angular_acceleration))


class PoseTrajectory:
    """Position spline and attitude trajectory sampled together."""

    def __init__(self, position: SplineTrajectory, attitude: YawTrajectory | SlerpTrajectory) -> None:
        self.position = position
        self.attitude = attitude

    def sample(self, t_s: float) -> PoseSample:
        return PoseSample(*self.position.sample_arrays(t_s), *self.attitude.sample_arrays(t_s))

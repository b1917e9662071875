"""Tasks the navigation plans build: point-to-point moves, turns, descents and moving set-points.

World NED, body FRD, configuration q (13) as in `autopilot.vehicle.rigid_body`; vehicle time in s.
A move is a clamped cubic between two poses (zero speed at both ends), timed so its peak speed
(1.5 x the mean for a clamped cubic through two points) stays at the requested speed.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control.base import Reference
from autopilot.guidance.tasks import VehicleTrajectoryTask, level_quaternion
from autopilot.modes.navigation import Domain
from autopilot.trajectory.orientation import PoseTrajectory, YawTrajectory
from autopilot.trajectory.spline import SplineTrajectory
from autopilot.vehicle.angles import wrap_angle, yaw_of
from autopilot.vehicle_api import Setpoint, StickInput

PEAK_OVER_MEAN = 1.5
MIN_MOVE_S = 1.0
TURN_RATE_RAD_S = 0.5
ZEROS6 = np.zeros(6)


def move_task(q_here: np.ndarray, target: np.ndarray, yaw_rad: float, speed_m_s: float, t0_s: float,
              name: str = "goto") -> VehicleTrajectoryTask:
    """Straight move from q_here's position to `target` (NED, m) at peak `speed_m_s`; NaN yaw keeps the heading."""
    p0 = q_here[:3].copy()
    target = np.where(np.isfinite(target), target, p0)
    yaw0 = yaw_of(q_here[3:7])
    yaw1 = yaw0 if not math.isfinite(yaw_rad) else yaw0 + wrap_angle(yaw_rad - yaw0)
    dist = float(np.linalg.norm(target - p0))
    duration = max(PEAK_OVER_MEAN * dist / max(speed_m_s, 1e-3), PEAK_OVER_MEAN * abs(yaw1 - yaw0) / TURN_RATE_RAD_S,
                   MIN_MOVE_S)
    times = np.array([0.0, duration])
    traj = PoseTrajectory(SplineTrajectory(times, np.vstack([p0, target])),
                          YawTrajectory(times, np.array([yaw0, yaw1])))
    return VehicleTrajectoryTask(traj, q_here[7:].copy(), t0_s, name)


def turn_task(q_here: np.ndarray, yaw_rad: float, t0_s: float) -> VehicleTrajectoryTask:
    """Turn in place to `yaw_rad` (skid-steer before driving a leg)."""
    return move_task(q_here, q_here[:3].copy(), yaw_rad, 1.0, t0_s, "turn")


class DescendTask:
    """Move straight down (up for negative speed) at `speed_m_s` from q0, without end: the caller stops it."""

    def __init__(self, q0: np.ndarray, speed_m_s: float, t0_s: float, name: str = "descend"):
        self.q0, self.speed, self.t0_s, self.name = q0.copy(), speed_m_s, t0_s, name

    def reference(self, t_s: float) -> Reference:
        p = self.q0[:3] + np.array([0.0, 0.0, self.speed * (t_s - self.t0_s)])
        return Reference.from_world(p, np.array([0.0, 0.0, self.speed]), np.zeros(3), self.q0[3:7], np.zeros(3),
                                    np.zeros(3), self.q0[7:], ZEROS6, ZEROS6)

    def done(self, t_s: float) -> bool:
        return False


class SetpointTask:
    """A set-point moved each step: toward an offboard position (rate-limited), by a velocity, or by sticks."""

    def __init__(self, q0: np.ndarray, speed_m_s: float):
        self.p = q0[:3].copy()
        self.yaw = yaw_of(q0[3:7])
        self.q_arm = q0[7:].copy()
        self.speed = speed_m_s
        self.target = np.full(3, np.nan)
        self.velocity = np.zeros(3)
        self.yaw_target = math.nan
        self.yaw_rate = 0.0
        self._v_ref = np.zeros(3)
        self.name = "setpoint"

    @classmethod
    def at(cls, q0: np.ndarray, speed_m_s: float) -> SetpointTask:
        return cls(q0, speed_m_s)

    def set_target(self, sp: Setpoint) -> None:
        """Offboard: position axes given move toward them; velocity axes (position NaN) integrate."""
        pos, vel = np.asarray(sp.position_ned_m, float), np.asarray(sp.velocity_ned_m_s, float)
        self.target = pos
        self.velocity = np.where(np.isfinite(pos), 0.0, np.nan_to_num(vel))
        self.yaw_target = sp.yaw_rad
        self.yaw_rate = 0.0 if not math.isfinite(sp.yaw_rate_rad_s) else sp.yaw_rate_rad_s

    def set_sticks(self, sticks: StickInput | None, est, domain: Domain) -> None:
        """POSCTL/MANUAL: sticks are velocities in the heading frame (zero when the sticks are stale)."""
        self.target = np.full(3, np.nan)
        self.yaw_target = math.nan
        if sticks is None or est.t - sticks.time_s > 0.5:
            self.velocity, self.yaw_rate = np.zeros(3), 0.0
            return
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        fwd, right = sticks.forward * 1.0, sticks.right * (0.0 if domain == Domain.DRIVE else 1.0)
        vz = 0.0 if domain == Domain.DRIVE else -(sticks.throttle - 0.5) * 2.0
        self.velocity = np.array([c * fwd - s * right, s * fwd + c * right, vz]) * self.speed
        self.yaw_rate = sticks.yaw * 0.8

    def advance(self, t_s: float, dt_s: float) -> None:
        step = self.velocity * dt_s
        has_target = np.isfinite(self.target)
        if has_target.any():
            err = np.where(has_target, self.target - self.p, 0.0)
            dist = float(np.linalg.norm(err))
            max_step = self.speed * dt_s
            step = step + (err if dist <= max_step else err * (max_step / dist))
        self.p = self.p + step
        self._v_ref = step / dt_s
        if math.isfinite(self.yaw_target):
            err = wrap_angle(self.yaw_target - self.yaw)
            self.yaw += float(np.clip(err, -TURN_RATE_RAD_S * dt_s, TURN_RATE_RAD_S * dt_s))
        else:
            self.yaw += self.yaw_rate * dt_s

    def reference(self, t_s: float) -> Reference:
        return Reference.from_world(self.p, self._v_ref, np.zeros(3), level_quaternion(self.yaw), np.zeros(3),
                                    np.zeros(3), self.q_arm, ZEROS6, ZEROS6)

    def done(self, t_s: float) -> bool:
        return False

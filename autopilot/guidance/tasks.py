"""Tasks: hold a pose, follow a vehicle, joint or end-effector trajectory; each maps time to a `Reference`.

A task's own clock starts at `t0_s` (vehicle time when it was started), so trajectories are written in
task time from 0. Frames: world NED, body FRD; arm joints in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from autopilot.control.base import Reference
from autopilot.ik.solver import IkSolver
from autopilot.trajectory.orientation import PoseSample, PoseTrajectory, SlerpTrajectory
from autopilot.trajectory.spline import SplineTrajectory
from autopilot.vehicle.rigid_body import end_effector_pose

HOVER_BLEND_S = 1.0  # s: the vehicle's share of the end-effector motion ramps over this long, centred on a window edge


def quintic_step(u: float) -> float:
    """S(u) = 10u^3 - 15u^4 + 6u^5 on [0, 1], 0 before and 1 after: S' = S'' = 0 at both ends (docs/trajectory.md
    (4.1))."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return u * u * u * (10.0 + u * (6.0 * u - 15.0))


def vehicle_share(tau_s: float, hover_windows_s: tuple[tuple[float, float], ...], blend_s: float) -> float:
    """The vehicle's share sigma in [0, 1] of the end-effector motion at task time `tau_s` (s; docs/trajectory.md
    (4.2)): 0 in each hover window [a, b] but the half blend time T/2 at its edges, 1 away from them, and a quintic
    step over T = `blend_s` (s) centred on each edge, so sigma is C2 in time; a window opening at the task's start
    (a <= 0) has no entry ramp. Windows are at least T long (`EndEffectorTask` checks)."""
    share = 1.0
    for a, b in hover_windows_s:
        if tau_s >= 0.5 * (a + b):
            share *= quintic_step((tau_s - b) / blend_s + 0.5)
        elif a > 0.0:
            share *= quintic_step((a - tau_s) / blend_s + 0.5)
        else:
            return 0.0
    return share


class Task(Protocol):
    name: str

    def reference(self, t_s: float) -> Reference: ...

    def done(self, t_s: float) -> bool: ...


def end_effector_start(model: pin.Model, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (m, world NED) and rotation (EE frame -> NED) of the end effector at configuration q0."""
    ee0 = end_effector_pose(model, model.createData(), q0)
    return ee0[:3], pin.Quaternion(ee0[6], *ee0[3:6]).toRotationMatrix()


def end_effector_path(times_s: np.ndarray, points_ned_m: np.ndarray, start_rotation: np.ndarray,
                      end_rotation: np.ndarray | None = None) -> PoseTrajectory:
    """End-effector path: a clamped cubic spline through `points_ned_m` at `times_s` (task time, s) and a SLERP
    from `start_rotation` to `end_rotation` (held when None) over the same span (docs/trajectory.md)."""
    times = np.asarray(times_s, dtype=float)
    end = start_rotation if end_rotation is None else end_rotation
    return PoseTrajectory(SplineTrajectory(times, np.asarray(points_ned_m, dtype=float)),
                          SlerpTrajectory(times[[0, -1]], np.stack([start_rotation, end])))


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


@dataclass
class JointTrajectoryTask:
    """Move the arm along a joint spline (6 columns) while the vehicle holds the pose `q_vehicle` (7)."""

    trajectory: SplineTrajectory
    q_vehicle: np.ndarray
    t0_s: float
    name: str = "arm"

    def reference(self, t_s: float) -> Reference:
        s = self.trajectory.sample(t_s - self.t0_s)
        return Reference(np.concatenate((self.q_vehicle, s.position)), np.concatenate((np.zeros(6), s.velocity)),
                         np.concatenate((np.zeros(6), s.acceleration)))

    def done(self, t_s: float) -> bool:
        return t_s - self.t0_s >= self.trajectory.end_s


class EndEffectorTask:
    """Drive the end effector along a pose trajectory (world NED) through the two-stage IK (docs/control.md §1,
    docs/ik.md).

    `reference(t)` advances the IK by one control period, so it must be called once per step (the
    commander does). In the `hover_windows_s` (task time) the vehicle is held and only the arm moves; the
    vehicle's share of the motion ramps from and to them over `blend_s` (s) centred on each edge (`vehicle_share`).
    """

    def __init__(self, trajectory: PoseTrajectory, solver: IkSolver, t0_s: float, dt_s: float,
                 hover_windows_s: tuple[tuple[float, float], ...] = (), name: str = "end_effector",
                 blend_s: float = HOVER_BLEND_S):
        self.trajectory = trajectory
        self.solver = solver
        self.t0_s = t0_s
        self.dt_s = dt_s
        self.hover_windows_s = hover_windows_s
        self.name = name
        self.blend_s = blend_s
        for a, b in hover_windows_s:
            if b - a < blend_s:
                raise ValueError(f"hover window {(a, b)} s is shorter than the blend time {blend_s} s")
        self._last: Reference | None = None
        self._last_t: float | None = None

    def target(self, t_s: float) -> PoseSample:
        return self.trajectory.sample(t_s - self.t0_s)

    def reference(self, t_s: float) -> Reference:
        if self._last is not None and t_s == self._last_t:
            return self._last
        tau = t_s - self.t0_s
        out = self.solver.step(self.trajectory.sample(tau), self.trajectory.sample(tau + self.dt_s),
                               vehicle_free=vehicle_share(tau, self.hover_windows_s, self.blend_s))
        self._last, self._last_t = Reference(out.xi_d, out.zeta_d, out.zeta_dot_d), t_s
        return self._last

    def done(self, t_s: float) -> bool:
        return t_s - self.t0_s >= self.trajectory.position.end_s

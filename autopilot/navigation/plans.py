"""Pure plan builders: take-off, land, return, go-to, hold and end-effector legs from a `PlanContext`.

A plan is a list of `Leg`s (autopilot/guidance/legs.py); each leg builds its task from the estimate when it
starts, so it starts from where the vehicle is then. The builders read only the context they are given (the
domain, home, speed, parameter values, the IK model, the control period), never the navigator, so the
navigator and the mission executor build the same plans. World NED (m), body FRD, vehicle time (s).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from autopilot.estimation.base import VehicleEstimate
from autopilot.guidance.legs import Leg
from autopilot.guidance.motion import DescendTask, move_task, turn_task
from autopilot.guidance.tasks import (
    EndEffectorTask,
    HoldTask,
    JointTrajectoryTask,
    end_effector_path,
    end_effector_start,
    level_quaternion,
)
from autopilot.ik.solver import IkSolver
from autopilot.ik.wpi import IkModel
from autopilot.modes.navigation import Domain
from autopilot.trajectory.spline import SplineTrajectory
from autopilot.vehicle.angles import wrap_angle, yaw_of

CLIMB_SPEED_M_S = 0.8
LAND_SPEED_M_S = 0.5
SURFACE_SPEED_M_S = 0.3
SURFACED_FRACTION = 0.95  # RTL while swimming: ascend until the hull is this little submerged
LANDED_WATER_MARGIN = 0.1  # a landing on water ends this much above DOM_SWIM_SUBM (submerged fraction)
TURN_FIRST_RAD = 0.35  # DRIVE: turn in place first when the heading error is larger
ARM_DEPLOY_S = 5.0
EE_SPEED_M_S = 0.1
MIN_EE_MOVE_S = 3.0
# A working arm pose under the hull (the paper scenario's, 0.43 rad from every limit); EE moves start here.
Q_WORK = (0.0, 1.5, -0.25, 0.0, -1.2, 0.0)
POSTURE_GAIN = 0.5


@dataclass(frozen=True)
class PlanContext:
    """What a plan needs to know, as values taken when it is built.

    domain: the domain the legs run in; home_ned_m: home in the local NED frame (m); speed_m_s: horizontal
    speed of go-to moves; q_stow_rad: the arm's stowed joints (held outside SWIM); swim_submerged_fraction:
    DOM_SWIM_SUBM; rtl_return_alt_m: RTL_RETURN_ALT above home (m); dt_s: the control period.
    """

    domain: Domain
    home_ned_m: tuple[float, float, float]
    speed_m_s: float
    q_stow_rad: tuple[float, ...]
    swim_submerged_fraction: float
    rtl_return_alt_m: float
    dt_s: float


def q_here(ctx: PlanContext, est: VehicleEstimate) -> np.ndarray:
    """The current configuration (13), level at the current heading; the arm stowed outside SWIM."""
    q = est.state.q.copy()
    q[3:7] = level_quaternion(yaw_of(q[3:7]))
    if ctx.domain != Domain.SWIM:
        q[7:] = ctx.q_stow_rad
    return q


def hold_leg(ctx: PlanContext) -> Leg:
    """Hold where the vehicle is (level, arm as `q_here`); ends at once, the hold task stays."""
    return Leg(lambda est: HoldTask(q_here(ctx, est)), lambda est: True)


def goto_leg(ctx: PlanContext, target_ned_m: np.ndarray, yaw_rad: float = math.nan) -> Leg:
    """Straight move to `target_ned_m` (NaN axes keep the current value) at the context's speed."""
    return Leg(lambda est: move_task(q_here(ctx, est), target_ned_m, yaw_rad, ctx.speed_m_s, est.t))


def climb_leg(ctx: PlanContext, z_ned_m: float) -> Leg:
    """Climb (or descend) straight to the NED height `z_ned_m` at CLIMB_SPEED_M_S."""
    def start(est: VehicleEstimate):
        p = est.position_ned
        return move_task(q_here(ctx, est), np.array([p[0], p[1], z_ned_m]), math.nan, CLIMB_SPEED_M_S, est.t, "climb")
    return Leg(start)


def land_leg(ctx: PlanContext) -> Leg:
    """Descend at LAND_SPEED_M_S until ground contact or the hull is in the water (DOM_SWIM_SUBM + margin)."""
    water = min(1.0, ctx.swim_submerged_fraction + LANDED_WATER_MARGIN)
    return Leg(lambda est: DescendTask(q_here(ctx, est), LAND_SPEED_M_S, est.t, "land"),
               lambda est: est.in_contact or est.submerged_fraction >= water)


def goto_legs(ctx: PlanContext, target_ned_m: np.ndarray, yaw_rad: float = math.nan) -> list[Leg]:
    """Legs to `target_ned_m` (NED; z ignored in DRIVE): DRIVE turns toward it first when needed."""
    if ctx.domain != Domain.DRIVE:
        return [goto_leg(ctx, target_ned_m, yaw_rad)]

    def heading(est: VehicleEstimate) -> float:
        d = target_ned_m[:2] - est.position_ned[:2]
        return float(math.atan2(d[1], d[0])) if np.hypot(*d) > 0.3 else yaw_of(est.state.q[3:7])

    def turn(est: VehicleEstimate):
        err = wrap_angle(heading(est) - yaw_of(est.state.q[3:7]))
        return turn_task(q_here(ctx, est), heading(est), est.t) if abs(err) > TURN_FIRST_RAD else None

    def drive(est: VehicleEstimate):
        return move_task(q_here(ctx, est), np.r_[target_ned_m[:2], est.position_ned[2]], heading(est),
                         ctx.speed_m_s, est.t)
    return [Leg(turn), Leg(drive)]


def takeoff_legs(ctx: PlanContext, altitude_m: float) -> list[Leg]:
    """Climb straight up to `altitude_m` above home."""
    return [climb_leg(ctx, ctx.home_ned_m[2] - altitude_m)]


def land_legs(ctx: PlanContext, position_ned_m: np.ndarray, target_ned_m: np.ndarray | None = None) -> list[Leg]:
    """Land here, or fly at the current height over `target_ned_m` (horizontal) first, then land."""
    over = [] if target_ned_m is None else [goto_leg(ctx, np.r_[target_ned_m[:2], position_ned_m[2]])]
    return over + [land_leg(ctx)]


def rtl_legs(ctx: PlanContext, position_ned_m: np.ndarray) -> list[Leg]:
    """Per domain: FLY climbs to RTL_RETURN_ALT, flies home and lands; DRIVE drives home; SWIM surfaces first."""
    home = np.asarray(ctx.home_ned_m, dtype=float)
    if ctx.domain == Domain.FLY:
        z = min(position_ned_m[2], home[2] - ctx.rtl_return_alt_m)
        return [climb_leg(ctx, z), goto_leg(ctx, np.r_[home[:2], z]), land_leg(ctx)]
    if ctx.domain == Domain.DRIVE:
        return goto_legs(ctx, home)
    surface = Leg(lambda est: DescendTask(q_here(ctx, est), -SURFACE_SPEED_M_S, est.t, "surface"),
                  lambda est: est.submerged_fraction <= SURFACED_FRACTION)
    home_here = Leg(lambda est: move_task(q_here(ctx, est), np.r_[home[:2], est.position_ned[2]], math.nan,
                                          ctx.speed_m_s, est.t))
    return [surface, home_here]


def ee_pose_legs(ctx: PlanContext, ik: IkModel, tracked_q: Callable[[float], np.ndarray | None],
                 position_ned_m: np.ndarray, rpy_rad: np.ndarray, duration_s: float) -> list[Leg]:
    """Legs of MAV_CMD_AVVMS_EE_POSE (SWIM): unfold the arm to Q_WORK if it is not there, then move the EE.

    The EE path is a straight line + SLERP from the EE pose of the configuration the commander tracks when the
    move starts (`tracked_q(t)`, None without a task: the estimate), through the two-stage IK (docs/control.md §1,
    docs/ik.md) with the vehicle free to move (so a target out of the arm's reach moves the vehicle). `duration_s` <= 0:
    timed by EE_SPEED_M_S.
    """
    position_ned_m = np.asarray(position_ned_m, float)
    rpy_rad = np.asarray(rpy_rad, float)
    q_work = np.array(Q_WORK)

    def deploy(est: VehicleEstimate):
        q = est.state.q
        if np.max(np.abs(q[7:] - q_work)) < 0.1:
            return None
        joints = SplineTrajectory(np.array([0.0, ARM_DEPLOY_S]), np.vstack([q[7:], q_work]))
        return JointTrajectoryTask(joints, np.r_[q[:3], level_quaternion(yaw_of(q[3:7]))], est.t, "deploy")

    def move(est: VehicleEstimate):
        q0 = tracked_q(est.t)
        q0 = est.state.q.copy() if q0 is None else q0.copy()
        p0, rot0 = end_effector_start(ik.model, q0)
        dist = float(np.linalg.norm(position_ned_m - p0))
        duration = duration_s if duration_s > 0 else max(dist / EE_SPEED_M_S, MIN_EE_MOVE_S)
        traj = end_effector_path(np.array([0.0, duration]), np.vstack([p0, position_ned_m]), rot0,
                                 pin.rpy.rpyToMatrix(*rpy_rad))
        return EndEffectorTask(traj, IkSolver(ik, q0, "wpi+exact"), est.t, ctx.dt_s, name="ee_pose")
    return [Leg(deploy), Leg(move)]

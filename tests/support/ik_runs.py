"""IK test helpers shared by the unit and simulation kinds: the IK model of the shipped vehicle at the default control
period, end-effector poses, the paper's water-phase path and a solver run along a path."""

import numpy as np
import pinocchio as pin

from autopilot.ik.wpi import build_ik_model
from autopilot.trajectory.orientation import PoseTrajectory, SlerpTrajectory
from autopilot.trajectory.spline import SplineTrajectory
from autopilot.vehicle.loader import load_description
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S

DESC = load_description()
IK = build_ik_model(DESC, DEFAULT_CONTROL_PERIOD_S)


def ee_pose(q):
    data = IK.model.createData()
    pin.framesForwardKinematics(IK.model, data, q)
    return data.oMf[IK.ee_frame].copy()


def water_trajectory(q0):
    """The paper's water phase: end effector +[2.5, -0.5, -0.2] m in 30 s, orientation held."""
    t0 = ee_pose(q0)
    return PoseTrajectory(SplineTrajectory([0.0, 30.0], [t0.translation, t0.translation + [2.5, -0.5, -0.2]]),
                          SlerpTrajectory([0.0, 30.0], [t0.rotation, t0.rotation]))


def run(solver, traj, duration_s, vehicle_free=True):
    dt = IK.dt_s
    outs = []
    for k in range(int(round(duration_s / dt))):
        outs.append(solver.step(traj.sample(k * dt), traj.sample((k + 1) * dt), vehicle_free=vehicle_free))
    return outs


def ee_position_errors(outs, traj):
    return np.array([np.linalg.norm(ee_pose(o.xi_d).translation - traj.sample(k * IK.dt_s).position)
                     for k, o in enumerate(outs)])

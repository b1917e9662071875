"""The IK across a hover-window edge (docs/ik.md (2.3), docs/trajectory.md (4.2)): the blended handover keeps the
velocity reference continuous where the one-step switch stepped it, for the WPI and the QP, with the exact stage
solving every step."""

import numpy as np
import pytest

from autopilot.guidance.tasks import HOVER_BLEND_S, EndEffectorTask
from autopilot.ik.solver import IkSolver
from autopilot.ik.wpi import build_ik_model
from autopilot.scenarios.paper import PaperPlan, water_trajectory
from autopilot.vehicle.rigid_body import neutral_configuration
from tests.support.ik_runs import DESC, IK, ee_pose

PLAN = PaperPlan()
WATER_IK = build_ik_model(DESC, IK.dt_s, posture_rad=np.array(PLAN.q_work), posture_gain=PLAN.posture_gain)
Q0 = neutral_configuration(WATER_IK.model, np.array([0.0, 0.0, 1.2]), np.array(PLAN.q_work))
EDGE_S = PLAN.hover_windows_s[0][1]  # the first window's end (5 s)
SWITCH_S = 1e-9  # a blend this short is the one-step switch


def water_references(method: str, blend_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Task time, zeta_d, zeta_dot_d and the end effector's distance to its target (m) per step of the paper's water
    phase, through `EndEffectorTask`, up to 1 s past the first window's end."""
    dt = WATER_IK.dt_s
    traj = water_trajectory(PLAN, WATER_IK.model, Q0)
    task = EndEffectorTask(traj, IkSolver(WATER_IK, Q0, method), 0.0, dt, PLAN.hover_windows_s, blend_s=blend_s)
    tau = np.arange(int(round((EDGE_S + 1.0) / dt))) * dt
    refs = [task.reference(t) for t in tau]
    miss = [np.linalg.norm(ee_pose(r.q).translation - traj.sample(t).position) for r, t in zip(refs, tau)]
    return tau, np.array([r.v for r in refs]), np.array([r.a for r in refs]), np.array(miss)


@pytest.mark.parametrize(("method", "zeta_dot_max"), [("wpi+exact", 1.2), ("qp+exact", 0.8)])
def test_blended_handover_keeps_the_velocity_reference_continuous(method, zeta_dot_max):
    """Measured largest |zeta_dot_d| (m/s^2, rad/s^2) over 0-6 s: blended wpi+exact 0.98, qp+exact 0.67; switched
    39.4 and 28.2 (the velocity reference stepped by 0.31 and 0.23 in one step at 5 s)."""
    tau, zeta, zeta_dot, miss = water_references(method, HOVER_BLEND_S)
    assert np.abs(zeta_dot).max() < zeta_dot_max
    assert miss.max() < 1e-11  # the exact stage put the end effector on its target in every step
    assert np.all(zeta[tau <= EDGE_S - HOVER_BLEND_S / 2, :6] == 0.0)  # the vehicle held in the window
    assert np.all(zeta[tau >= EDGE_S + HOVER_BLEND_S / 2, :3].any(axis=1))  # and moving after it
    _, _, zeta_dot_switched, _ = water_references(method, SWITCH_S)
    assert np.abs(zeta_dot_switched).max() > 25.0

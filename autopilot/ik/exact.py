"""IK stage 2: the paper's "quadratic calculation optimization" (docs/ik.md §4, fixed joint angle method).

The vehicle pose from stage 1 is frozen; the arm is then a non-redundant 6R chain for the 6-D task and
is solved exactly by Newton's method on the SE(3) error, started from the stage-1 joints (so it lands
on the branch nearest to them):

    q <- q + (Jlog6(T_err^-1) J_arm^LOCAL)^-1 log6(T_err),   T_err = T_e(q)^-1 T_ed,   until |log6| < tol
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from autopilot.ik._kernels import newton_arm_step
from autopilot.ik.wpi import N_ARM, N_VEHICLE, IkData, IkModel

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ExactResult:
    q: np.ndarray  # (13) configuration: stage-1 vehicle pose, exact arm joints
    iterations: int
    error_norm: float  # |log6| at the end
    converged: bool
    within_limits: bool


def ee_error(ik: IkModel, ikd: IkData, q: np.ndarray, target: pin.SE3) -> tuple[pin.SE3, np.ndarray]:
    """(T_e^-1 T_ed, log6 of it) at q; runs the forward kinematics."""
    pin.forwardKinematics(ik.model, ikd.data, q)
    # the placement as updateFramePlacement returns it: indexing data.oMf costs ~3 µs more
    err = pin.updateFramePlacement(ik.model, ikd.data, ik.ee_frame).actInv(target)
    return err, pin.log6(err).vector


def solve_arm_exact(ik: IkModel, ikd: IkData, q_stage1: np.ndarray, target: pin.SE3, *, tol: float = 1e-12,
                    max_iter: int = 20, max_step_rad: float = 0.5) -> ExactResult:
    """Exact arm joints for the frozen vehicle pose of `q_stage1` so that the end effector is at `target`."""
    q = np.array(q_stage1, dtype=float)
    model, data, frame = ik.model, ikd.data, ik.ee_frame
    err, e = ee_error(ik, ikd, q, target)
    norm = math.sqrt(e.dot(e))
    dq = np.empty(N_ARM)
    it = 0
    while norm >= tol and it < max_iter:
        jac = pin.computeFrameJacobian(model, data, q, frame, pin.ReferenceFrame.LOCAL)
        jlog = pin.Jlog6(err.inverse())
        if not newton_arm_step(jlog, jac, e, max_step_rad, q, dq, False):
            dq[:] = np.linalg.lstsq(jlog @ jac[:, N_VEHICLE:], e, rcond=1e-9)[0]
            newton_arm_step(jlog, jac, e, max_step_rad, q, dq, True)
        err, e = ee_error(ik, ikd, q, target)
        norm = math.sqrt(e.dot(e))
        it += 1
    lower, upper = ik.limit_lists
    within = all(lo <= x <= hi for x, lo, hi in zip(q[7:].tolist(), lower, upper))
    converged = norm < tol
    if not converged:
        log.warning("exact IK stage did not converge: |log6| = %.3e after %d iterations", norm, it)
    return ExactResult(q, it, norm, converged, within)

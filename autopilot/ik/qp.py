"""IK QP variant on OSQP: velocity-level IK with joint position and velocity limits as constraints.

    min_zeta  1/2 |J zeta - V|^2 + 1/2 mu zeta' W zeta
    s.t.      max(-qdot_max, (q_min - q)/dt) <= qdot <= min(qdot_max, (q_max - q)/dt)
              vehicle rows free (or 0..0 when the vehicle is locked)

J and V as in wpi.py (LOCAL_WORLD_ALIGNED, docs/models.md (2.3)); W = diag(W_v, 1) keeps the redundancy
resolution of stage 1 (heavy roll/pitch). When a limit binds the task falls behind, so V carries the
pose feedback K e (CLIK, default 10 1/s) to catch up afterwards. P = J'J + mu W is dense: its upper
triangle is stored with the full pattern so `update(Px=...)` works for any J (docs/allocation.md §5 pitfall);
OSQP is warm-started.
"""

from __future__ import annotations

import logging

import numpy as np
import osqp
import pinocchio as pin
import scipy.sparse as sp

from autopilot.ik.wpi import N_ARM, N_VEHICLE, IkData, IkModel, ee_pose_error

log = logging.getLogger(__name__)

NV = N_VEHICLE + N_ARM
LIMIT_MARGIN_RAD = 1e-4
UNBOUNDED = 1e30  # OSQP_INFTY: no bound


class QpIk:
    """One OSQP problem per IK user (holds solver state; pair it with one IkData)."""

    def __init__(self, ik: IkModel, *, regularisation: float = 1e-4, eps: float = 1e-8,
                 clik_gain: float = 10.0) -> None:
        self.ik = ik
        self.mu = regularisation
        self.clik_gain = clik_gain
        self._w = np.r_[ik.vehicle_weights, np.ones(N_ARM)]
        upper = np.triu(np.ones((NV, NV)))
        rows, cols = np.nonzero(upper)
        p = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=(NV, NV))
        self._p_rows = p.indices.copy()
        self._p_cols = np.repeat(np.arange(NV), np.diff(p.indptr))
        big = 1e3
        self._solver = osqp.OSQP()
        self._solver.setup(p, np.zeros(NV), sp.eye(NV, format="csc"), -big * np.ones(NV), big * np.ones(NV),
                           verbose=False, warm_starting=True, polishing=False, eps_abs=eps, eps_rel=eps,
                           max_iter=4000)

    def bounds(self, q_arm: np.ndarray, vehicle_free: bool) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) rate bounds on zeta: joint position limits reached in one period, rate limits."""
        ik = self.ik
        lo_pos = (ik.q_min + LIMIT_MARGIN_RAD - q_arm) / ik.dt_s
        hi_pos = (ik.q_max - LIMIT_MARGIN_RAD - q_arm) / ik.dt_s
        lo_arm = np.minimum(np.maximum(-ik.qdot_max, lo_pos), 0.0)
        hi_arm = np.maximum(np.minimum(ik.qdot_max, hi_pos), 0.0)
        vehicle = np.full(N_VEHICLE, UNBOUNDED if vehicle_free else 0.0)
        return np.concatenate((-vehicle, lo_arm)), np.concatenate((vehicle, hi_arm))

    def velocity(self, ikd: IkData, q: np.ndarray, twist: np.ndarray, *, vehicle_free: bool = True,
                 target: pin.SE3 | None = None) -> np.ndarray:
        """zeta_d (12) respecting the joint limits; falls back to zero motion if OSQP fails."""
        ik = self.ik
        jac = pin.computeFrameJacobian(ik.model, ikd.data, q, ik.ee_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        v = np.asarray(twist, dtype=float)
        if target is not None and self.clik_gain > 0.0:
            v = v + self.clik_gain * ee_pose_error(ik, ikd, target)
        hess = jac.T @ jac + self.mu * np.diag(self._w)
        lo, hi = self.bounds(q[7:], vehicle_free)
        self._solver.update(Px=hess[self._p_rows, self._p_cols], q=-jac.T @ v, l=lo, u=hi)
        res = self._solver.solve(raise_error=False)
        if res.info.status_val not in (1, 2) or res.x is None or not np.isfinite(res.x).all():
            log.warning("OSQP IK failed (%s); holding the configuration", res.info.status)
            return np.zeros(NV)
        return np.clip(res.x, lo, hi)

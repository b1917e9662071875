"""IK pipeline (docs/control.md §1, docs/ik.md): stage 1 (WPI or QP) then optionally stage 2 (exact arm), per control
step.

Methods: "wpi+exact" (the paper's scheme, default), "wpi" (stage 1 alone, drifts), "qp+exact",
"qp" (joint position and velocity limits as constraints). Each step advances xi_d from t_k to t_k+1:
stage 1 integrates zeta(V_ed(t_k)) from xi_d(t_k); stage 2 puts the end effector exactly on the target
pose at t_k+1 with the vehicle pose of stage 1 frozen. The outputs are differenced consistently:
zeta_d(t_k) = difference(xi_d(t_k), xi_d(t_k+1)) / dt (integrating it reproduces xi_d exactly) and
zeta_dot_d(t_k) = (zeta_d(t_k) - zeta_d(t_k-1)) / dt (zero before the first step: start at rest).
Between a locked and a free vehicle, stage 1 blends the two solutions by the vehicle's share (docs/ik.md (2.3)).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from autopilot.ik.exact import solve_arm_exact
from autopilot.ik.qp import QpIk
from autopilot.ik.wpi import IkData, IkModel, make_ik_data, wpi_velocity
from autopilot.trajectory.orientation import PoseSample

log = logging.getLogger(__name__)

Method = Literal["wpi+exact", "wpi", "qp+exact", "qp"]
METHODS: tuple[str, ...] = ("wpi+exact", "wpi", "qp+exact", "qp")


@dataclass(frozen=True)
class IkOutput:
    """Reference for the dynamic controller at t_k (docs/control.md §1 arrow IK -> SMC)."""

    xi_d: np.ndarray  # (13) pinocchio configuration [p_ned, quat xyzw, q_arm]
    zeta_d: np.ndarray  # (12) [nu_1 body, nu_2 body, qdot]
    zeta_dot_d: np.ndarray  # (12)
    exact_iterations: int  # Newton iterations of stage 2 (0 without it)
    exact_used: bool  # False when stage 2 was off, did not converge, or left the limits (QP: also rate limits)


def target_se3(sample: PoseSample) -> pin.SE3:
    return pin.SE3(np.asarray(sample.rotation, dtype=float), np.asarray(sample.position, dtype=float))


def vehicle_reference(model: pin.Model, sample: PoseSample, q_arm: np.ndarray) -> IkOutput:
    """Reference for land and air (arm locked, docs/control.md §1): the vehicle pose trajectory gives xi_d directly.

    Body-frame velocities from the world-frame sample (docs/models.md (2.2)): nu_1 = R' v, nu_2 = R' omega;
    d/dt (R' v) = R' a - nu_2 x nu_1 and nu_2_dot = R' omega_dot. The joints hold q_arm at rest.
    """
    r = np.asarray(sample.rotation, dtype=float)
    xi = pin.neutral(model)
    xi[:3] = sample.position
    xi[3:7] = pin.Quaternion(r).coeffs()
    xi[7:] = q_arm
    nu1, nu2 = r.T @ sample.velocity, r.T @ sample.angular_velocity
    zeta = np.concatenate((nu1, nu2, np.zeros(model.nv - 6)))
    zeta_dot = np.concatenate((r.T @ sample.acceleration - np.cross(nu2, nu1), r.T @ sample.angular_acceleration,
                               np.zeros(model.nv - 6)))
    return IkOutput(xi, zeta, zeta_dot, 0, False)


class IkSolver:
    """Selectable two-stage IK; owns its IkData (and the OSQP problem for the QP variants)."""

    def __init__(self, ik: IkModel, q0: np.ndarray, method: Method = "wpi+exact") -> None:
        if method not in METHODS:
            raise ValueError(f"unknown IK method {method!r}; choose one of {METHODS}")
        self.ik = ik
        self.method = method
        self.data: IkData = make_ik_data(ik, q0)
        self._qp = QpIk(ik) if method.startswith("qp") else None
        self._exact = method.endswith("+exact")
        # stage 1 reads the target pose only for its CLIK term
        self._clik = (self._qp.clik_gain if self._qp is not None else ik.clik_gain) > 0.0

    def stage1_velocity(self, q: np.ndarray, twist: np.ndarray, vehicle_free: float,
                        target: pin.SE3 | None) -> np.ndarray:
        """Stage 1's zeta (12); `target` (the pose at t_k) is needed only with a CLIK gain.

        `vehicle_free` is the vehicle's share sigma of the end-effector motion: 1 (True) free, 0 (False) locked;
        in between, the convex blend of the two solutions (docs/ik.md (2.3)), with the same joint-limit weights."""
        if vehicle_free >= 1.0 or vehicle_free <= 0.0:
            return self._stage1(q, twist, vehicle_free >= 1.0, target)
        grad_prev = self.data.grad_prev.copy()
        free = self._stage1(q, twist, True, target)
        self.data.grad_prev[:] = grad_prev  # the locked solution sees the same weights (3.3) as the free one
        locked = self._stage1(q, twist, False, target)
        return locked + vehicle_free * (free - locked)

    def _stage1(self, q: np.ndarray, twist: np.ndarray, vehicle_free: bool, target: pin.SE3 | None) -> np.ndarray:
        """Stage 1's zeta (12) with the vehicle free or locked: the QP (5.1) or the WPI (2.1)."""
        if self._qp is not None:
            return self._qp.velocity(self.data, q, twist, vehicle_free=vehicle_free, target=target)
        return wpi_velocity(self.ik, self.data, q, twist, vehicle_free=vehicle_free, target=target)

    def reset(self, q: np.ndarray) -> None:
        """Restart from configuration q (e.g. the measured state after a plant restart), at rest."""
        self.data = make_ik_data(self.ik, q)
        if self._qp is not None:
            self._qp = QpIk(self.ik, clik_gain=self._qp.clik_gain)

    def rates_allowed(self, q_k: np.ndarray, q_next: np.ndarray) -> bool:
        """The QP variants keep the joint-rate limits through stage 2 as well; WPI has no rate limits."""
        if self._qp is None:
            return True
        rates = pin.difference(self.ik.model, q_k, q_next)[6:] / self.ik.dt_s
        return bool((np.abs(rates) <= self.ik.qdot_max * (1.0 + 1e-9)).all())

    def step(self, target_now: PoseSample, target_next: PoseSample, *, vehicle_free: float = 1.0) -> IkOutput:
        """Advance one period: targets are the end-effector poses (world NED) at t_k and t_k+1; `vehicle_free`: the
        vehicle's share of the motion in [0, 1] (True = 1: free, False = 0: locked; `stage1_velocity`)."""
        ik, ikd = self.ik, self.data
        q_k = ikd.q
        twist = target_now.twist()
        # one finiteness test of all inputs (a NaN or inf makes the sum non-finite)
        if not math.isfinite(sum(twist.tolist()) + sum(target_next.position.tolist())
                             + sum(target_next.rotation.ravel().tolist())):
            log.warning("IK target not finite; holding xi_d")
            return IkOutput(q_k.copy(), np.zeros(ik.model.nv), np.zeros(ik.model.nv), 0, False)
        now = target_se3(target_now) if self._clik else None
        zeta1 = self.stage1_velocity(q_k, twist, vehicle_free, now)
        q_next = pin.integrate(ik.model, q_k, zeta1 * ik.dt_s)
        iterations, exact_used = 0, False
        if self._exact:
            exact = solve_arm_exact(ik, ikd, q_next, target_se3(target_next))
            iterations = exact.iterations
            if exact.converged and exact.within_limits and self.rates_allowed(q_k, exact.q):
                q_next, exact_used = exact.q, True
        zeta = pin.difference(ik.model, q_k, q_next) / ik.dt_s
        zeta_dot = (zeta - ikd.zeta_prev) / ik.dt_s
        ikd.q, ikd.zeta_prev = q_next, zeta
        return IkOutput(q_k, zeta, zeta_dot, iterations, exact_used)

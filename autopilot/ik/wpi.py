"""IK stage 1: weighted pseudo-inverse over the 12-DOF vehicle + arm (docs/ik.md (2.1), §3).

    zeta_d = W^-1 J' (J W^-1 J' + lambda I)^-1 V_ed,    xi_d(t_k+1) = xi_d(t_k) (+) zeta_d dt  (pin.integrate)

J = J_eo is the end-effector frame Jacobian in LOCAL_WORLD_ALIGNED (docs/models.md (2.3)), so V_ed = [v; omega]
is the desired end-effector twist in world axes and zeta = [nu_1; nu_2; qdot] is in pinocchio's
velocity coordinates (body-frame vehicle velocity, joint rates). W = diag(W_v, w(q)): W_v penalises
vehicle motion (heavy roll/pitch rates keep the vehicle level), w(q) are the Chan-Dubey joint-limit
weights. This file also holds the IK's Model/Data pair shared by the stages.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from autopilot.ik._kernels import limit_gradient_into, wpi_zeta
from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.rigid_body import EE_FRAME, build_model

N_VEHICLE = 6
N_ARM = 6
DEFAULT_VEHICLE_WEIGHTS = (1.0, 1.0, 1.0, 100.0, 100.0, 1.0)  # u, v, w, p, q, r


@dataclass(frozen=True)
class IkModel:
    """Constants of the IK: kinematic model, end-effector frame, limits, weights, period."""

    model: pin.Model
    ee_frame: int
    q_min: np.ndarray  # (6,) rad
    q_max: np.ndarray  # (6,) rad
    qdot_max: np.ndarray  # (6,) rad/s
    vehicle_weights: np.ndarray  # (6,) W_v on [u, v, w, p, q, r]
    damping: float  # lambda of the damped weighted pseudo-inverse
    dt_s: float
    clik_gain: float  # 1/s; 0 = open-loop WPI as in the paper (stage 2 removes the drift)
    posture_rad: np.ndarray  # (6,) preferred arm pose for the null-space term
    posture_gain: float  # 1/s; 0 = off (paper). > 0 pulls the arm back to `posture_rad` while the vehicle is free

    @functools.cached_property
    def limit_clamp(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower, upper) clamp of the joint-limit criterion, just inside the limits, and span^2 (rad, rad^2)."""
        span = self.q_max - self.q_min
        return self.q_min + 1e-6 * span, self.q_max - 1e-6 * span, span**2

    @functools.cached_property
    def limit_lists(self) -> tuple[list[float], list[float]]:
        """(q_min, q_max) as Python floats (rad), for per-step limit checks."""
        return self.q_min.tolist(), self.q_max.tolist()

    @functools.cached_property
    def kernel_limits(self) -> np.ndarray:
        """(6, 6) rows q_min, q_max, the criterion's clamp (lower, upper), span^2 and the posture, as the kernels
        read them (autopilot/ik/_kernels.py: Q_MIN ... POSTURE)."""
        return np.vstack((self.q_min, self.q_max, *self.limit_clamp, self.posture_rad))

    @functools.cached_property
    def vehicle_weights_inv(self) -> np.ndarray:
        """W_v^-1 (6,)."""
        return 1.0 / self.vehicle_weights


def build_ik_model(desc: VehicleDescription, dt_s: float, *,
                   vehicle_weights: tuple[float, ...] = DEFAULT_VEHICLE_WEIGHTS, damping: float = 1e-6,
                   clik_gain: float = 0.0, posture_rad: np.ndarray | None = None,
                   posture_gain: float = 0.0) -> IkModel:
    """IK constants for `desc`; `dt_s` (s) is the step xi_d is integrated over: the caller's control period."""
    model = build_model(desc, with_arm_inertia=False)
    q_min, q_max = desc.arm.limits()
    qdot_max = np.array([lk.velocity_limit_rad_s for lk in desc.arm.links])
    posture = 0.5 * (q_min + q_max) if posture_rad is None else np.asarray(posture_rad, dtype=float)
    return IkModel(model, model.getFrameId(EE_FRAME), q_min, q_max, qdot_max,
                   np.asarray(vehicle_weights, dtype=float), damping, dt_s, clik_gain, posture, posture_gain)


@dataclass
class IkData:
    """Per-run state: pinocchio Data, the current xi_d (13) and what the next step differences against."""

    data: pin.Data
    q: np.ndarray
    grad_prev: np.ndarray = field(default_factory=lambda: np.zeros(N_ARM))
    zeta_prev: np.ndarray = field(default_factory=lambda: np.zeros(N_VEHICLE + N_ARM))


def make_ik_data(ik: IkModel, q0: np.ndarray) -> IkData:
    q = np.asarray(q0, dtype=float).copy()
    q[3:7] /= np.linalg.norm(q[3:7])
    return IkData(ik.model.createData(), q)


def limit_gradient(ik: IkModel, q_arm: np.ndarray) -> np.ndarray:
    """dH/dq of the Chan-Dubey performance criterion (docs/ik.md §3), q clamped just inside the limits."""
    out = np.empty(N_ARM)
    limit_gradient_into(np.asarray(q_arm, dtype=float), ik.kernel_limits, out)
    return out


def ee_pose_error(ik: IkModel, ikd: IkData, target: pin.SE3) -> np.ndarray:
    """[p_d - p; log3(R_d R')] in world axes (updates the frame placement from the last kinematics call)."""
    current = pin.updateFramePlacement(ik.model, ikd.data, ik.ee_frame)  # indexing data.oMf costs ~3 µs more
    return np.concatenate((target.translation - current.translation, pin.log3(target.rotation @ current.rotation.T)))


def wpi_velocity(ik: IkModel, ikd: IkData, q: np.ndarray, twist: np.ndarray, *, vehicle_free: bool = True,
                 target: pin.SE3 | None = None) -> np.ndarray:
    """zeta_d (12) = J_W^# V (docs/ik.md §2); vehicle_free=False locks the vehicle (only the arm moves).

    With `target` and clik_gain > 0 the twist gets the closed-loop term K e_pose (CLIK). With posture_gain > 0
    and the vehicle free, the null-space term (I - J_W^# J) z, z = [0; k (q_posture - q)], keeps the arm near
    a dexterous pose (the vehicle takes over the task motion), so it is ready for arm-only windows.
    """
    jac = pin.computeFrameJacobian(ik.model, ikd.data, q, ik.ee_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    v = np.asarray(twist, dtype=float)
    if target is not None and ik.clik_gain > 0.0:
        v = v + ik.clik_gain * ee_pose_error(ik, ikd, target)
    zeta = np.empty(N_VEHICLE + N_ARM)
    w_vehicle_inv = ik.vehicle_weights_inv if vehicle_free else _LOCKED
    posture_gain = ik.posture_gain if vehicle_free else 0.0
    if not wpi_zeta(jac, v, np.asarray(q, dtype=float), ikd.grad_prev, w_vehicle_inv, ik.kernel_limits, ik.damping,
                    posture_gain, zeta):
        raise np.linalg.LinAlgError("singular matrix")
    return zeta


_LOCKED = np.zeros(N_VEHICLE)  # W_v^-1 of a locked vehicle

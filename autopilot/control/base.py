"""Controller inputs and outputs, the `Controller` protocol and the shared error terms (docs/control.md (2.1), §4).

Conventions (as pinocchio, docs/models.md §1): q (13) = [p_ned, quat x,y,z,w, q_arm (6)], v (12) =
[v_body, w_body, qdot] in the body (LOCAL) frame. A reference's v_d and a_d are in the *desired* body
frame, a_d = d/dt v_d (the LOCAL derivative, what `pin.integrate` along v_d produces).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autopilot.control._kernels import all_finite
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.hydrodynamics import cross3

log = logging.getLogger(__name__)


def quat_to_matrix(quat_xyzw: np.ndarray) -> np.ndarray:
    """Rotation body -> world of a unit quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(quat_xyzw).tolist()
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quat_error(quat_xyzw: np.ndarray, quat_d_xyzw: np.ndarray) -> tuple[float, np.ndarray]:
    """(η̃, ε̃) of Q̃ = Q⁻¹ ⊗ Q_d, i.e. R̃ = Rᵀ R_d, with the sign chosen so that η̃ ≥ 0 (docs/control.md (2.1))."""
    x1, y1, z1, w1 = np.asarray(quat_xyzw).tolist()
    x1, y1, z1 = -x1, -y1, -z1
    x2, y2, z2, w2 = np.asarray(quat_d_xyzw).tolist()
    eta = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    eps = np.array([
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])
    norm = np.sqrt(eta * eta + eps @ eps)
    sign = 1.0 if eta >= 0.0 else -1.0
    return sign * eta / norm, sign * eps / norm


@dataclass(frozen=True)
class Reference:
    """Desired ξ_d, ζ_d, ζ̇_d: q_d (13), v_d (12) and a_d (12) in the desired body frame (see module doc).

    `force_body_n` (3, FRD, N), when set, fixes the body force the stack commands (an offboard collective
    thrust): the controller's force rows are replaced, its moment and joint rows kept.
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    force_body_n: np.ndarray | None = None

    @classmethod
    def hold(cls, q_d: np.ndarray) -> Reference:
        """A constant set-point."""
        return cls(np.asarray(q_d, float), np.zeros(12), np.zeros(12))

    @classmethod
    def from_world(
        cls,
        p_ned: np.ndarray, v_ned: np.ndarray, a_ned: np.ndarray,
        quat_xyzw: np.ndarray, w_body: np.ndarray, w_dot_body: np.ndarray,
        q_arm: np.ndarray, qd_arm: np.ndarray, qdd_arm: np.ndarray,
    ) -> Reference:
        """From world-frame position derivatives (m, m/s, m/s², NED) and body-frame angular rates (rad/s, rad/s²)."""
        rot_d = quat_to_matrix(np.asarray(quat_xyzw, float))
        v_lin = rot_d.T @ np.asarray(v_ned, float)
        a_lin = rot_d.T @ np.asarray(a_ned, float) - cross3(w_body, v_lin)  # d/dt(R_dᵀ ṗ_d)
        q = np.concatenate((p_ned, quat_xyzw, q_arm)).astype(float)
        return cls(q, np.concatenate((v_lin, w_body, qd_arm)).astype(float),
                   np.concatenate((a_lin, w_dot_body, qdd_arm)).astype(float))

    def world_translation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R_d, η̇₁d, η̈₁d): desired rotation and the world-frame (NED) velocity and acceleration of the base."""
        rot_d = quat_to_matrix(self.q[3:7])
        w_d = self.v[3:6]
        return rot_d, rot_d @ self.v[:3], rot_d @ (self.a[:3] + cross3(w_d, self.v[:3]))


@dataclass(frozen=True)
class ControlOutput:
    """Body wrench (6: force N, moment N m; FRD about the CG) and arm joint torques (6, N m).

    wheel_speed_rad_s (6) is set only by the land controller: per-unit forward rolling speed set-points
    (rad/s, positive = rolling towards body +x, as the plant's wheel channel), in the description's unit
    order; the motor channel is u = wheel_speed / wheel_max_speed.
    """

    wrench_body: np.ndarray
    joint_torque: np.ndarray
    wheel_speed_rad_s: np.ndarray | None = None


class Controller(Protocol):
    """One control step: reference + estimate -> output. `saturated`: the allocator could not realise the last one."""

    def compute(self, reference: Reference, estimate: StateEstimate, *, saturated: bool = False) -> ControlOutput: ...

    def reset(self) -> None: ...


def finite_state(estimate: StateEstimate, reference: Reference) -> bool:
    """True when every input number is finite; logs and returns False otherwise (caller keeps its last output)."""
    if all_finite(estimate.q, estimate.v, reference.q, reference.v, reference.a):
        return True
    for name, arr in (("q", estimate.q), ("v", estimate.v), ("q_d", reference.q), ("v_d", reference.v),
                      ("a_d", reference.a)):
        if not np.isfinite(arr).all():
            log.warning("non-finite %s in controller input; holding the last output", name)
            return False
    return True

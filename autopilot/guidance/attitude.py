"""OFFBOARD SET_ATTITUDE_TARGET: an attitude (or body-rate) set-point with a collective thrust, position free.

FLY and SWIM: the controller tracks the attitude (its moment rows); the body force is the commanded thrust,
F_body = (0, 0, -thrust * max_collective) for the normalised collective `thrust` (FLY 0..1; SWIM -1..1,
negative dives; `max_collective` in N is given by the caller, e.g. `autopilot.stack.max_collective_n`),
or thrust_body * max_collective per axis when the client sends body thrust. The position
reference follows the vehicle (no position feedback) so the thrust alone moves it, as on a multirotor.
Without a thrust (throttle ignored) the controller's own force holds the altitude/depth of the start.
An ignored attitude integrates the body rates from the current attitude reference. World NED, body FRD,
quaternions x, y, z, w as pinocchio (the wire's w, x, y, z is converted here).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control.base import Reference, quat_to_matrix
from autopilot.estimation.base import VehicleEstimate
from autopilot.modes.navigation import Domain
from autopilot.vehicle_api import AttitudeSetpoint

ZEROS3, ZEROS6 = np.zeros(3), np.zeros(6)


def _integrate(quat_xyzw: np.ndarray, w_body: np.ndarray, dt_s: float) -> np.ndarray:
    """q ⊗ exp(ω dt / 2) (body rates), normalised."""
    angle = float(np.linalg.norm(w_body)) * dt_s
    if angle < 1e-12:
        return quat_xyzw
    axis = w_body / np.linalg.norm(w_body)
    s, c = math.sin(angle / 2.0), math.cos(angle / 2.0)
    bx, by, bz, bw = axis[0] * s, axis[1] * s, axis[2] * s, c
    x, y, z, w = quat_xyzw
    out = np.array([w * bx + x * bw + y * bz - z * by, w * by - x * bz + y * bw + z * bx,
                    w * bz + x * by - y * bx + z * bw, w * bw - x * bx - y * by - z * bz])
    return out / np.linalg.norm(out)


class AttitudeTask:
    """Tracks the last SET_ATTITUDE_TARGET; `advance(est, dt)` once per control step (the navigator does)."""

    def __init__(self, q0: np.ndarray, max_collective: float, domain: Domain):
        self.p = q0[:3].copy()
        self.quat = q0[3:7].copy()
        self.q_arm = q0[7:].copy()
        self.max_collective = max_collective
        self.thrust_range = (0.0, 1.0) if domain == Domain.FLY else (-1.0, 1.0)
        self.z_hold = float(q0[2])
        self.attitude: np.ndarray | None = None
        self.rates = np.zeros(3)
        self.force_body_n: np.ndarray | None = None
        self._v = np.zeros(3)
        self.name = "attitude"

    def set_target(self, sp: AttitudeSetpoint) -> None:
        w, x, y, z = sp.q_wxyz
        self.attitude = None if math.isnan(w) else np.array([x, y, z, w])
        self.rates = np.nan_to_num(np.asarray(sp.body_rates_rad_s, float))
        if all(math.isfinite(v) for v in sp.thrust_body):
            self.force_body_n = np.clip(np.asarray(sp.thrust_body, float), -1.0, 1.0) * self.max_collective
        elif math.isfinite(sp.thrust):
            thrust = min(max(sp.thrust, self.thrust_range[0]), self.thrust_range[1])
            self.force_body_n = np.array([0.0, 0.0, -thrust * self.max_collective])
        else:
            self.force_body_n = None

    def advance(self, est: VehicleEstimate, dt_s: float) -> None:
        """Position reference = where the vehicle is (altitude held without a thrust); attitude from the target."""
        q, v = est.state.q, est.state.v
        self.p = q[:3].copy()
        self._v = quat_to_matrix(q[3:7]) @ v[:3]
        if self.force_body_n is None:
            self.p[2], self._v[2] = self.z_hold, 0.0
        else:
            self.z_hold = float(q[2])
        self.quat = self.attitude if self.attitude is not None else _integrate(self.quat, self.rates, dt_s)

    def reference(self, t_s: float) -> Reference:
        ref = Reference.from_world(self.p, self._v, ZEROS3, self.quat, self.rates, ZEROS3, self.q_arm, ZEROS6,
                                   ZEROS6)
        return Reference(ref.q, ref.v, ref.a, self.force_body_n)

    def done(self, t_s: float) -> bool:
        return False

"""Ground-truth estimator: the plant's HIL_STATE_QUATERNION plus joint and bevel encoders.

The first estimator behind `Estimator`; a sensor-fusion estimator (IMU + GPS/baro/depth) can replace it
without touching the rest of the autopilot. Frames: world NED, body FRD; pinocchio stores x, y, z, w.
"""

from __future__ import annotations

import logging

import numpy as np

from autopilot.control.base import StateEstimate, quat_to_matrix
from autopilot.estimation.base import VehicleEstimate
from mav_bridge.hil import GeodeticOrigin, SensorFrame

log = logging.getLogger(__name__)


class TruthEstimator:
    """Reads the ground truth of each frame; holds the last estimate when a part is missing or not finite."""

    def __init__(self, home: GeodeticOrigin):
        self.home = home
        self._last: VehicleEstimate | None = None
        self._gps_fix = False

    def reset(self) -> None:
        self._last = None

    def update(self, frame: SensorFrame) -> VehicleEstimate | None:
        truth, joints, drives, contact = frame.truth, frame.joints, frame.drives, frame.contact
        if frame.gps is not None:
            self._gps_fix = frame.gps.has_fix
        if truth is None or joints is None or drives is None or contact is None:
            log.warning("sensor frame %d incomplete; holding the last estimate", frame.time_usec)
            return self._last
        w, x, y, z = (float(c) for c in truth.quat_wxyz)
        quat_xyzw = np.array([x, y, z, w])
        norm = float(np.linalg.norm(quat_xyzw))
        p_ned = self.home.to_ned(truth.lat_deg, truth.lon_deg, truth.alt_m)
        if not (np.isfinite(norm) and norm > 0.5 and np.all(np.isfinite(p_ned))):
            log.warning("sensor frame %d has an invalid attitude or position; holding the last estimate",
                        frame.time_usec)
            return self._last
        quat_xyzw /= norm
        rot = quat_to_matrix(quat_xyzw)
        v_body = rot.T @ np.asarray(truth.vel_ned_m_s, dtype=float)
        q = np.r_[p_ned, quat_xyzw, joints.position_rad]
        v = np.r_[v_body, truth.rates_frd, joints.velocity_rad_s]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            log.warning("sensor frame %d has non-finite values; holding the last estimate", frame.time_usec)
            return self._last
        self._last = VehicleEstimate(
            state=StateEstimate(q=q, v=v, t=frame.time_usec * 1e-6),
            bevel_rad=np.asarray(drives.bevel_rad, dtype=float),
            motor_speed_rad_s=np.asarray(drives.motor_speed_rad_s, dtype=float),
            role=tuple(drives.role),
            contact_mask=contact.contact_mask,
            normal_force_n=np.asarray(contact.normal_force_n, dtype=float),
            submerged_fraction=contact.submerged_fraction,
            joint_effort_n_m=np.asarray(joints.effort_n_m, dtype=float),
            gps_fix=self._gps_fix,
            specific_force_frd=np.asarray(truth.specific_force_frd, dtype=float),
        )
        return self._last

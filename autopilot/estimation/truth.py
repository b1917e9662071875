"""Ground-truth estimator: the plant's ODOMETRY (float32 position about home, body velocity) or, when a frame
has none, its HIL_STATE_QUATERNION (position ~1 cm, velocity 1 cm/s quantised) about `home`; plus joint and
bevel encoders and the last BATTERY_STATUS.

`--estimator truth`, for controller-only experiments: it needs the plant's `--truth-link` (the default link
carries sensors only; the default estimator is the EKF, `sensor_estimator.py`). Frames: world NED, body FRD;
pinocchio stores x, y, z, w.
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin

from autopilot.estimation.base import StateEstimate, VehicleEstimate
from mav_bridge.hil import BatteryStatus, GeodeticOrigin, GroundTruth, Odometry, SensorFrame

log = logging.getLogger(__name__)


class TruthEstimator:
    """Reads the ground truth of each frame; holds the last estimate when a part is missing or not finite."""

    name = "truth"

    def __init__(self, home: GeodeticOrigin):
        self.home = home
        self._last: VehicleEstimate | None = None
        self._gps_fix = False
        self._battery: BatteryStatus | None = None
        self.frames_without_truth = 0  # frames held because the link carries no truth (plant without --truth-link)

    def reset(self) -> None:
        self._last = None
        self._battery = None

    def command_applied(self, thrust_n: np.ndarray, motor: np.ndarray | None = None,
                        bevel_rad: np.ndarray | None = None) -> None:
        """Nothing to do: contact and submersion come from the truth link (and no failure detection runs)."""

    def update(self, frame: SensorFrame) -> VehicleEstimate | None:
        truth, joints, drives, contact = frame.truth, frame.joints, frame.drives, frame.contact
        if frame.gps is not None:
            self._gps_fix = frame.gps.has_fix
        if frame.battery is not None:
            self._battery = frame.battery
        if truth is None or contact is None:
            self.frames_without_truth += 1
            if self.frames_without_truth == 1 or self.frames_without_truth % 10000 == 0:
                log.warning("sensor frame %d has no ground truth (HIL_STATE_QUATERNION, AVVMS_CONTACT_STATE; %d frames"
                            " so far): the truth estimator needs the plant started with `avvms sitl --truth-link`; "
                            "holding the last estimate", frame.time_usec, self.frames_without_truth)
            return self._last
        if joints is None or drives is None:
            log.warning("sensor frame %d incomplete; holding the last estimate", frame.time_usec)
            return self._last
        pose = self._pose_from_odometry(frame.odometry) if frame.odometry is not None else None
        if pose is None:
            if frame.odometry is not None:
                log.warning("sensor frame %d: ODOMETRY not finite; using HIL_STATE_QUATERNION", frame.time_usec)
            pose = self._pose_from_truth(truth)
        if pose is None:
            log.warning("sensor frame %d has an invalid attitude or position; holding the last estimate",
                        frame.time_usec)
            return self._last
        p_ned, quat_xyzw, v_body, rates = pose
        q = np.r_[p_ned, quat_xyzw, joints.position_rad]
        v = np.r_[v_body, rates, joints.velocity_rad_s]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            log.warning("sensor frame %d has non-finite values; holding the last estimate", frame.time_usec)
            return self._last
        self._last = VehicleEstimate(
            state=StateEstimate(q=q, v=v, t=frame.time_usec * 1e-6),
            bevel_rad=np.asarray(drives.bevel_rad, dtype=float),
            motor_speed_rad_s=np.asarray(drives.motor_speed_rad_s, dtype=float),
            role=tuple(drives.role),
            ground_contact=contact.contact_mask != 0,
            submerged_fraction=contact.submerged_fraction,
            joint_effort_n_m=np.asarray(joints.effort_n_m, dtype=float),
            gps_fix=self._gps_fix,
            specific_force_frd=np.asarray(truth.specific_force_frd, dtype=float),
            battery=self._battery,
        )
        return self._last

    def _pose_from_truth(self, truth: GroundTruth) -> Pose | None:
        """Pose from HIL_STATE_QUATERNION (geodetic position about `home`, NED velocity), None if invalid."""
        quat_xyzw = _unit_quat_xyzw(truth.quat_wxyz)
        p_ned = self.home.to_ned(truth.lat_deg, truth.lon_deg, truth.alt_m)
        if quat_xyzw is None or not np.all(np.isfinite(p_ned)):
            return None
        x, y, z, w = quat_xyzw
        v_body = pin.Quaternion(w, x, y, z).toRotationMatrix().T @ np.asarray(truth.vel_ned_m_s, dtype=float)
        return p_ned, quat_xyzw, v_body, np.asarray(truth.rates_frd, dtype=float)

    @staticmethod
    def _pose_from_odometry(odo: Odometry) -> Pose | None:
        """Pose from ODOMETRY (world-origin NED position, body velocity), None if any part is not finite."""
        quat_xyzw = _unit_quat_xyzw(odo.quat_wxyz)
        parts = [np.asarray(a, dtype=float) for a in (odo.position_ned_m, odo.vel_body_frd_m_s, odo.rates_frd)]
        if quat_xyzw is None or not all(np.all(np.isfinite(a)) for a in parts):
            return None
        return parts[0], quat_xyzw, parts[1], parts[2]


Pose = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(p_ned m, quat x, y, z, w (unit), v_body FRD m/s, rates FRD rad/s)."""


def _unit_quat_xyzw(quat_wxyz: np.ndarray) -> np.ndarray | None:
    """Normalised pinocchio-order quaternion from a wire (w, x, y, z) one; None if not finite or far from unit."""
    w, x, y, z = (float(c) for c in quat_wxyz)
    quat_xyzw = np.array([x, y, z, w])
    norm = float(np.linalg.norm(quat_xyzw))
    if not (np.isfinite(norm) and norm > 0.5):
        return None
    return quat_xyzw / norm

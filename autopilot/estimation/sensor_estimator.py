"""`EkfEstimator`: the autopilot's estimator on sensors only (docs/estimation.md §9, §11).

The error-state EKF (`ekf_frames.EkfFrameFilter`) gives the base pose and twist; the arm joints come straight
from the encoders (position and rate as measured: the encoder rate noise, 5e-3 rad/s, is below what the joint
controllers feel, so no low-pass lag is added); bevels, roles and motor speeds from the drive state and the ESC
telemetry; the land and water detectors (`detectors.py`) decide ground contact and submersion; the failure
detectors (`sensor_health.py`, `actuator_health.py`; docs/faults.md §2) find failed sensors, which the filter then
leaves out, and failed motors and servos, all reported in `EstimatorStatus.failures`. Ground truth on the frame
(`truth`, `odometry`, `contact`) is never read.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from autopilot.estimation.actuator_health import ActuatorHealth
from autopilot.estimation.base import GPS, EstimatorStatus, Failure, StateEstimate, VehicleEstimate
from autopilot.estimation.detectors import DetectorInput, LandDetector, WaterDetector, collective_up_n
from autopilot.estimation.ekf import EkfData, quat_xyzw_of
from autopilot.estimation.ekf_frames import EkfFrameFilter
from autopilot.estimation.ekf_params import P_, TH_, V_, EkfModel, EkfParams
from autopilot.estimation.sensor_health import SensorHealth
from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.domains import ROLE_OF_DOMAIN, Domain
from autopilot.vehicle.worlds import WorldGeometry
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from mav_bridge.hil import N_JOINTS, N_UNITS, BatteryStatus, GeodeticOrigin, SensorFrame

# MAVLink ESTIMATOR_STATUS_FLAGS (common.xml); the autopilot does not import pymavlink.
ESTIMATOR_ATTITUDE = 1
ESTIMATOR_VELOCITY_HORIZ = 2
ESTIMATOR_VELOCITY_VERT = 4
ESTIMATOR_POS_HORIZ_REL = 8
ESTIMATOR_POS_HORIZ_ABS = 16
ESTIMATOR_POS_VERT_ABS = 32
ESTIMATOR_PRED_POS_HORIZ_REL = 256
ESTIMATOR_PRED_POS_HORIZ_ABS = 512
ESTIMATOR_GPS_GLITCH = 1024

_DOMAIN_OF_ROLE = {int(role): domain for domain, role in ROLE_OF_DOMAIN.items()}


def domain_of_roles(role: tuple[int, ...], previous: Domain) -> Domain:
    """The domain most drive units' roles say (wheel -> DRIVE, rotor -> FLY, thruster -> SWIM); `previous`
    while every unit is in transition."""
    votes = Counter(_DOMAIN_OF_ROLE[r] for r in role if r in _DOMAIN_OF_ROLE)
    return votes.most_common(1)[0][0] if votes else previous


def filter_status(model: EkfModel, data: EkfData, rejected: tuple[tuple[str, int], ...],
                  failures: tuple[Failure, ...] = ()) -> EstimatorStatus:
    """ESTIMATOR_STATUS content of the filter (docs/estimation.md §8): flags from the sigmas against the
    convergence thresholds, the last test ratios, GPS_GLITCH while a GPS block is failing its gate; `rejected`:
    the rejection counts by reason, sorted; `failures`: the failure detectors' findings."""
    p = model.params
    sigma = np.sqrt(np.maximum(data.cov.diagonal()[:9], 0.0))  # position, velocity, attitude (docs §4)
    s = sigma.tolist()
    att_ok = max(s[6:9]) < p.converged_att_std_rad
    vel_h, vel_v = max(s[3:5]) < p.converged_vel_std_m_s, s[5] < p.converged_vel_std_m_s
    pos_h, pos_v = max(s[0:2]) < p.converged_pos_std_m, s[2] < p.converged_pos_std_m
    src = data.sources
    glitch = src["gps_horiz"].rejecting_since_s is not None or src["gps_vert"].rejecting_since_s is not None
    pos_h_bits = ESTIMATOR_POS_HORIZ_REL | ESTIMATOR_POS_HORIZ_ABS | ESTIMATOR_PRED_POS_HORIZ_REL \
        | ESTIMATOR_PRED_POS_HORIZ_ABS
    flags = ESTIMATOR_ATTITUDE * att_ok | ESTIMATOR_VELOCITY_HORIZ * vel_h | ESTIMATOR_VELOCITY_VERT * vel_v \
        | pos_h_bits * pos_h | ESTIMATOR_POS_VERT_ABS * pos_v | ESTIMATOR_GPS_GLITCH * glitch
    return EstimatorStatus(
        converged=att_ok and vel_h and vel_v and pos_h and pos_v, flags=int(flags),
        vel_ratio=max(src["gps_vel"].ratio, src["dvl"].ratio),
        pos_horiz_ratio=max(src["gps_horiz"].ratio, src["acoustic"].ratio),
        pos_vert_ratio=max(src["gps_vert"].ratio, src["pressure"].ratio), mag_ratio=src["mag"].ratio,
        pos_std_m=sigma[P_], vel_std_m_s=sigma[V_], att_std_rad=sigma[TH_], rejected=rejected, failures=failures)


class EkfEstimator:
    """Sensor-only estimator: HIL frames in, `VehicleEstimate` out (None until the filter is initialised)."""

    name = "ekf"

    def __init__(self, desc: VehicleDescription, home: GeodeticOrigin, world: WorldGeometry,
                 params: EkfParams | None = None):
        self.desc = desc
        self.world = world
        self._has_water = world.has_water  # the world is fixed: read once (a property)
        env, sensors = desc.environment, desc.sensors
        self.model = EkfModel(params or EkfParams(), env.gravity_m_s2, np.asarray(sensors.gps_antenna_m, float),
                              np.asarray(sensors.dvl_m, float), home.alt_m, world.water_surface_z,
                              env.water_density_kg_m3)
        self.filter = EkfFrameFilter(self.model, home)
        self.land = LandDetector(desc)
        self.water = WaterDetector(desc)
        self.sensor_health = SensorHealth(DEFAULT_CONTROL_PERIOD_S)
        self.actuator_health = ActuatorHealth(desc.drives)
        self.reset()

    def reset(self) -> None:
        self.filter.reset()
        self.land.reset()
        self.water.reset()
        self.sensor_health.reset()
        self.actuator_health.reset()
        self._failures: tuple[Failure, ...] = ()  # the current ones
        self._failures_revision = 0  # counts the changes of `_failures`
        self._last: VehicleEstimate | None = None
        self._battery: BatteryStatus | None = None
        self._gps_fix = False
        self._dvl_valid = False
        self._joints = (np.zeros(N_JOINTS), np.zeros(N_JOINTS), np.zeros(N_JOINTS))
        self._bevel = np.zeros(N_UNITS)
        self._motor = np.zeros(N_UNITS)
        self._role: tuple[int, ...] = (0,) * N_UNITS
        self._domain = Domain.FLY
        self._collective_n = 0.0
        self._status_key: tuple[int, int, int, int] | None = None
        self._status_cache = EstimatorStatus(converged=False)
        self._rejected_key: tuple[int, int, int] | None = None
        self._rejected: tuple[tuple[str, int], ...] = ()

    def command_applied(self, thrust_n: np.ndarray, motor: np.ndarray | None = None,
                        bevel_rad: np.ndarray | None = None) -> None:
        """The controller's per-unit thrust (N) for the frame just estimated: the detectors' collective; the motor
        channels and bevel commands sent: what the actuator checks expect next."""
        self._collective_n = collective_up_n(self.desc, self._bevel, self._role, thrust_n)
        if motor is not None and bevel_rad is not None:
            self.actuator_health.command_sent(motor, bevel_rad, self._role)

    def update(self, frame: SensorFrame) -> VehicleEstimate | None:
        """Advance on one frame; a rejected frame (non-finite IMU, time not increasing) holds the last estimate;
        None until the filter is initialised (again, after a clock reset)."""
        t_s = frame.time_usec * 1e-6
        found, cleared = self.sensor_health.check_frame(frame, t_s)
        if found or cleared:
            self._failures_changed(found, cleared)
        if not self.filter.step(frame):
            if self.filter.data is None and self._last is not None:  # restarted (docs/estimation.md §9)
                self._last = None
                self.land.reset()
                self.water.reset()
                self.sensor_health.reset()  # a new run: its failures are the new plant's to show
                self.actuator_health.reset()
                self._failures_changed([], list(self._failures))
            return self._last
        self._read_aux(frame)
        data = self.filter.data
        accel = np.asarray(frame.imu.accel_frd, dtype=float) - data.accel_bias
        rates = np.asarray(frame.imu.gyro_frd, dtype=float) - data.gyro_bias
        ground, submerged = self._detect(frame, data, t_s, accel, rates)
        found = self.actuator_health.update(t_s, self._motor, frame.esc is not None, self._bevel, submerged,
                                            self._role)
        if found:
            self._failures_changed(found, [])
        rot = data.rot.tolist()  # body FRD -> NED
        v0, v1, v2 = data.v.tolist()
        v_body = [rot[0][j] * v0 + rot[1][j] * v1 + rot[2][j] * v2 for j in range(3)]  # R^T v
        q = np.array([*data.p.tolist(), *quat_xyzw_of(rot), *self._joints[0].tolist()])
        v = np.array([*v_body, *rates.tolist(), *self._joints[1].tolist()])
        self._last = VehicleEstimate(
            state=StateEstimate(q=q, v=v, t=t_s), bevel_rad=self._bevel, motor_speed_rad_s=self._motor,
            role=self._role, ground_contact=ground, submerged_fraction=submerged, joint_effort_n_m=self._joints[2],
            gps_fix=self._gps_fix, specific_force_frd=accel, battery=self._battery, status=self._status(data))
        return self._last

    def _status(self, data: EkfData) -> EstimatorStatus:
        """The filter's status, rebuilt only when the covariance, a ratio, a rejection count or a failure changed."""
        land_n, water_n = sum(self.land.rejected.values()), sum(self.water.rejected.values())
        key = (self.filter.revision, land_n, water_n, self._failures_revision)
        if key != self._status_key:
            self._status_key = key
            self._status_cache = filter_status(self.model, data, self._rejections(land_n, water_n), self._failures)
        return self._status_cache

    def _failures_changed(self, found: list[Failure], cleared: list[Failure]) -> None:
        """Record the detectors' findings; the filter leaves the failed sensors out (docs/faults.md §3)."""
        self._failures = tuple(f for f in self._failures if f not in cleared) + tuple(found)
        self._failures_revision += 1
        self.filter.excluded = frozenset(self.sensor_health.failed)
        if GPS in self.sensor_health.failed:
            self._gps_fix = False

    def _rejections(self, land_n: int, water_n: int) -> tuple[tuple[str, int], ...]:
        """All rejection counts by reason, sorted; rebuilt only when a count changed (every gate rejection of a
        source is also a frame-level rejection of the filter, so the filter's total covers the sources')."""
        key = (sum(self.filter.rejected.values()), land_n, water_n)
        if key != self._rejected_key:
            out = self.filter.rejections()
            for prefix, counts in (("land_", self.land.rejected), ("water_", self.water.rejected)):
                out.update({prefix + k: n for k, n in counts.items()})
            self._rejected_key, self._rejected = key, tuple(sorted(out.items()))
        return self._rejected

    def _read_aux(self, frame: SensorFrame) -> None:
        """Hold the last encoder, drive, ESC, GPS-fix, DVL-lock and battery readings of the parts that arrived (the
        decoded frame's float arrays, not copied: frames are immutable)."""
        if frame.gps is not None:
            self._gps_fix = frame.gps.has_fix
        if frame.dvl is not None:
            self._dvl_valid = frame.dvl.valid
        if frame.battery is not None:
            self._battery = frame.battery
        if frame.joints is not None:
            j = frame.joints
            self._joints = (j.position_rad, j.velocity_rad_s, j.effort_n_m)
        if frame.drives is not None:
            self._bevel = frame.drives.bevel_rad
            role = tuple(frame.drives.role)
            if role != self._role:
                self._role = role
                self._domain = domain_of_roles(role, self._domain)
            if frame.esc is None:
                self._motor = frame.drives.motor_speed_rad_s
        if frame.esc is not None:
            self._motor = frame.esc.motor_speed_rad_s

    def _detect(self, frame: SensorFrame, data: EkfData, t_s: float, accel: np.ndarray,
                rates: np.ndarray) -> tuple[bool, float]:
        """Land and water detectors on the filter's velocity and depth and the bias-corrected IMU."""
        has_water = self._has_water
        inp = DetectorInput(
            t_s=t_s, domain=self._domain, vel_ned_m_s=data.v, specific_force_frd=accel, rates_frd=rates,
            pressure_pa=float(frame.imu.abs_pressure_pa),
            surface_pressure_pa=self.model.surface_pressure_pa + data.pressure_offset_pa if has_water else math.nan,
            depth_m=float(data.p[2]) - self.world.water_surface_z if has_water else math.nan,
            dvl_valid=self._dvl_valid, collective_up_n=self._collective_n, bevel_rad=self._bevel, role=self._role)
        ground = self.land.update(inp)
        _, submerged = self.water.update(inp)
        return ground, submerged

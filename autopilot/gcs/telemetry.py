"""Telemetry message builders: pure functions (snapshot, context) → MAVLink message(s), units as MAVLink wants.

`streams.StreamService` decides when each is sent; the builders know nothing of links or rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.estimation import base as est
from autopilot.modes import navigation as nav
from autopilot.vehicle.angles import euler_of
from autopilot.vehicle_api import VehicleSnapshot
from mav_bridge import dialect
from mav_bridge.hil import INT16_UNKNOWN, UINT16_UNKNOWN

mavlink = dialect.load()
# MAV_SYS_STATUS_SENSOR bits
GYRO, ACCEL, MAG = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO, mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                    mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG)
BARO, GPS = mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE, mavlink.MAV_SYS_STATUS_SENSOR_GPS
VISION, MOTORS = mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION, mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
AHRS, BATTERY = mavlink.MAV_SYS_STATUS_AHRS, mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK
# the bit a detected failure clears (docs/faults.md §3; PX4: the sensor's bit, MOTOR_OUTPUTS for the drive units)
FAILURE_BIT = {est.GYRO: GYRO, est.ACCEL: ACCEL, est.MAG: MAG, est.BARO: BARO, est.GPS: GPS, est.DVL: VISION,
               est.MOTOR: MOTORS, est.SERVO: MOTORS}
# MAV_PROTOCOL_CAPABILITY bits (docs/mavlink.md §5; no FTP: we only NAK it)
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
# ESTIMATOR_STATUS_FLAGS a converged filter has at least (when its estimator sets no flags, e.g. truth)
CONVERGED_FLAGS = (mavlink.ESTIMATOR_ATTITUDE | mavlink.ESTIMATOR_VELOCITY_HORIZ | mavlink.ESTIMATOR_VELOCITY_VERT
                   | mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_POS_HORIZ_ABS | mavlink.ESTIMATOR_POS_VERT_ABS)
# ODOMETRY.estimator_type by Estimator.name: the EKF as PX4's EKF2 ("estimator on autopilot"); the truth
# pass-through is "naive" (no real covariance feedback: covariances unknown)
ESTIMATOR_TYPES = {"ekf": mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT, "truth": mavlink.MAV_ESTIMATOR_TYPE_NAIVE}
FLIGHT_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL  # 0.1.0


@dataclass
class StreamContext:
    """What builders need besides the snapshot."""

    sysid: int = 1
    modes_seq: int = 0  # AVAILABLE_MODES_MONITOR.seq, bumped when the mode set changes (domain change)
    battery_low: float = 0.15
    battery_critical: float = 0.07


def euler_from_q(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad, ZYX) of the body FRD → NED quaternion w, x, y, z."""
    w, x, y, z = q
    roll, pitch, yaw = euler_of((x, y, z, w))
    return float(roll), float(pitch), float(yaw)


def _ms(s: VehicleSnapshot) -> int:
    return int(s.time_s * 1e3) & 0xFFFFFFFF


def _us(s: VehicleSnapshot) -> int:
    return int(s.time_s * 1e6)


def _clamp_int(v: float, lo: int, hi: int) -> int:
    return int(max(lo, min(hi, round(v)))) if math.isfinite(v) else 0


def attitude(s: VehicleSnapshot, _c: StreamContext):
    r, p, y = euler_from_q(s.q_wxyz)
    return mavlink.MAVLink_attitude_message(_ms(s), r, p, y, *s.angular_velocity_frd_rad_s)


def attitude_quaternion(s: VehicleSnapshot, _c: StreamContext):
    return mavlink.MAVLink_attitude_quaternion_message(_ms(s), *s.q_wxyz, *s.angular_velocity_frd_rad_s)


def local_position_ned(s: VehicleSnapshot, _c: StreamContext):
    """Sent only with a valid position (as PX4): before that MAVSDK would briefly call the local position ok."""
    if not s.position_valid:
        return []
    return mavlink.MAVLink_local_position_ned_message(_ms(s), *s.position_ned_m, *s.velocity_ned_m_s)


def _heading_cdeg(s: VehicleSnapshot) -> int:
    return int(round(math.degrees(euler_from_q(s.q_wxyz)[2]) % 360.0 * 100)) % 36000


def global_position_int(s: VehicleSnapshot, _c: StreamContext):
    if not s.position_valid:
        return []
    g, h = s.geo, s.home.geo
    v = s.velocity_ned_m_s
    return mavlink.MAVLink_global_position_int_message(
        _ms(s), round(g.lat_deg * 1e7), round(g.lon_deg * 1e7), round(g.alt_m * 1e3), round((g.alt_m - h.alt_m) * 1e3),
        _clamp_int(v[0] * 100, -32768, 32767), _clamp_int(v[1] * 100, -32768, 32767),
        _clamp_int(v[2] * 100, -32768, 32767), _heading_cdeg(s))


def _covariance(variances: np.ndarray | None) -> list[float]:
    """21-entry row-major upper triangle of a 6x6 covariance with `variances` (6, NaN = unknown) on the diagonal
    and NaN off it (the filter's sigmas give no correlations; PX4 does the same). All NaN (the first element
    NaN: "unknown", MAVLink ODOMETRY) without variances or when a position / linear one is not finite."""
    out = [math.nan] * 21
    if variances is None or not np.all(np.isfinite(variances[:3])):
        return out
    for i in range(6):
        out[i * 6 - i * (i - 1) // 2] = float(variances[i])  # index of (i, i)
    return out


def _rotation_frd_to_ned(q_wxyz: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q_wxyz
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def odometry(s: VehicleSnapshot, _c: StreamContext):
    """ODOMETRY: pose in MAV_FRAME_LOCAL_NED, twist in MAV_FRAME_BODY_FRD, covariances from the filter's sigmas.

    Pose covariance: position (NED, m^2) and attitude (roll, pitch, yaw, rad^2, the NED-axis sigmas: small-angle);
    velocity covariance: the diagonal of the NED one rotated into FRD (R^T diag(sigma^2) R), angular rates unknown.
    The truth pass-through reports no covariance. Sent only with a valid position, as LOCAL_POSITION_NED."""
    if not s.position_valid:
        return []
    st = s.estimator
    estimator_type = ESTIMATOR_TYPES.get(s.estimator_name, mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN)
    rot = _rotation_frd_to_ned(s.q_wxyz)
    v_frd = rot.T @ np.asarray(s.velocity_ned_m_s)
    pose_var = vel_var = None
    if estimator_type != mavlink.MAV_ESTIMATOR_TYPE_NAIVE:
        pose_var = np.r_[np.square(st.pos_std_m), np.square(st.att_std_rad)]
        vel_var = np.r_[np.diag(rot.T @ np.diag(np.square(st.vel_std_m_s)) @ rot), np.full(3, math.nan)]
    return mavlink.MAVLink_odometry_message(
        _us(s), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, *s.position_ned_m, list(s.q_wxyz),
        *(float(x) for x in v_frd), *s.angular_velocity_frd_rad_s, _covariance(pose_var),
        _covariance(vel_var), 0, estimator_type, 0)


def estimator_status(s: VehicleSnapshot, _c: StreamContext):
    """ESTIMATOR_STATUS: flags (a converged filter without flags of its own reports CONVERGED_FLAGS), innovation
    test ratios, horizontal / vertical position accuracy (1-sigma, m). No airspeed: tas_ratio 0."""
    st = s.estimator
    flags = st.flags or (CONVERGED_FLAGS if st.converged else 0)
    return mavlink.MAVLink_estimator_status_message(
        _us(s), flags, st.vel_ratio, st.pos_horiz_ratio, st.pos_vert_ratio, st.mag_ratio, st.hagl_ratio, 0.0,
        st.pos_horiz_accuracy_m, st.pos_vert_accuracy_m)


def gps_raw_int(s: VehicleSnapshot, _c: StreamContext):
    g, v = s.geo, s.velocity_ned_m_s
    fix = mavlink.GPS_FIX_TYPE_3D_FIX if s.health.gps else mavlink.GPS_FIX_TYPE_NO_GPS
    speed = math.hypot(v[0], v[1])
    cog = int(round(math.degrees(math.atan2(v[1], v[0])) % 360 * 100)) % 36000 if speed > 0.05 else UINT16_UNKNOWN
    return mavlink.MAVLink_gps_raw_int_message(
        _us(s), fix, round(g.lat_deg * 1e7), round(g.lon_deg * 1e7), round(g.alt_m * 1e3),
        80 if fix else UINT16_UNKNOWN, 120 if fix else UINT16_UNKNOWN, _clamp_int(speed * 100, 0, 65534), cog,
        s.gps_satellites if fix else 0)


def sys_status(s: VehicleSnapshot, _c: StreamContext):
    """Sensor bits (docs/mavlink.md §7): GPS healthy = the filter's global position (converged with a fix);
    VISION_POSITION present under water (DVL / acoustic fix), healthy once the filter has converged there; a part
    the failure detector found failed: present, not healthy (`FAILURE_BIT`)."""
    h = s.health
    flags = {GYRO: h.gyro, ACCEL: h.accel, MAG: h.mag, BARO: h.baro, GPS: h.gps and h.global_position, MOTORS: h.motors,
             AHRS: h.ahrs, BATTERY: h.battery, PREARM: h.prearm, VISION: h.local_position}
    vision = VISION if h.local_position_source or h.local_position else 0
    present = GYRO | ACCEL | MAG | BARO | GPS | MOTORS | AHRS | BATTERY | PREARM | vision
    health = sum(bit for bit, ok in flags.items() if ok)
    failed = 0
    for failure in s.estimator.failures:
        failed |= FAILURE_BIT[failure.part]
    present |= failed
    health &= ~failed
    b = s.battery
    return mavlink.MAVLink_sys_status_message(
        present, present, health, 0, _clamp_int(b.voltage_v * 1e3, 0, 65534),
        _clamp_int(b.current_a * 100, -1, 32767) if math.isfinite(b.current_a) else -1,
        _clamp_int(b.remaining * 100, 0, 100) if math.isfinite(b.remaining) else -1, 0, 0, 0, 0, 0, 0)


def battery_status(s: VehicleSnapshot, c: StreamContext):
    b = s.battery
    volts = [_clamp_int(b.voltage_v * 1e3, 0, 65534)] + [UINT16_UNKNOWN] * 9
    if not math.isfinite(b.remaining):
        charge = mavlink.MAV_BATTERY_CHARGE_STATE_UNDEFINED
    elif b.remaining <= c.battery_critical:
        charge = mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL
    elif b.remaining <= c.battery_low:
        charge = mavlink.MAV_BATTERY_CHARGE_STATE_LOW
    else:
        charge = mavlink.MAV_BATTERY_CHARGE_STATE_OK
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, INT16_UNKNOWN, volts,
        _clamp_int(b.current_a * 100, -1, 32767) if math.isfinite(b.current_a) else -1,
        _clamp_int(b.consumed_mah, 0, 2**31 - 1), -1,
        _clamp_int(b.remaining * 100, 0, 100) if math.isfinite(b.remaining) else -1, 0, charge)


def extended_sys_state(s: VehicleSnapshot, _c: StreamContext):
    return mavlink.MAVLink_extended_sys_state_message(0, int(s.landed_state))


def home_position(s: VehicleSnapshot, _c: StreamContext):
    g = s.home.geo
    return mavlink.MAVLink_home_position_message(
        round(g.lat_deg * 1e7), round(g.lon_deg * 1e7), round(g.alt_m * 1e3), *s.home.position_ned_m,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, _us(s))


def gps_global_origin(s: VehicleSnapshot, _c: StreamContext):
    o = s.home.origin
    return mavlink.MAVLink_gps_global_origin_message(round(o.lat_deg * 1e7), round(o.lon_deg * 1e7),
                                                  round(o.alt_m * 1e3), _us(s))


def vfr_hud(s: VehicleSnapshot, _c: StreamContext):
    v = s.velocity_ned_m_s
    speed = math.hypot(v[0], v[1])
    return mavlink.MAVLink_vfr_hud_message(speed, speed, _heading_cdeg(s) // 100, _clamp_int(s.throttle * 100, 0, 100),
                                        s.geo.alt_m, -v[2])


def mission_current(s: VehicleSnapshot, _c: StreamContext, total: int = 0):
    return mavlink.MAVLink_mission_current_message(s.mission_current_seq, total, int(s.mission_state), 0)


def autopilot_version(s: VehicleSnapshot, c: StreamContext):
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x4156564D53000000 | c.sysid)


def _mode_msg(mode: nav.NavMode, s: VehicleSnapshot, index: int, number: int):
    props = nav.MODE_PROPERTY_AUTO if nav.is_auto(mode) else 0
    return mavlink.MAVLink_available_modes_message(
        number, index, int(nav.standard_mode(mode, s.domain)),
        nav.encode_custom_mode(mode.main, mode.sub, int(s.domain)), props, nav.display_name(mode).encode())


def available_modes(s: VehicleSnapshot, _c: StreamContext, index: int = 0) -> list:
    """All modes of the current domain (index 0) or the 1-based `index` one."""
    modes = nav.available_modes(s.domain)
    if index:
        return [_mode_msg(modes[index - 1], s, index, len(modes))] if 0 < index <= len(modes) else []
    return [_mode_msg(m, s, i, len(modes)) for i, m in enumerate(modes, start=1)]


def current_mode(s: VehicleSnapshot, _c: StreamContext):
    m, dom = s.nav_mode, int(s.domain)
    intended = s.intended_nav_mode or m
    return mavlink.MAVLink_current_mode_message(int(nav.standard_mode(m, s.domain)),
                                             nav.encode_custom_mode(m.main, m.sub, dom),
                                             nav.encode_custom_mode(intended.main, intended.sub, dom))


def available_modes_monitor(_s: VehicleSnapshot, c: StreamContext):
    return mavlink.MAVLink_available_modes_monitor_message(c.modes_seq & 0xFF)


def joint_state(s: VehicleSnapshot, _c: StreamContext):
    j = s.joints
    return mavlink.MAVLink_avvms_joint_state_message(_us(s), j.position_rad, j.velocity_rad_s, j.effort_n_m)


def drive_state(s: VehicleSnapshot, _c: StreamContext):
    d = s.drives
    return mavlink.MAVLink_avvms_drive_state_message(_us(s), d.bevel_angle_rad, d.motor_speed_rad_s, d.thrust_n, d.role)


def end_effector(s: VehicleSnapshot, _c: StreamContext):
    e = s.ee
    return mavlink.MAVLink_avvms_end_effector_message(_us(s), e.position_ned_m, e.q_wxyz, e.velocity_ned_m_s,
                                                   e.angular_velocity_ned_rad_s)


def domain_status(s: VehicleSnapshot, _c: StreamContext):
    t = s.transition
    if t is None:
        return mavlink.MAVLink_avvms_domain_status_message(_us(s), int(s.domain), int(s.domain), 0, 1.0)
    return mavlink.MAVLink_avvms_domain_status_message(_us(s), int(s.domain), int(t.target), int(t.state), t.progress)

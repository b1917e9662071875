"""Decoders from received pymavlink messages to the `messages` dataclasses (SI units), and the step assembler.

Values are not validated here: NaN stays NaN; the receivers (HIL server, estimator) judge them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mav_bridge.hil.messages import (
    BEVEL_CHANNELS,
    GPS_FIX_3D,
    INT16_UNKNOWN,
    LOCKSTEP_FLAG,
    MOTOR_CHANNELS,
    UINT16_UNKNOWN,
    ActuatorControls,
    BatteryStatus,
    ContactState,
    DriveState,
    GpsFix,
    GroundTruth,
    ImuBaro,
    JointState,
    JointTorqueCommand,
    Odometry,
    SensorFrame,
)


def actuator_controls_from_msg(msg: Any) -> ActuatorControls:
    """Decode a HIL_ACTUATOR_CONTROLS message (values are not validated: NaN stays NaN)."""
    raw = tuple(float(c) for c in msg.controls)
    return ActuatorControls(
        time_usec=int(msg.time_usec), motor=np.array(raw[MOTOR_CHANNELS]),
        bevel_rad=np.array(raw[BEVEL_CHANNELS]) * math.pi, lockstep=bool(msg.flags & LOCKSTEP_FLAG),
        mode=int(msg.mode), raw=raw)


def joint_torque_from_msg(msg: Any) -> JointTorqueCommand:
    """Decode an AVVMS_JOINT_TORQUE_COMMAND message (values are not validated)."""
    return JointTorqueCommand(int(msg.time_usec), np.array([float(x) for x in msg.torque]),
                              bool(msg.flags & LOCKSTEP_FLAG))


def _imu_from_msg(msg: Any) -> ImuBaro:
    return ImuBaro(np.array([msg.xacc, msg.yacc, msg.zacc]), np.array([msg.xgyro, msg.ygyro, msg.zgyro]),
                   np.array([msg.xmag, msg.ymag, msg.zmag]), msg.abs_pressure * 100.0, msg.pressure_alt,
                   msg.temperature)


def _gps_from_msg(msg: Any) -> GpsFix:
    if msg.fix_type < GPS_FIX_3D:
        return GpsFix(msg.fix_type, math.nan, math.nan, math.nan, np.full(3, math.nan), math.inf, math.inf,
                      msg.satellites_visible)
    return GpsFix(msg.fix_type, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3,
                  np.array([msg.vn, msg.ve, msg.vd]) * 0.01, msg.eph * 0.01, msg.epv * 0.01, msg.satellites_visible)


def _truth_from_msg(msg: Any) -> GroundTruth:
    return GroundTruth(np.array(msg.attitude_quaternion, dtype=float),
                       np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed]), msg.lat * 1e-7, msg.lon * 1e-7,
                       msg.alt * 1e-3, np.array([msg.vx, msg.vy, msg.vz]) * 0.01, msg.true_airspeed * 0.01,
                       np.array([msg.xacc, msg.yacc, msg.zacc]) * 9.80665e-3)


def _odometry_from_msg(msg: Any) -> Odometry:
    return Odometry(np.array([msg.x, msg.y, msg.z], dtype=float), np.array(msg.q, dtype=float),
                    np.array([msg.vx, msg.vy, msg.vz], dtype=float),
                    np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float))


def _battery_from_msg(msg: Any) -> BatteryStatus:
    """Decode BATTERY_STATUS; a single used cell entry is the whole pack (MAVLink's rule for unknown cells)."""
    cells = tuple(v * 1e-3 for v in msg.voltages if v != UINT16_UNKNOWN)

    def known(value: int, scale: float) -> float:  # -1 = "not provided"
        return math.nan if value == -1 else value * scale

    return BatteryStatus(
        voltage_v=float(sum(cells)) if cells else math.nan, cell_voltages_v=cells,
        current_a=known(msg.current_battery, 0.01), consumed_mah=known(msg.current_consumed, 1.0),
        energy_consumed_j=known(msg.energy_consumed, 100.0), remaining=known(msg.battery_remaining, 0.01),
        time_remaining_s=float(msg.time_remaining) if msg.time_remaining > 0 else math.nan,
        charge_state=int(msg.charge_state),
        temperature_c=math.nan if msg.temperature == INT16_UNKNOWN else msg.temperature * 0.01)


class SensorFrameAssembler:
    """Autopilot side: collects one step's messages and returns the `SensorFrame` when HIL_SENSOR arrives.

    Parts stamped with another `time_usec` than the HIL_SENSOR are not used (they appear as None);
    BATTERY_STATUS (no time field) belongs to the next HIL_SENSOR.
    """

    _PARTS = {
        "HIL_GPS": ("gps", _gps_from_msg),
        "HIL_STATE_QUATERNION": ("truth", _truth_from_msg),
        "ODOMETRY": ("odometry", _odometry_from_msg),
        "BATTERY_STATUS": ("battery", _battery_from_msg),
        "AVVMS_JOINT_STATE": ("joints", lambda m: JointState(np.array(m.position), np.array(m.velocity),
                                                             np.array(m.effort))),
        "AVVMS_DRIVE_STATE": ("drives", lambda m: DriveState(np.array(m.bevel_angle), np.array(m.motor_speed),
                                                             np.array(m.thrust), tuple(m.role))),
        "AVVMS_CONTACT_STATE": ("contact", lambda m: ContactState(np.array(m.normal_force), int(m.contact_mask),
                                                                  float(m.submerged_fraction))),
    }

    def __init__(self) -> None:
        self._pending: dict[str, tuple[int, Any]] = {}

    def add(self, msg: Any) -> SensorFrame | None:
        """Feed one received message; returns the completed frame on HIL_SENSOR, else None."""
        kind = msg.get_type()
        if kind in self._PARTS:
            name, decode = self._PARTS[kind]
            self._pending[name] = (int(getattr(msg, "time_usec", -1)), decode(msg))
            return None
        if kind != "HIL_SENSOR":
            return None
        t = int(msg.time_usec)
        parts = {name: value for name, (stamp, value) in self._pending.items() if stamp in (t, -1)}
        self._pending.clear()
        return SensorFrame(time_usec=t, imu=_imu_from_msg(msg), gps=parts.get("gps"), truth=parts.get("truth"),
                           joints=parts.get("joints"), drives=parts.get("drives"), contact=parts.get("contact"),
                           odometry=parts.get("odometry"), battery=parts.get("battery"))

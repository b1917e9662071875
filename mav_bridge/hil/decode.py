"""Decoders from received pymavlink messages to the `messages` dataclasses (SI units), and the step assembler.

Values are not validated here: NaN stays NaN; the receivers (HIL server, estimator) judge them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mav_bridge import dialect
from mav_bridge.hil.encode import ACOUSTIC_GPS_ID, ESC_PER_MESSAGE
from mav_bridge.hil.messages import (
    BEVEL_CHANNELS,
    GPS_FIX_3D,
    INT16_UNKNOWN,
    LOCKSTEP_FLAG,
    MOTOR_CHANNELS,
    N_UNITS,
    UINT16_UNKNOWN,
    AcousticFix,
    ActuatorControls,
    BatteryStatus,
    ContactState,
    DriveState,
    DvlReading,
    EscTelemetry,
    FaultInjection,
    GpsFix,
    GroundTruth,
    ImuBaro,
    JointState,
    JointTorqueCommand,
    Odometry,
    SensorFrame,
)

MAV_SENSOR_ROTATION_PITCH_270 = dialect.load().MAV_SENSOR_ROTATION_PITCH_270  # a downward DISTANCE_SENSOR


def actuator_controls_from_msg(msg: Any) -> ActuatorControls:
    """Decode a HIL_ACTUATOR_CONTROLS message (values are not validated: NaN stays NaN)."""
    raw = tuple(map(float, msg.controls))
    return ActuatorControls(
        time_usec=int(msg.time_usec), motor=np.array(raw[MOTOR_CHANNELS]),
        bevel_rad=np.array(raw[BEVEL_CHANNELS]) * math.pi, lockstep=bool(msg.flags & LOCKSTEP_FLAG),
        mode=int(msg.mode), raw=raw)


def fault_injection_from_msg(msg: Any) -> FaultInjection:
    """Decode an AVVMS_FAULT_INJECT message (a view or a pymavlink message; values are not validated)."""
    return FaultInjection(int(msg.time_usec), int(msg.failure_unit), int(msg.failure_type), int(msg.instance),
                          float(msg.value))


def joint_torque_from_msg(msg: Any) -> JointTorqueCommand:
    """Decode an AVVMS_JOINT_TORQUE_COMMAND message (values are not validated)."""
    return JointTorqueCommand(int(msg.time_usec), np.array(msg.torque, dtype=float),
                              bool(msg.flags & LOCKSTEP_FLAG))


def _imu_from_msg(msg: Any) -> ImuBaro:
    return ImuBaro(np.array([msg.xacc, msg.yacc, msg.zacc]), np.array([msg.xgyro, msg.ygyro, msg.zgyro]),
                   np.array([msg.xmag, msg.ymag, msg.zmag]), msg.abs_pressure * 100.0, msg.pressure_alt,
                   msg.temperature, int(msg.fields_updated))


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


def _dvl_delta_from_msg(msg: Any) -> DvlReading:
    """VISION_POSITION_DELTA -> velocity = position_delta / time_delta (body FRD); NaN at confidence 0."""
    dt_s = msg.time_delta_usec / 1e6
    confidence = msg.confidence / 100.0 if math.isfinite(msg.confidence) else 0.0
    lock = confidence > 0.0 and dt_s > 0.0
    velocity = np.array(msg.position_delta, dtype=float) / dt_s if lock else np.full(3, math.nan)
    return DvlReading(int(msg.time_delta_usec), velocity, math.nan, confidence if lock else 0.0)


def _range_from_msg(msg: Any) -> float:
    """DISTANCE_SENSOR -> range (m); NaN outside [min_distance, max_distance] (MAVLink: max + 1 = no target)."""
    return msg.current_distance * 0.01 if msg.min_distance <= msg.current_distance <= msg.max_distance else math.nan


def _acoustic_from_msg(msg: Any) -> AcousticFix:
    return AcousticFix(int(msg.time_usec), msg.lat * 1e-7, msg.lon * 1e-7, float(msg.alt), float(msg.horiz_accuracy),
                       float(msg.vert_accuracy))


def _esc_from_parts(parts: dict[str, Any]) -> EscTelemetry | None:
    """Join the ESC_STATUS messages of a step (by their first index) into six motors; missing ones are NaN."""
    blocks = {int(name[3:]): msg for name, msg in parts.items() if name.startswith("esc")}
    if not blocks:
        return None
    speed, voltage, current = [math.nan] * N_UNITS, [math.nan] * N_UNITS, [math.nan] * N_UNITS
    for first, msg in blocks.items():
        rpm, volts, amps = msg.rpm, msg.voltage, msg.current
        for k in range(ESC_PER_MESSAGE):
            if 0 <= first + k < N_UNITS:
                speed[first + k] = rpm[k] * 2.0 * math.pi / 60.0
                voltage[first + k], current[first + k] = volts[k], amps[k]
    return EscTelemetry(np.array(speed, dtype=float), np.array(voltage, dtype=float), np.array(current, dtype=float))


def _dvl_from_parts(parts: dict[str, Any]) -> DvlReading | None:
    """The DVL of a step from its VISION_POSITION_DELTA and downward DISTANCE_SENSOR (either may be missing)."""
    delta, distance = parts.get("dvl_delta"), parts.get("dvl_range")
    if delta is None and distance is None:
        return None
    if delta is None:
        delta = DvlReading(0, np.full(3, math.nan), math.nan, 0.0)
    return DvlReading(delta.time_delta_usec, delta.velocity_frd_m_s, math.nan if distance is None else distance,
                      delta.confidence)


_ANY_STEP = 0  # a pending part's time divisor: 0 = belongs to the next HIL_SENSOR whatever its time
_USEC, _MSEC = 1, 1000  # stamped with the step's time_usec / time_boot_ms (time_usec // 1000)


class SensorFrameAssembler:
    """Autopilot side: collects one step's messages and returns the `SensorFrame` when HIL_SENSOR arrives.

    Parts stamped with another time than the HIL_SENSOR are not used (they appear as None); DISTANCE_SENSOR
    matches by its time_boot_ms (time_usec // 1000). BATTERY_STATUS (no time field) and GPS_INPUT gps_id 1 (the
    acoustic fix, stamped with its measurement time: a delayed measurement) belong to the next HIL_SENSOR.
    DISTANCE_SENSOR other than downward (PITCH_270) and GPS_INPUT of other receivers are ignored.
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
        "VISION_POSITION_DELTA": ("dvl_delta", _dvl_delta_from_msg),
    }

    STEP_MESSAGES = frozenset(_PARTS) | {"ESC_STATUS", "DISTANCE_SENSOR", "GPS_INPUT", "HIL_SENSOR"}
    """Every message type a plant step may carry (what a lockstep client need not keep elsewhere)."""

    def __init__(self) -> None:
        self._pending: dict[str, tuple[int, int, Any]] = {}  # name -> (time divisor, stamp, decoded part)

    def _hold(self, msg: Any, kind: str) -> None:
        """Keep a part of the coming step with the rule that matches it to the HIL_SENSOR's time: the part belongs
        to the step whose time_usec // divisor equals its stamp (divisor `_ANY_STEP`: to the next step)."""
        part = self._PARTS.get(kind)
        if part is not None:
            name, decode = part
            stamp = getattr(msg, "time_usec", None)
            self._pending[name] = (_ANY_STEP, 0, decode(msg)) if stamp is None else (_USEC, int(stamp), decode(msg))
        elif kind == "ESC_STATUS":
            self._pending[f"esc{int(msg.index)}"] = (_USEC, int(msg.time_usec), msg)
        elif kind == "DISTANCE_SENSOR" and msg.orientation == MAV_SENSOR_ROTATION_PITCH_270:
            self._pending["dvl_range"] = (_MSEC, int(msg.time_boot_ms), _range_from_msg(msg))
        elif kind == "GPS_INPUT" and msg.gps_id == ACOUSTIC_GPS_ID:
            self._pending["acoustic"] = (_ANY_STEP, 0, _acoustic_from_msg(msg))

    def add(self, msg: Any) -> SensorFrame | None:
        """Feed one received message; returns the completed frame on HIL_SENSOR, else None."""
        kind = msg.get_type()
        if kind != "HIL_SENSOR":
            self._hold(msg, kind)
            return None
        t = int(msg.time_usec)
        parts = {name: value for name, (divisor, stamp, value) in self._pending.items()
                 if divisor == _ANY_STEP or t // divisor == stamp}
        self._pending.clear()
        return SensorFrame(time_usec=t, imu=_imu_from_msg(msg), gps=parts.get("gps"), truth=parts.get("truth"),
                           joints=parts.get("joints"), drives=parts.get("drives"), contact=parts.get("contact"),
                           odometry=parts.get("odometry"), battery=parts.get("battery"), dvl=_dvl_from_parts(parts),
                           acoustic=parts.get("acoustic"), esc=_esc_from_parts(parts))

"""`HilCodec`: packs the HIL link messages (PX4 wire units) with one MAVLink 2 sequence counter, parses bytes.

Per step the plant sends, in this order (HIL_SENSOR last: it closes the step): HIL_STATE_QUATERNION,
ODOMETRY, AVVMS_JOINT_STATE, AVVMS_DRIVE_STATE, AVVMS_CONTACT_STATE (the three truth messages only with
`--truth-link`), BATTERY_STATUS (battery steps only), HIL_GPS (GPS steps only), ESC_STATUS x 2 (ESC steps),
VISION_POSITION_DELTA + DISTANCE_SENSOR (DVL steps), GPS_INPUT (gps_id 1: an acoustic fix arriving), HIL_SENSOR.
The autopilot answers with `pack_step_answer`. docs/hil.md §2 gives the wire units and §5 the message choice.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mav_bridge import dialect
from mav_bridge.hil.messages import (
    GPS_FIX_3D,
    INT16_UNKNOWN,
    LOCKSTEP_FLAG,
    N_JOINTS,
    N_UNITS,
    PLANT_COMPONENT_ID,
    UINT16_UNKNOWN,
    AcousticFix,
    ActuatorControls,
    BatteryStatus,
    DvlReading,
    EscTelemetry,
    FaultInjection,
    GpsFix,
    JointTorqueCommand,
    SensorFrame,
)
from mav_bridge.hil.wire import CRC_LEN, HEADER_LEN, FastParser, MessageType, frame, frame_into

HIL_MESSAGES = frozenset({
    "HIL_STATE_QUATERNION", "ODOMETRY", "AVVMS_JOINT_STATE", "AVVMS_DRIVE_STATE", "AVVMS_CONTACT_STATE",
    "BATTERY_STATUS", "HIL_GPS", "ESC_STATUS", "VISION_POSITION_DELTA", "DISTANCE_SENSOR", "GPS_INPUT", "HIL_SENSOR",
    "HIL_ACTUATOR_CONTROLS", "AVVMS_JOINT_TORQUE_COMMAND", "AVVMS_FAULT_INJECT"})
"""The messages of the HIL link's steps and answers, packed and parsed with precompiled structs."""

MAV_SEVERITY_ERROR = dialect.load().MAV_SEVERITY_ERROR
ACOUSTIC_GPS_ID = 1  # GPS_INPUT.gps_id of the acoustic fix (Water Linked UGPS convention; 0 = a GNSS receiver)
DVL_MIN_RANGE_CM = 5  # DISTANCE_SENSOR limits of the DVL altitude (Water Linked A50: 0.05 ... 50 m)
DVL_MAX_RANGE_CM = 5000
ESC_PER_MESSAGE = 4  # ESC_STATUS carries 4 ESCs from `index`


def _int(value: float, lo: int, hi: int) -> int:
    """Round to an integer field, clipped to its range; non-finite values become 0 (never raises)."""
    try:
        n = int(round(value))
    except (ValueError, OverflowError):  # NaN, infinity
        return 0
    return lo if n < lo else hi if n > hi else n


def _uint8s(values: Any) -> list[int]:
    """`_int(v, 0, 255)` of each value; Python ints already in range (the drive roles) pass as they are."""
    return [v if type(v) is int and 0 <= v <= 255 else _int(v, 0, 255) for v in values]


def _floats(values: Any, n: int) -> list[float]:
    """`n` values as Python floats (the float32 fields take them as pymavlink would); a float array of `n` values, what
    the sensor models give, takes the short path."""
    if type(values) is np.ndarray and values.shape == (n,) and values.dtype == np.float64:
        return values.tolist()
    return np.asarray(values, dtype=float).reshape(n).tolist()


def _controls_values(time_usec: int, motor: Any, bevel_rad: Any, lockstep: bool, mode: int) -> tuple:
    """HIL_ACTUATOR_CONTROLS in wire order: time, flags (bit 0 lockstep), channels 0-5 motors, 6-11 bevel / pi,
    12-15 unused, mode."""
    bevel = [b / math.pi for b in _floats(bevel_rad, N_UNITS)]
    return (time_usec, LOCKSTEP_FLAG if lockstep else 0, *_floats(motor, N_UNITS), *bevel, 0.0, 0.0, 0.0, 0.0, mode)


def _torque_values(time_usec: int, torque_n_m: Any, lockstep: bool) -> tuple:
    """AVVMS_JOINT_TORQUE_COMMAND in wire order: time, torques (N m), flags (bit 0 lockstep)."""
    return (time_usec, *_floats(torque_n_m, N_JOINTS), LOCKSTEP_FLAG if lockstep else 0)


_I32 = (-2**31, 2**31 - 1)
_NO_COVARIANCE = (math.nan,) + (0.0,) * 20  # ODOMETRY covariances not provided (MAVLink: NaN in the first element)


def _fault_values(f: FaultInjection) -> tuple:
    """AVVMS_FAULT_INJECT field values in wire order (time_usec, value, unit, type, instance)."""
    return (int(f.time_usec), float(f.value), _int(f.failure_unit, 0, 255), _int(f.failure_type, 0, 255),
            _int(f.instance, 0, 255))


class HilCodec:
    """Packs HIL link messages with one MAVLink 2 sequence counter and parses received bytes robustly.

    Packing the same messages in the same order gives the same bytes (no wall time is read). The step messages
    are packed with precompiled structs in the wire field order (`wire.MessageType`, pymavlink's
    `ordered_fieldnames`): the bytes are those pymavlink's `pack` gives for the same field values.
    """

    def __init__(self, src_system: int = 1, src_component: int = PLANT_COMPONENT_ID):
        self.mavlink = dialect.load()
        self.mav = self.mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        self.mav.robust_parsing = True  # garbage, bad CRC and unknown ids come back as MAVLink_bad_data
        self._types = {cls.id: MessageType(cls) for cls in self.mavlink.mavlink_map.values()
                      if cls.msgname in HIL_MESSAGES}
        t = {kind.name: kind for kind in self._types.values()}
        self._state_q, self._odometry, self._joints = t["HIL_STATE_QUATERNION"], t["ODOMETRY"], t["AVVMS_JOINT_STATE"]
        self._drives, self._contact = t["AVVMS_DRIVE_STATE"], t["AVVMS_CONTACT_STATE"]
        self._battery = t["BATTERY_STATUS"]
        self._gps, self._esc, self._delta = t["HIL_GPS"], t["ESC_STATUS"], t["VISION_POSITION_DELTA"]
        self._distance, self._gps_input, self._sensor = t["DISTANCE_SENSOR"], t["GPS_INPUT"], t["HIL_SENSOR"]
        self._controls, self._torque = t["HIL_ACTUATOR_CONTROLS"], t["AVVMS_JOINT_TORQUE_COMMAND"]
        self._fault = t["AVVMS_FAULT_INJECT"]
        self._parser = FastParser(self.mav, self._types)
        self._answer = bytearray(2 * (HEADER_LEN + CRC_LEN) + self._torque.size + self._controls.size)  # reused
        m = self.mavlink
        self._odometry_frames = (m.MAV_FRAME_LOCAL_NED, m.MAV_FRAME_BODY_FRD)
        self._battery_kind = (m.MAV_BATTERY_FUNCTION_ALL, m.MAV_BATTERY_TYPE_LIPO)
        self._battery_mode = m.MAV_BATTERY_MODE_UNKNOWN
        self._dvl_range = (m.MAV_DISTANCE_SENSOR_ULTRASOUND, m.MAV_SENSOR_ROTATION_PITCH_270)
        self._estimator_type = m.MAV_ESTIMATOR_TYPE_NAIVE
        self._acoustic_ignore = (m.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ | m.GPS_INPUT_IGNORE_FLAG_VEL_VERT
                                 | m.GPS_INPUT_IGNORE_FLAG_HDOP | m.GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY
                                 | m.GPS_INPUT_IGNORE_FLAG_VDOP)

    def pack(self, msg: Any) -> bytes:
        """Bytes of any pymavlink message of the dialect (e.g. a HEARTBEAT), advancing the sequence number."""
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return bytes(data)

    def _frame(self, kind: MessageType, *wire_values: Any) -> bytes:
        """One message from its field values in wire order (arrays flattened), advancing the sequence number."""
        mav = self.mav
        data = frame(kind, kind.struct.pack(*wire_values), mav.seq, mav.srcSystem, mav.srcComponent)
        mav.seq = (mav.seq + 1) % 256
        return data

    def parse(self, data: bytes) -> list[Any]:
        """Messages (and `MAVLink_bad_data` items for what could not be decoded) found in `data`: pymavlink objects."""
        return self.mav.parse_buffer(data) or []

    def parse_hil(self, data: bytes) -> list[Any]:
        """As `parse`, but the HIL link's own messages (`HIL_MESSAGES`) come as `wire.HilMessage` views (pymavlink's
        field names, arrays as tuples) read with precompiled structs; everything else as `parse` returns it.
        Use one of `parse` / `parse_hil` per codec (they share pymavlink's buffer)."""
        return self._parser.parse(data)

    def pack_sensor_frame(self, frame: SensorFrame) -> bytes:
        """All messages of one step, HIL_SENSOR last (see the module docstring for the order)."""
        t = frame.time_usec
        out = []
        if frame.truth is not None:
            g = frame.truth
            vx, vy, vz = (np.asarray(g.vel_ned_m_s) * 100.0).tolist()
            ax, ay, az = (np.asarray(g.specific_force_frd) / 9.80665 * 1000.0).tolist()
            airspeed = _int(g.airspeed_m_s * 100.0, 0, 65534)
            out.append(self._frame(
                self._state_q, t, *_floats(g.quat_wxyz, 4), *_floats(g.rates_frd, 3), _int(g.lat_deg * 1e7, *_I32),
                _int(g.lon_deg * 1e7, *_I32), _int(g.alt_m * 1000.0, *_I32), _int(vx, -32768, 32767),
                _int(vy, -32768, 32767), _int(vz, -32768, 32767), airspeed, airspeed, _int(ax, -32768, 32767),
                _int(ay, -32768, 32767), _int(az, -32768, 32767)))
        if frame.odometry is not None:
            o = frame.odometry
            out.append(self._frame(
                self._odometry, t, *_floats(o.position_ned_m, 3), *_floats(o.quat_wxyz, 4),
                *_floats(o.vel_body_frd_m_s, 3), *_floats(o.rates_frd, 3), *_NO_COVARIANCE, *_NO_COVARIANCE,
                *self._odometry_frames, 0, self._estimator_type, 100))
        if frame.joints is not None:
            j = frame.joints
            out.append(self._frame(self._joints, t, *_floats(j.position_rad, N_JOINTS),
                                   *_floats(j.velocity_rad_s, N_JOINTS), *_floats(j.effort_n_m, N_JOINTS)))
        if frame.drives is not None:
            d = frame.drives
            out.append(self._frame(self._drives, t, *_floats(d.bevel_rad, N_UNITS),
                                   *_floats(d.motor_speed_rad_s, N_UNITS), *_floats(d.thrust_n, N_UNITS),
                                   *_uint8s(d.role)))
        if frame.contact is not None:
            c = frame.contact
            out.append(self._frame(self._contact, t, *_floats(c.normal_force_n, N_UNITS), float(c.submerged_fraction),
                                   _int(c.contact_mask, 0, 255)))
        if frame.battery is not None:
            out.append(self._battery_message(frame.battery))
        if frame.gps is not None:
            out.append(self._gps_message(t, frame.gps))
        if frame.esc is not None:
            out.extend(self._esc_messages(t, frame.esc))
        if frame.dvl is not None:
            out.extend(self._dvl_messages(t, frame.dvl))
        if frame.acoustic is not None:
            out.append(self._acoustic_message(frame.acoustic))
        s = frame.imu
        out.append(self._frame(
            self._sensor, t, *_floats(s.accel_frd, 3), *_floats(s.gyro_frd, 3), *_floats(s.mag_frd_gauss, 3),
            float(s.abs_pressure_pa) / 100.0, 0.0, float(s.pressure_alt_m), float(s.temperature_c),
            int(s.fields_updated), 0))
        return b"".join(out)

    def _gps_message(self, t: int, g: GpsFix) -> bytes:
        if not g.has_fix:
            return self._frame(self._gps, t, 0, 0, 0, UINT16_UNKNOWN, UINT16_UNKNOWN, UINT16_UNKNOWN, 0, 0, 0,
                               UINT16_UNKNOWN, g.fix_type, _int(g.satellites, 0, 255), 0, 0)
        vn, ve, vd = _floats(g.vel_ned_m_s, 3)
        speed = math.hypot(vn, ve)
        cog = _int(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0, 0, 35999) if speed > 0.05 else UINT16_UNKNOWN
        return self._frame(
            self._gps, t, _int(g.lat_deg * 1e7, *_I32), _int(g.lon_deg * 1e7, *_I32), _int(g.alt_m * 1000.0, *_I32),
            _int(g.eph_m * 100.0, 0, 65534), _int(g.epv_m * 100.0, 0, 65534), _int(speed * 100.0, 0, 65534),
            _int(vn * 100.0, -32768, 32767), _int(ve * 100.0, -32768, 32767), _int(vd * 100.0, -32768, 32767), cog,
            g.fix_type, _int(g.satellites, 0, 255), 0, 0)

    def _esc_messages(self, t: int, e: EscTelemetry) -> list[bytes]:
        """ESC_STATUS index 0 (motors 0-3) and 4 (motors 4-5, the rest unused: rpm 0, NaN): rpm signed."""
        rpm = [x * 60.0 / (2.0 * math.pi) for x in np.asarray(e.motor_speed_rad_s, dtype=float).reshape(-1).tolist()]
        n = len(rpm)
        voltage = np.asarray(e.voltage_v, dtype=float).reshape(-1).tolist()
        current = np.asarray(e.current_a, dtype=float).reshape(-1).tolist()
        out = []
        for first in range(0, n, ESC_PER_MESSAGE):
            idx = range(first, first + ESC_PER_MESSAGE)
            out.append(self._frame(
                self._esc, t, *[_int(rpm[i], *_I32) if i < n else 0 for i in idx],
                *[voltage[i] if i < n else math.nan for i in idx], *[current[i] if i < n else math.nan for i in idx],
                first))
        return out

    def _dvl_messages(self, t: int, d: DvlReading) -> list[bytes]:
        """VISION_POSITION_DELTA (body FRD displacement v dt, no rotation, confidence %; zeros and confidence 0
        without bottom lock) and the downward DISTANCE_SENSOR (cm; out of range: max + 1)."""
        dt_s = d.time_delta_usec / 1e6
        lock = d.valid
        delta = [v * dt_s for v in _floats(d.velocity_frd_m_s, 3)] if lock else [0.0] * 3
        confidence = min(max(float(d.confidence) * 100.0, 0.0), 100.0) if lock else 0.0
        distance_cm = d.altitude_m * 100.0
        in_range = math.isfinite(distance_cm) and DVL_MIN_RANGE_CM <= distance_cm <= DVL_MAX_RANGE_CM
        return [self._frame(self._delta, t, _int(d.time_delta_usec, 0, 2**63 - 1), 0.0, 0.0, 0.0, *delta, confidence),
                self._frame(self._distance, t // 1000, DVL_MIN_RANGE_CM, DVL_MAX_RANGE_CM,
                            _int(distance_cm, DVL_MIN_RANGE_CM, DVL_MAX_RANGE_CM) if in_range else DVL_MAX_RANGE_CM + 1,
                            self._dvl_range[0], 0, self._dvl_range[1], 255, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                            100 if in_range else 1)]

    def _acoustic_message(self, a: AcousticFix) -> bytes:
        """GPS_INPUT gps_id 1 stamped with the measurement time: a 3-D position fix, no velocity, no DOP."""
        return self._frame(
            self._gps_input, _int(a.measured_usec, 0, 2**63 - 1), 0, _int(a.lat_deg * 1e7, *_I32),
            _int(a.lon_deg * 1e7, *_I32), float(a.alt_m), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(a.horiz_accuracy_m),
            float(a.vert_accuracy_m), self._acoustic_ignore, 0, ACOUSTIC_GPS_ID, GPS_FIX_3D, 0, 0)

    def _battery_message(self, b: BatteryStatus) -> bytes:
        """BATTERY_STATUS: cells in mV (UINT16_MAX for unused), cA, mAh, hJ, %, s; unknown values as MAVLink says."""
        cells = [_int(v * 1000.0, 0, 65534) for v in b.cell_voltages_v[:10]]
        cells += [UINT16_UNKNOWN] * (10 - len(cells))
        current = _int(b.current_a * 100.0, 0, 32767) if math.isfinite(b.current_a) else -1
        consumed = _int(b.consumed_mah, 0, 2**31 - 1) if math.isfinite(b.consumed_mah) else -1
        energy = _int(b.energy_consumed_j / 100.0, 0, 2**31 - 1) if math.isfinite(b.energy_consumed_j) else -1
        remaining = _int(b.remaining * 100.0, 0, 100) if math.isfinite(b.remaining) else -1
        left = _int(b.time_remaining_s, 1, 2**31 - 1) if math.isfinite(b.time_remaining_s) else 0
        temperature = _int(b.temperature_c * 100.0, -32767, 32766) if math.isfinite(b.temperature_c) else INT16_UNKNOWN
        return self._frame(self._battery, consumed, energy, temperature, *cells, current, 0, *self._battery_kind,
                           remaining, left, _int(b.charge_state, 0, 255), 0, 0, 0, 0, self._battery_mode, 0)

    def pack_actuator_controls(self, ctrl: ActuatorControls) -> bytes:
        """HIL_ACTUATOR_CONTROLS: channels 0-5 motors, 6-11 bevel / pi, flags bit 0 = lockstep."""
        return self._frame(self._controls, *_controls_values(ctrl.time_usec, ctrl.motor, ctrl.bevel_rad,
                                                             ctrl.lockstep, ctrl.mode))

    def pack_joint_torque(self, cmd: JointTorqueCommand) -> bytes:
        return self._frame(self._torque, *_torque_values(cmd.time_usec, cmd.torque_n_m, cmd.lockstep))

    def pack_fault_injection(self, fault: FaultInjection) -> bytes:
        """AVVMS_FAULT_INJECT: the autopilot sends it before its next step answer (docs/hil.md §2)."""
        return self._frame(self._fault, *_fault_values(fault))

    def pack_step_answer(self, time_usec: int, motor: np.ndarray, bevel_rad: np.ndarray,
                         joint_torque_n_m: np.ndarray | None = None) -> bytes:
        """The autopilot's lockstep answer to the sensor step `time_usec`: AVVMS_JOINT_TORQUE_COMMAND (if torques
        are given; once sent, the plant waits for one every step) then HIL_ACTUATOR_CONTROLS, both flagged; the
        bytes of `pack_joint_torque` + `pack_actuator_controls`, framed in one reused buffer (it runs every step)."""
        mav, buf, end = self.mav, self._answer, 0
        if joint_torque_n_m is not None:
            end = frame_into(buf, end, self._torque, mav.seq, mav.srcSystem, mav.srcComponent,
                             *_torque_values(time_usec, joint_torque_n_m, True))
            mav.seq = (mav.seq + 1) % 256
        end = frame_into(buf, end, self._controls, mav.seq, mav.srcSystem, mav.srcComponent,
                         *_controls_values(time_usec, motor, bevel_rad, True, 0))
        mav.seq = (mav.seq + 1) % 256
        return bytes(buf[:end])

    def pack_statustext(self, text: str, severity: int = MAV_SEVERITY_ERROR) -> bytes:
        """STATUSTEXT (default MAV_SEVERITY_ERROR), text cut to 50 characters."""
        return self.pack(self.mavlink.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))

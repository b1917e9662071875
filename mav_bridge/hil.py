"""HIL link messages (PX4 simulator-MAVLink protocol + AVVMS dialect): pure pack/unpack helpers.

Both ends import this module; it holds no sockets and no physics.

Plant side (sitl): build a `SensorFrame` per lockstep step and `HilCodec.pack_sensor_frame` it; decode the
autopilot's replies with `actuator_controls_from_msg` / `joint_torque_from_msg`.
Autopilot side: feed received messages to `SensorFrameAssembler.add`, which returns a `SensorFrame` when
the step is complete; answer with `HilCodec.pack_step_answer` (joint torques, optional, then actuators).

Per step the plant sends, in this order (HIL_SENSOR last: it closes the step):
HIL_STATE_QUATERNION (ground truth), ODOMETRY (float ground truth, world-origin NED), AVVMS_JOINT_STATE,
AVVMS_DRIVE_STATE, AVVMS_CONTACT_STATE, BATTERY_STATUS (only on battery steps), HIL_GPS (only on GPS
steps), HIL_SENSOR. Every message carries the step's sim time `time_usec` except BATTERY_STATUS, which
has no time field and belongs to the next HIL_SENSOR.
A frame whose `time_usec` equals the previous one is a re-send (the plant has not stepped): answer it
again with the same command. Replies must carry the `time_usec` of the step they answer.

Units on the wire follow PX4 (HIL_AND_BRIDGE_ANCHORS.md §1.2): pressure hPa, mag gauss, lat/lon degE7,
alt mm AMSL, eph/epv cm, velocities cm/s, ground-truth acceleration mG, quaternion w, x, y, z.
The dataclasses here use SI units (Pa, m, m/s, rad) and frames NED (world) / FRD (body).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mav_bridge import dialect

# HIL_SENSOR fields_updated groups: PX4 compares each group with ==, so all bits of a group are set.
FIELDS_ACCEL = 0x7
FIELDS_GYRO = 0x38
FIELDS_MAG = 0x1C0
FIELDS_BARO = 0x1A00  # abs_pressure 0x200 | pressure_alt 0x800 | temperature 0x1000
FIELDS_ALL = FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG | FIELDS_BARO

LOCKSTEP_FLAG = 1  # HIL_ACTUATOR_CONTROLS.flags / AVVMS_JOINT_TORQUE_COMMAND.flags bit 0
N_UNITS = 6
N_JOINTS = 6
MOTOR_CHANNELS = slice(0, 6)  # HIL_ACTUATOR_CONTROLS.controls: motor commands in [-1, 1]
BEVEL_CHANNELS = slice(6, 12)  # bevel angle command beta / pi in [-1, 1]
GPS_FIX_NONE = 0
GPS_FIX_3D = 3
UINT16_UNKNOWN = 65535
INT16_UNKNOWN = 32767  # BATTERY_STATUS.temperature: not measured
EARTH_RADIUS_M = 6378137.0
PLANT_COMPONENT_ID = 1  # plant messages: (system 1, component 1), like PX4's simulators


@dataclass(frozen=True)
class GeodeticOrigin:
    """Home (lat, lon in deg, alt in m AMSL) of the world NED frame; flat-earth conversion."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def to_geodetic(self, p_ned: np.ndarray) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) of a NED point (m) about this origin."""
        lat = self.lat_deg + math.degrees(float(p_ned[0]) / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(float(p_ned[1]) / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return lat, lon, self.alt_m - float(p_ned[2])

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """NED point (m) of a geodetic position; inverse of `to_geodetic`."""
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        east = math.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))
        return np.array([north, east, self.alt_m - alt_m])


@dataclass(frozen=True)
class ImuBaro:
    """HIL_SENSOR content: accel (specific force, m/s^2) and gyro (rad/s) in FRD, mag (gauss) in FRD,
    absolute pressure (Pa), pressure altitude (m, ISA) and temperature (deg C)."""

    accel_frd: np.ndarray
    gyro_frd: np.ndarray
    mag_frd_gauss: np.ndarray
    abs_pressure_pa: float
    pressure_alt_m: float
    temperature_c: float


@dataclass(frozen=True)
class GpsFix:
    """HIL_GPS content. `fix_type` 0 (no fix, e.g. under water) carries no position or velocity."""

    fix_type: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_m_s: np.ndarray
    eph_m: float
    epv_m: float
    satellites: int

    @property
    def has_fix(self) -> bool:
        return self.fix_type >= GPS_FIX_3D


@dataclass(frozen=True)
class GroundTruth:
    """HIL_STATE_QUATERNION content: attitude (body FRD to NED, w, x, y, z), body rates (rad/s), geodetic
    position, NED velocity (m/s), airspeed (m/s) and ideal specific force in FRD (m/s^2).
    On the wire position is quantised to 1e-7 deg (~1 cm) and 1 mm, velocity to 1 cm/s."""

    quat_wxyz: np.ndarray
    rates_frd: np.ndarray
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_m_s: np.ndarray
    airspeed_m_s: float
    specific_force_frd: np.ndarray


@dataclass(frozen=True)
class Odometry:
    """ODOMETRY content (frame MAV_FRAME_LOCAL_NED, child MAV_FRAME_BODY_FRD), float32 on the wire:
    position (m, world NED about the origin = home), attitude (body FRD to NED, w, x, y, z), linear velocity
    (m/s) in body FRD and body rates (rad/s, FRD)."""

    position_ned_m: np.ndarray
    quat_wxyz: np.ndarray
    vel_body_frd_m_s: np.ndarray
    rates_frd: np.ndarray


@dataclass(frozen=True)
class BatteryStatus:
    """BATTERY_STATUS content in SI units. `cell_voltages_v`: one value per cell (terminal voltage / cells);
    `remaining`: state of charge 0..1; NaN where the wire says "unknown" (current -1, remaining -1,
    time_remaining 0, ...). `charge_state`: MAV_BATTERY_CHARGE_STATE."""

    voltage_v: float
    cell_voltages_v: tuple[float, ...]
    current_a: float
    consumed_mah: float
    energy_consumed_j: float
    remaining: float
    time_remaining_s: float
    charge_state: int
    temperature_c: float = math.nan


@dataclass(frozen=True)
class JointState:
    """AVVMS_JOINT_STATE: arm joint encoders (rad, rad/s) and applied torques (N m)."""

    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    effort_n_m: np.ndarray


@dataclass(frozen=True)
class DriveState:
    """AVVMS_DRIVE_STATE: bevel encoders (rad, wrapped to [-pi, pi)), motor speeds (rad/s), thrust (N), role."""

    bevel_rad: np.ndarray
    motor_speed_rad_s: np.ndarray
    thrust_n: np.ndarray
    role: tuple[int, ...]


@dataclass(frozen=True)
class ContactState:
    """AVVMS_CONTACT_STATE: ground normal force per unit (N), contact bit mask, submerged hull fraction."""

    normal_force_n: np.ndarray
    contact_mask: int
    submerged_fraction: float


@dataclass(frozen=True)
class SensorFrame:
    """Everything the plant sends for one lockstep step. `gps` is None on steps without a GPS message,
    `battery` on steps without a BATTERY_STATUS; on the receiving side any part that did not arrive for this
    step is None (except `imu`)."""

    time_usec: int
    imu: ImuBaro
    gps: GpsFix | None
    truth: GroundTruth | None
    joints: JointState | None
    drives: DriveState | None
    contact: ContactState | None
    odometry: Odometry | None = None
    battery: BatteryStatus | None = None


@dataclass(frozen=True)
class ActuatorControls:
    """HIL_ACTUATOR_CONTROLS: motors in [-1, 1] (6), bevel angle commands (rad, in [-pi, pi]) (6).

    `raw` keeps the 16 decoded channels (float32 values) so that a receiver can validate them."""

    time_usec: int
    motor: np.ndarray
    bevel_rad: np.ndarray
    lockstep: bool
    mode: int = 0
    raw: tuple[float, ...] = ()


@dataclass(frozen=True)
class JointTorqueCommand:
    """AVVMS_JOINT_TORQUE_COMMAND: arm joint torques (N m) answering the sensor step `time_usec`."""

    time_usec: int
    torque_n_m: np.ndarray
    lockstep: bool


def _int(value: float, lo: int, hi: int) -> int:
    """Round to an integer field, clipped to its range; non-finite values become 0 (never raises)."""
    if not math.isfinite(value):
        return 0
    return int(min(max(round(value), lo), hi))


def _floats(values: Any, n: int) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float).reshape(n)]


class HilCodec:
    """Packs HIL link messages with one MAVLink 2 sequence counter and parses received bytes robustly.

    Packing the same messages in the same order gives the same bytes (no wall time is read).
    """

    def __init__(self, src_system: int = 1, src_component: int = PLANT_COMPONENT_ID):
        self.mavlink = dialect.load()
        self.mav = self.mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        self.mav.robust_parsing = True  # garbage, bad CRC and unknown ids come back as MAVLink_bad_data

    def pack(self, msg: Any) -> bytes:
        """Bytes of any pymavlink message of the dialect (e.g. a HEARTBEAT), advancing the sequence number."""
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return bytes(data)

    _pack = pack

    def parse(self, data: bytes) -> list[Any]:
        """Messages (and `MAVLink_bad_data` items for what could not be decoded) found in `data`."""
        return self.mav.parse_buffer(data) or []

    def pack_sensor_frame(self, frame: SensorFrame) -> bytes:
        """All messages of one step, HIL_SENSOR last (see the module docstring for the order)."""
        m, t = self.mavlink, frame.time_usec
        out = []
        if frame.truth is not None:
            g = frame.truth
            lat, lon, alt = g.lat_deg, g.lon_deg, g.alt_m
            v, a = np.asarray(g.vel_ned_m_s) * 100.0, np.asarray(g.specific_force_frd) / 9.80665 * 1000.0
            out.append(m.MAVLink_hil_state_quaternion_message(
                t, _floats(g.quat_wxyz, 4), *_floats(g.rates_frd, 3),
                _int(lat * 1e7, -2**31, 2**31 - 1), _int(lon * 1e7, -2**31, 2**31 - 1),
                _int(alt * 1000.0, -2**31, 2**31 - 1), *(_int(x, -32768, 32767) for x in v),
                _int(g.airspeed_m_s * 100.0, 0, 65534), _int(g.airspeed_m_s * 100.0, 0, 65534),
                *(_int(x, -32768, 32767) for x in a)))
        if frame.odometry is not None:
            o = frame.odometry
            unknown = [math.nan] + [0.0] * 20  # covariances not provided (MAVLink: NaN in the first element)
            out.append(m.MAVLink_odometry_message(
                t, m.MAV_FRAME_LOCAL_NED, m.MAV_FRAME_BODY_FRD, *_floats(o.position_ned_m, 3), _floats(o.quat_wxyz, 4),
                *_floats(o.vel_body_frd_m_s, 3), *_floats(o.rates_frd, 3), unknown, unknown, 0,
                m.MAV_ESTIMATOR_TYPE_NAIVE, 100))
        if frame.joints is not None:
            j = frame.joints
            out.append(m.MAVLink_avvms_joint_state_message(
                t, _floats(j.position_rad, N_JOINTS), _floats(j.velocity_rad_s, N_JOINTS),
                _floats(j.effort_n_m, N_JOINTS)))
        if frame.drives is not None:
            d = frame.drives
            out.append(m.MAVLink_avvms_drive_state_message(
                t, _floats(d.bevel_rad, N_UNITS), _floats(d.motor_speed_rad_s, N_UNITS), _floats(d.thrust_n, N_UNITS),
                [_int(r, 0, 255) for r in d.role]))
        if frame.contact is not None:
            c = frame.contact
            out.append(m.MAVLink_avvms_contact_state_message(
                t, _floats(c.normal_force_n, N_UNITS), _int(c.contact_mask, 0, 255), float(c.submerged_fraction)))
        if frame.battery is not None:
            out.append(self._battery_message(frame.battery))
        if frame.gps is not None:
            out.append(self._gps_message(t, frame.gps))
        s = frame.imu
        out.append(m.MAVLink_hil_sensor_message(
            t, *_floats(s.accel_frd, 3), *_floats(s.gyro_frd, 3), *_floats(s.mag_frd_gauss, 3),
            float(s.abs_pressure_pa) / 100.0, 0.0, float(s.pressure_alt_m), float(s.temperature_c), FIELDS_ALL, 0))
        return b"".join(self._pack(msg) for msg in out)

    def _gps_message(self, t: int, g: GpsFix) -> Any:
        m = self.mavlink
        if not g.has_fix:
            return m.MAVLink_hil_gps_message(t, g.fix_type, 0, 0, 0, UINT16_UNKNOWN, UINT16_UNKNOWN, UINT16_UNKNOWN,
                                             0, 0, 0, UINT16_UNKNOWN, _int(g.satellites, 0, 255), 0, 0)
        vn, ve, vd = (float(x) for x in np.asarray(g.vel_ned_m_s, dtype=float))
        speed = math.hypot(vn, ve)
        cog = _int(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0, 0, 35999) if speed > 0.05 else UINT16_UNKNOWN
        return m.MAVLink_hil_gps_message(
            t, g.fix_type, _int(g.lat_deg * 1e7, -2**31, 2**31 - 1), _int(g.lon_deg * 1e7, -2**31, 2**31 - 1),
            _int(g.alt_m * 1000.0, -2**31, 2**31 - 1), _int(g.eph_m * 100.0, 0, 65534),
            _int(g.epv_m * 100.0, 0, 65534), _int(speed * 100.0, 0, 65534), _int(vn * 100.0, -32768, 32767),
            _int(ve * 100.0, -32768, 32767), _int(vd * 100.0, -32768, 32767), cog, _int(g.satellites, 0, 255), 0, 0)

    def _battery_message(self, b: BatteryStatus) -> Any:
        """BATTERY_STATUS: cells in mV (UINT16_MAX for unused), cA, mAh, hJ, %, s; unknown values as MAVLink says."""
        m = self.mavlink
        cells = [_int(v * 1000.0, 0, 65534) for v in b.cell_voltages_v[:10]]
        cells += [UINT16_UNKNOWN] * (10 - len(cells))
        current = _int(b.current_a * 100.0, 0, 32767) if math.isfinite(b.current_a) else -1
        consumed = _int(b.consumed_mah, 0, 2**31 - 1) if math.isfinite(b.consumed_mah) else -1
        energy = _int(b.energy_consumed_j / 100.0, 0, 2**31 - 1) if math.isfinite(b.energy_consumed_j) else -1
        remaining = _int(b.remaining * 100.0, 0, 100) if math.isfinite(b.remaining) else -1
        left = _int(b.time_remaining_s, 1, 2**31 - 1) if math.isfinite(b.time_remaining_s) else 0
        temperature = _int(b.temperature_c * 100.0, -32767, 32766) if math.isfinite(b.temperature_c) else INT16_UNKNOWN
        return m.MAVLink_battery_status_message(
            0, m.MAV_BATTERY_FUNCTION_ALL, m.MAV_BATTERY_TYPE_LIPO, temperature, cells, current, consumed, energy,
            remaining, left, _int(b.charge_state, 0, 255), [0, 0, 0, 0], m.MAV_BATTERY_MODE_UNKNOWN, 0)

    def pack_actuator_controls(self, ctrl: ActuatorControls) -> bytes:
        """HIL_ACTUATOR_CONTROLS: channels 0-5 motors, 6-11 bevel / pi, flags bit 0 = lockstep."""
        controls = _floats(ctrl.motor, N_UNITS) + [b / math.pi for b in _floats(ctrl.bevel_rad, N_UNITS)] + [0.0] * 4
        return self._pack(self.mavlink.MAVLink_hil_actuator_controls_message(
            ctrl.time_usec, controls, ctrl.mode, LOCKSTEP_FLAG if ctrl.lockstep else 0))

    def pack_joint_torque(self, cmd: JointTorqueCommand) -> bytes:
        return self._pack(self.mavlink.MAVLink_avvms_joint_torque_command_message(
            cmd.time_usec, _floats(cmd.torque_n_m, N_JOINTS), LOCKSTEP_FLAG if cmd.lockstep else 0))

    def pack_step_answer(self, time_usec: int, motor: np.ndarray, bevel_rad: np.ndarray,
                         joint_torque_n_m: np.ndarray | None = None) -> bytes:
        """The autopilot's lockstep answer to the sensor step `time_usec`: AVVMS_JOINT_TORQUE_COMMAND (if torques
        are given; once sent, the plant waits for one every step) then HIL_ACTUATOR_CONTROLS, both flagged."""
        data = b""
        if joint_torque_n_m is not None:
            data = self.pack_joint_torque(JointTorqueCommand(time_usec, np.asarray(joint_torque_n_m, float), True))
        return data + self.pack_actuator_controls(ActuatorControls(time_usec, np.asarray(motor, float),
                                                                   np.asarray(bevel_rad, float), True))

    def pack_statustext(self, text: str, severity: int = 3) -> bytes:
        """STATUSTEXT (default severity 3 = MAV_SEVERITY_ERROR), text cut to 50 characters."""
        return self._pack(self.mavlink.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))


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

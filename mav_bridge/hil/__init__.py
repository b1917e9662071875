"""HIL link messages (PX4 simulator-MAVLink protocol + AVVMS dialect): pure pack/unpack helpers.

Both ends import this package; it holds no sockets and no physics. Modules: `geodesy` (flat-earth
NED <-> geodetic), `messages` (dataclasses and wire constants), `wire` (MAVLink 2 framing and parsing of the HIL
messages with precompiled structs), `encode` (`HilCodec`), `decode` (the `*_from_msg` decoders and
`SensorFrameAssembler`). This module re-exports their public names.

Plant side (sitl): build a `SensorFrame` per lockstep step and `HilCodec.pack_sensor_frame` it; `HilCodec.parse_hil`
the autopilot's replies (the `*_from_msg` decoders give the same values as dataclasses).
Autopilot side: feed received messages (`HilCodec.parse_hil`) to `SensorFrameAssembler.add`, which returns a
`SensorFrame` when the step is complete; answer with `HilCodec.pack_step_answer` (joint torques, optional, then
actuators).

Per step the plant sends, in this order (HIL_SENSOR last: it closes the step):
HIL_STATE_QUATERNION (ground truth), ODOMETRY (float ground truth, world-origin NED), AVVMS_JOINT_STATE,
AVVMS_DRIVE_STATE, AVVMS_CONTACT_STATE (ground truth), BATTERY_STATUS (only on battery steps), HIL_GPS
(only on GPS steps), ESC_STATUS x 2 (ESC steps), VISION_POSITION_DELTA + DISTANCE_SENSOR (the DVL, on DVL
steps), GPS_INPUT gps_id 1 (the acoustic fix, when one arrives), HIL_SENSOR. The three ground-truth
messages (and the true thrust in AVVMS_DRIVE_STATE) only with `avvms sitl --truth-link` (docs/hil.md §6).
Every message carries the step's sim time `time_usec` (DISTANCE_SENSOR its time_boot_ms) except
BATTERY_STATUS, which has no time field, and GPS_INPUT, stamped with its measurement time: both belong to
the next HIL_SENSOR.
A frame whose `time_usec` equals the previous one is a re-send (the plant has not stepped): answer it
again with the same command. Replies must carry the `time_usec` of the step they answer.

Units on the wire follow PX4 (docs/hil.md §2): pressure hPa, mag gauss, lat/lon degE7,
alt mm AMSL, eph/epv cm, velocities cm/s, ground-truth acceleration mG, quaternion w, x, y, z.
The dataclasses here use SI units (Pa, m, m/s, rad) and frames NED (world) / FRD (body).
"""

from mav_bridge.hil.decode import (
    SensorFrameAssembler,
    actuator_controls_from_msg,
    fault_injection_from_msg,
    joint_torque_from_msg,
)
from mav_bridge.hil.encode import HIL_MESSAGES, HilCodec
from mav_bridge.hil.geodesy import EARTH_RADIUS_M, GeodeticOrigin
from mav_bridge.hil.messages import (
    BEVEL_CHANNELS,
    FIELDS_ACCEL,
    FIELDS_ALL,
    FIELDS_BARO,
    FIELDS_GYRO,
    FIELDS_MAG,
    GPS_FIX_3D,
    GPS_FIX_NONE,
    INT16_UNKNOWN,
    LOCKSTEP_FLAG,
    MOTOR_CHANNELS,
    N_JOINTS,
    N_UNITS,
    PLANT_COMPONENT_ID,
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
from mav_bridge.hil.wire import HilMessage

__all__ = [
    "BEVEL_CHANNELS", "EARTH_RADIUS_M", "FIELDS_ACCEL", "FIELDS_ALL", "FIELDS_BARO", "FIELDS_GYRO", "FIELDS_MAG",
    "GPS_FIX_3D", "GPS_FIX_NONE", "HIL_MESSAGES", "INT16_UNKNOWN", "LOCKSTEP_FLAG", "MOTOR_CHANNELS", "N_JOINTS",
    "N_UNITS", "PLANT_COMPONENT_ID", "UINT16_UNKNOWN", "AcousticFix", "ActuatorControls", "BatteryStatus",
    "ContactState", "DriveState", "DvlReading", "EscTelemetry", "FaultInjection", "GeodeticOrigin", "GpsFix",
    "GroundTruth", "HilCodec", "HilMessage", "ImuBaro", "JointState", "JointTorqueCommand", "Odometry",
    "SensorFrame", "SensorFrameAssembler", "actuator_controls_from_msg", "fault_injection_from_msg",
    "joint_torque_from_msg",
]

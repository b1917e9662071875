"""HIL link message contents as dataclasses in SI units, frames NED (world) / FRD (body), and the wire constants.

The wire units (PX4 conventions) are converted in `encode` and `decode`; nothing here touches bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
PLANT_COMPONENT_ID = 1  # plant messages: (system 1, component 1), like PX4's simulators


@dataclass(frozen=True)
class ImuBaro:
    """HIL_SENSOR content: accel (specific force, m/s^2) and gyro (rad/s) in FRD, mag (gauss) in FRD,
    absolute pressure (Pa), pressure altitude (m, ISA) and temperature (deg C); `fields_updated`: the FIELDS_*
    groups that carry a reading (a sensor switched off by a failure injection clears its group, docs/hil.md §7)."""

    accel_frd: np.ndarray
    gyro_frd: np.ndarray
    mag_frd_gauss: np.ndarray
    abs_pressure_pa: float
    pressure_alt_m: float
    temperature_c: float
    fields_updated: int = FIELDS_ALL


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
class DvlReading:
    """Doppler velocity log (BlueOS / ArduSub convention: VISION_POSITION_DELTA + a downward DISTANCE_SENSOR).

    `velocity_frd_m_s`: velocity of the transducer relative to the bottom, body FRD (m/s; on the wire the
    displacement position_delta = v dt over `time_delta_usec`), NaN without bottom lock; `altitude_m`: range to
    the bottom along body +z (m), NaN out of range; `confidence` 0..1 (0 = no bottom lock)."""

    time_delta_usec: int
    velocity_frd_m_s: np.ndarray
    altitude_m: float
    confidence: float

    @property
    def valid(self) -> bool:
        return self.confidence > 0.0 and bool(np.all(np.isfinite(self.velocity_frd_m_s)))


@dataclass(frozen=True)
class AcousticFix:
    """USBL-like acoustic position fix (Water Linked UGPS convention: GPS_INPUT with gps_id 1).

    The geodetic position of the vehicle (body origin) as measured at sim time `measured_usec`; it arrives
    `latency` later, in the frame of a later step. 1-sigma accuracies in m."""

    measured_usec: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    horiz_accuracy_m: float
    vert_accuracy_m: float


@dataclass(frozen=True)
class EscTelemetry:
    """ESC_STATUS (index 0: motors 0-3, index 4: motors 4-5): motor speeds (rad/s, signed by the spin direction),
    per-ESC voltage (V) and current (A)."""

    motor_speed_rad_s: np.ndarray
    voltage_v: np.ndarray
    current_a: np.ndarray


@dataclass(frozen=True)
class SensorFrame:
    """Everything the plant sends for one lockstep step. `gps` is None on steps without a GPS message,
    `battery` on steps without a BATTERY_STATUS, `dvl` on steps without a DVL ping, `acoustic` on steps
    without an acoustic fix arriving. `truth`, `odometry` and `contact` are ground truth: only with
    `avvms sitl --truth-link`. On the receiving side any part that did not arrive for this step is None
    (except `imu`)."""

    time_usec: int
    imu: ImuBaro
    gps: GpsFix | None
    truth: GroundTruth | None
    joints: JointState | None
    drives: DriveState | None
    contact: ContactState | None
    odometry: Odometry | None = None
    battery: BatteryStatus | None = None
    dvl: DvlReading | None = None
    acoustic: AcousticFix | None = None
    esc: EscTelemetry | None = None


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
class FaultInjection:
    """AVVMS_FAULT_INJECT: a failure the autopilot forwards to the plant (from MAV_CMD_INJECT_FAILURE).

    `failure_unit` / `failure_type`: MAVLink's FAILURE_UNIT / FAILURE_TYPE values; `instance` 1-based (drive unit
    1..6), 0 = every instance; `value`: the thrust fraction (0..1) a FAILURE_TYPE_WRONG motor still gives, NaN
    otherwise. `time_usec`: vehicle time of the command."""

    time_usec: int
    failure_unit: int
    failure_type: int
    instance: int
    value: float = math.nan


@dataclass(frozen=True)
class JointTorqueCommand:
    """AVVMS_JOINT_TORQUE_COMMAND: arm joint torques (N m) answering the sensor step `time_usec`."""

    time_usec: int
    torque_n_m: np.ndarray
    lockstep: bool

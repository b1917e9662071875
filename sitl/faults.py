"""Failure injection on the plant: the faults in effect and how they change actuators and sensors (docs/hil.md §7).

The HIL server validates each AVVMS_FAULT_INJECT (`mav_bridge.hil.faults.fault_refusal`) and queues the accepted
ones here (`PlantFaults.queue`); the stepper applies the queue at the start of the next step it takes
(`PlantFaults.apply_queued`: the step from t_s to t_s + one period), logs each change of state to the fault log
(`FaultLog`, `faults.csv` beside the truth log) and from then on passes the commands (`commands`) and the sensor
frames (`sensor_frame`) through the faults in effect. With none queued or in effect (`engaged` False) it calls
neither: a run without faults computes and draws exactly what it did before.

- Motor OFF: speed setpoint 0 (rotor / thruster roles: the speed decays with the motor lag, thrust and drag
  torque with it); a wheel-role motor OFF rolls free: its speed setpoint is the hub's rolling speed at the start
  of each step (no traction beyond rolling resistance and the slip transient).
- Motor WRONG: the motor reaches sqrt(f) of the speed its command asks for, f = `degraded_fraction(value)`:
  thrust and drag torque (~ omega^2) are f of what the command gives; a wheel rolls at sqrt(f) of its commanded
  speed.
- Servo STUCK / OFF: the bevel command is the angle the bevel had when the fault was applied (worm gear: it holds).
- GPS OFF / VIO (DVL) OFF: their messages are not sent.
- GYRO, ACCEL, MAG, BARO: OFF = the group's HIL_SENSOR fields 0 and its fields_updated bits cleared; STUCK = the
  first reading after the fault is applied, repeated; GARBAGE = uniform draws over `GARBAGE_RANGES` from the
  plant's own fault generator (a child stream of the seed none of the other models use).
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from autopilot.vehicle.domains import DriveRole
from mav_bridge import dialect
from mav_bridge.hil import FIELDS_ACCEL, FIELDS_BARO, FIELDS_GYRO, FIELDS_MAG, N_UNITS, SensorFrame
from mav_bridge.hil.faults import TYPE_NAMES, UNIT_NAMES, degraded_fraction, instances
from mav_bridge.hil.messages import FaultInjection, ImuBaro
from sitl.sensors.baro import isa_altitude_m

log = logging.getLogger(__name__)

_m = dialect.load()
OK, OFF, STUCK, GARBAGE, WRONG = (_m.FAILURE_TYPE_OK, _m.FAILURE_TYPE_OFF, _m.FAILURE_TYPE_STUCK,
                                  _m.FAILURE_TYPE_GARBAGE, _m.FAILURE_TYPE_WRONG)
MOTOR, SERVO = _m.FAILURE_UNIT_SYSTEM_MOTOR, _m.FAILURE_UNIT_SYSTEM_SERVO
GPS, VIO = _m.FAILURE_UNIT_SENSOR_GPS, _m.FAILURE_UNIT_SENSOR_VIO
GYRO, ACCEL, MAG, BARO = (_m.FAILURE_UNIT_SENSOR_GYRO, _m.FAILURE_UNIT_SENSOR_ACCEL, _m.FAILURE_UNIT_SENSOR_MAG,
                          _m.FAILURE_UNIT_SENSOR_BARO)
_WHEEL = int(DriveRole.WHEEL)

IMU_FIELDS = {GYRO: ("gyro_frd",), ACCEL: ("accel_frd",), MAG: ("mag_frd_gauss",),
              BARO: ("abs_pressure_pa", "pressure_alt_m", "temperature_c")}
"""The ImuBaro fields of each HIL_SENSOR sensor."""
IMU_FIELD_BITS = {GYRO: FIELDS_GYRO, ACCEL: FIELDS_ACCEL, MAG: FIELDS_MAG, BARO: FIELDS_BARO}
GARBAGE_RANGES = {"gyro_frd": (-6.0, 6.0), "accel_frd": (-40.0, 40.0), "mag_frd_gauss": (-1.0, 1.0),
                  "abs_pressure_pa": (30_000.0, 300_000.0), "temperature_c": (-20.0, 60.0)}
"""GARBAGE readings: uniform per axis over these (lo, hi) (rad/s, m/s^2, gauss, Pa, deg C): what the sensor could
read (a MEMS gyro's +-350 deg/s, +-4 g, +-1 gauss, 9 km altitude to 20 m depth) but unrelated to the motion.
The pressure altitude is the ISA altitude of the drawn pressure (`sitl.sensors.baro.isa_altitude_m`)."""

FAULT_LOG_NAME = "faults.csv"
FAULT_COLUMNS = ("t_s", "unit", "type", "instance", "value", "unit_name", "type_name")


@dataclass(frozen=True)
class AppliedFault:
    """One row of the fault log: at vehicle time `t_s` (s, the start of the step it acts in) unit `unit`
    instance `instance` (1-based; sensors 1) took failure type `failure_type` (OK = cleared) with `value` (the
    thrust fraction of a degraded motor as applied, NaN otherwise)."""

    t_s: float
    unit: int
    failure_type: int
    instance: int
    value: float = math.nan


class FaultLog:
    """The plant's fault log: `faults.csv` (FAULT_COLUMNS), one row per change of a unit's fault state, flushed at
    once (a row is rare and a test reads it while the plant runs). The file is created with the first row: a run
    without faults writes none."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._file: TextIO | None = None
        self._closed = False

    def write(self, row: AppliedFault) -> None:
        """Append `row` (a failing disk is logged and stops the fault log, never the plant)."""
        if self._closed:
            return
        line = (f"{row.t_s!r},{row.unit},{row.failure_type},{row.instance},{row.value!r},"
                f"{UNIT_NAMES.get(row.unit, row.unit)},{TYPE_NAMES.get(row.failure_type, row.failure_type)}\n")
        try:
            if self._file is None:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._file = self.path.open("w", newline="")
                self._file.write(",".join(FAULT_COLUMNS) + "\n")
            self._file.write(line)
            self._file.flush()
        except OSError as exc:
            log.error("fault log %s: write failed (%s); fault log stopped", self.path, exc)
            self.close()

    def close(self) -> None:
        """Close the file (idempotent); later rows are dropped."""
        self._closed = True
        if self._file is not None:
            try:
                self._file.close()
            except OSError:
                pass


def read_fault_log(path: str | Path) -> list[AppliedFault]:
    """The rows of a fault log (a torn last line of a killed plant is skipped); none if the file does not exist
    (no fault was applied)."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows or tuple(rows[0]) != FAULT_COLUMNS:
        raise ValueError(f"{path}: not a fault log (columns {FAULT_COLUMNS})")
    out = []
    for row in rows[1:]:
        if len(row) == len(FAULT_COLUMNS):
            try:
                out.append(AppliedFault(float(row[0]), int(row[1]), int(row[2]), int(row[3]), float(row[4])))
            except ValueError:
                continue
    return out


@dataclass(frozen=True)
class WheelGeometry:
    """What a free-rolling (OFF) wheel-role motor needs: unit centres (6, 3) body FRD (m), wheel radius (m) and
    the wheel's speed at command 1 (rad/s)."""

    positions_m: np.ndarray
    wheel_radius_m: float
    wheel_max_speed_rad_s: float


class PlantFaults:
    """The faults in effect on one plant (see the module docstring). Flags: `engaged` = an injection queued or a
    fault in effect (the stepper's one test per step), `actuating` / `sensing` = a drive / sensor fault in effect."""

    def __init__(self, rng: np.random.Generator, wheels: WheelGeometry, log_file: FaultLog | None = None):
        self._rng, self._wheels, self.log_file = rng, wheels, log_file
        self._queue: list[FaultInjection] = []
        self.state: dict[tuple[int, int], tuple[int, float]] = {}  # (unit, instance 1..n) -> (type, value)
        self._motor_gain: list[float] = [1.0] * N_UNITS  # speed command factor: 0 OFF, sqrt(f) WRONG
        self._motor_off: list[bool] = [False] * N_UNITS
        self._servo_hold: dict[int, float] = {}  # unit index -> the bevel angle it holds (rad)
        self._stuck: dict[int, tuple] = {}  # sensor unit -> its frozen ImuBaro field values (None: not read yet)
        self.engaged = False
        self.actuating = False  # a motor or servo fault in effect
        self.sensing = False  # a sensor fault in effect

    # -- state changes -----------------------------------------------------------------------------------
    def queue(self, fault: FaultInjection) -> None:
        """Keep an accepted injection (validated by `fault_refusal`) for the next step taken."""
        self._queue.append(fault)
        self.engaged = True

    @property
    def queued(self) -> bool:
        return bool(self._queue)

    def apply_queued(self, time_usec: int, beta_rad: Sequence[float]) -> None:
        """Apply the queued injections at the start of the step from `time_usec` (us); `beta_rad` = the bevel
        angles now (rad), which a stuck servo holds."""
        queue, self._queue = self._queue, []
        for fault in queue:
            for instance in self._instances(fault):
                self._set(time_usec, fault.failure_unit, instance, fault.failure_type, fault.value, beta_rad)
        self._derive()

    @staticmethod
    def _instances(fault: FaultInjection) -> range:
        n = instances(fault.failure_unit)
        return range(1, n + 1) if fault.instance == 0 else range(fault.instance, fault.instance + 1)

    def _set(self, time_usec: int, unit: int, instance: int, failure_type: int, value: float,
             beta_rad: Sequence[float]) -> None:
        """One unit instance to `failure_type` (OK: cleared); an unchanged state is not re-applied (a stuck sensor
        or servo keeps what it froze)."""
        key = (unit, instance)
        applied = degraded_fraction(value) if failure_type == WRONG else math.nan
        old = self.state.get(key, (OK, math.nan))
        if old[0] == failure_type and (old[1] == applied or math.isnan(old[1]) and math.isnan(applied)):
            return
        if failure_type == OK:
            del self.state[key]
        else:
            self.state[key] = (failure_type, applied)
        if unit == SERVO:
            if failure_type == OK:
                self._servo_hold.pop(instance - 1, None)
            else:
                self._servo_hold[instance - 1] = float(beta_rad[instance - 1])
        elif unit in IMU_FIELDS:
            self._stuck.pop(unit, None)
            if failure_type == STUCK:
                self._stuck[unit] = None
        row = AppliedFault(time_usec / 1e6, unit, failure_type, instance, applied)
        log.info("fault %s %s instance %d%s at t=%.3f s", UNIT_NAMES[unit], TYPE_NAMES[failure_type], instance,
                 f" (thrust fraction {applied:g})" if failure_type == WRONG else "", row.t_s)
        if self.log_file is not None:
            self.log_file.write(row)

    def _derive(self) -> None:
        """The per-step views of `state`: motor gains, flags."""
        self._motor_gain, self._motor_off = [1.0] * N_UNITS, [False] * N_UNITS
        for (unit, instance), (failure_type, value) in self.state.items():
            if unit == MOTOR:
                self._motor_gain[instance - 1] = math.sqrt(value) if failure_type == WRONG else 0.0
                self._motor_off[instance - 1] = failure_type == OFF
        self.actuating = any(unit in (MOTOR, SERVO) for unit, _ in self.state)
        self.sensing = any(unit not in (MOTOR, SERVO) for unit, _ in self.state)
        self.engaged = bool(self.state)

    # -- actuators ---------------------------------------------------------------------------------------
    def commands(self, motor: Sequence[float], bevel_rad: Sequence[float], v_body: Sequence[float],
                 axes_frd: np.ndarray, roles: Sequence[int]) -> tuple[list[float], list[float]]:
        """The motor commands ([-1, 1]) and bevel commands (rad) the faulty drives follow, from the commanded ones;
        `v_body` = base twist [v; w] (FRD, m/s, rad/s), `axes_frd` the unit axes (6, 3) and `roles` the unit roles
        now (a free-rolling wheel's setpoint)."""
        motor = [u * g for u, g in zip(motor, self._motor_gain, strict=True)]
        for i in (i for i, off in enumerate(self._motor_off) if off and roles[i] == _WHEEL):
            motor[i] = self._rolling_command(i, v_body, axes_frd[i])
        bevel = list(bevel_rad)
        for i, held in self._servo_hold.items():
            bevel[i] = held
        return motor, bevel

    def _rolling_command(self, i: int, v_body: Sequence[float], axis: np.ndarray) -> float:
        """The command whose wheel speed is the hub's rolling speed: (v + w x r_i) . e_roll / (r_w omega_max),
        e_roll = body x without its component along the unit axis (sitl.contact.GroundContact.frames, before the
        ground-plane projection)."""
        w = self._wheels
        rx, ry, rz = w.positions_m[i].tolist()
        vx, vy, vz, wx, wy, wz = list(v_body[:6])
        hub = (vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx)
        ax, ay, az = axis.tolist()
        roll = (1.0 - ax * ax, -ax * ay, -ax * az)
        norm = math.sqrt(roll[0] ** 2 + roll[1] ** 2 + roll[2] ** 2)
        if norm < 1e-6:
            return 0.0
        speed = (hub[0] * roll[0] + hub[1] * roll[1] + hub[2] * roll[2]) / norm / w.wheel_radius_m
        return min(max(speed / w.wheel_max_speed_rad_s, -1.0), 1.0)

    # -- sensors -----------------------------------------------------------------------------------------
    def sensor_frame(self, frame: SensorFrame) -> SensorFrame:
        """`frame` as the faulty sensors give it."""
        gps, dvl, imu = frame.gps, frame.dvl, frame.imu
        fields = dataclasses.asdict(imu) if any(unit in IMU_FIELDS for unit, _ in self.state) else None
        for (unit, _), (failure_type, _) in self.state.items():
            if unit == GPS:
                gps = None
            elif unit == VIO:
                dvl = None
            elif unit in IMU_FIELDS:
                self._sensor_fault(unit, failure_type, fields)
        if fields is not None:
            imu = ImuBaro(**fields)
        return dataclasses.replace(frame, gps=gps, dvl=dvl, imu=imu)

    def _sensor_fault(self, unit: int, failure_type: int, fields: dict) -> None:
        """Rewrite the ImuBaro `fields` (a dict) of sensor `unit` for its `failure_type`."""
        names = IMU_FIELDS[unit]
        if failure_type == OFF:
            for name in names:
                fields[name] = np.zeros(3) if isinstance(fields[name], np.ndarray) else 0.0
            fields["fields_updated"] &= ~IMU_FIELD_BITS[unit]
        elif failure_type == STUCK:
            if self._stuck[unit] is None:
                self._stuck[unit] = tuple(np.copy(fields[name]) for name in names)
            for name, value in zip(names, self._stuck[unit], strict=True):
                fields[name] = np.copy(value)
        elif failure_type == GARBAGE:
            for name in names:
                if name == "pressure_alt_m":
                    fields[name] = isa_altitude_m(fields["abs_pressure_pa"])
                    continue
                lo, hi = GARBAGE_RANGES[name]
                n = 3 if isinstance(fields[name], np.ndarray) else None
                fields[name] = self._rng.uniform(lo, hi, n) if n else float(self._rng.uniform(lo, hi))

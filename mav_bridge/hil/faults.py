"""The failure injections this vehicle supports: one table both ends of the HIL link read (docs/hil.md §7).

MAV_CMD_INJECT_FAILURE carries PX4's FAILURE_UNIT / FAILURE_TYPE and an instance (0 = every instance). The
autopilot refuses what `fault_refusal` names (COMMAND_ACK UNSUPPORTED / DENIED with the reason); the plant applies
only what it accepts. Drive units are instances 1..6 of FAILURE_UNIT_SYSTEM_MOTOR (the motor) and
FAILURE_UNIT_SYSTEM_SERVO (the bevel servo); the DVL is FAILURE_UNIT_SENSOR_VIO (it arrives as VISION_POSITION_DELTA,
the visual-odometry message ArduSub uses for it); every other sensor has one instance (0 or 1).
"""

from __future__ import annotations

import math
from types import MappingProxyType

from mav_bridge import dialect
from mav_bridge.hil.messages import N_UNITS

_m = dialect.load()
_SENSOR_TYPES = frozenset({_m.FAILURE_TYPE_OK, _m.FAILURE_TYPE_OFF, _m.FAILURE_TYPE_STUCK, _m.FAILURE_TYPE_GARBAGE})

SUPPORTED_FAULTS = MappingProxyType({
    _m.FAILURE_UNIT_SENSOR_GYRO: _SENSOR_TYPES,
    _m.FAILURE_UNIT_SENSOR_ACCEL: _SENSOR_TYPES,
    _m.FAILURE_UNIT_SENSOR_MAG: _SENSOR_TYPES,
    _m.FAILURE_UNIT_SENSOR_BARO: _SENSOR_TYPES,
    _m.FAILURE_UNIT_SENSOR_GPS: frozenset({_m.FAILURE_TYPE_OK, _m.FAILURE_TYPE_OFF}),
    _m.FAILURE_UNIT_SENSOR_VIO: frozenset({_m.FAILURE_TYPE_OK, _m.FAILURE_TYPE_OFF}),
    _m.FAILURE_UNIT_SYSTEM_MOTOR: frozenset({_m.FAILURE_TYPE_OK, _m.FAILURE_TYPE_OFF, _m.FAILURE_TYPE_WRONG}),
    _m.FAILURE_UNIT_SYSTEM_SERVO: frozenset({_m.FAILURE_TYPE_OK, _m.FAILURE_TYPE_OFF, _m.FAILURE_TYPE_STUCK}),
})
"""FAILURE_UNIT -> the FAILURE_TYPEs it takes. Motor WRONG = degraded thrust (the fraction in `value`); servo OFF =
unpowered, which for a worm-geared bevel servo is STUCK (it holds its angle)."""

DRIVE_UNIT_FAULTS = frozenset({_m.FAILURE_UNIT_SYSTEM_MOTOR, _m.FAILURE_UNIT_SYSTEM_SERVO})
DEFAULT_DEGRADED_THRUST_FRACTION = 0.5  # motor FAILURE_TYPE_WRONG without a finite fraction in (0, 1)


def _names(prefix: str) -> dict[int, str]:
    return {v: k.removeprefix(prefix) for k, v in vars(_m).items() if k.startswith(prefix) and isinstance(v, int)}


UNIT_NAMES = MappingProxyType(_names("FAILURE_UNIT_"))
TYPE_NAMES = MappingProxyType(_names("FAILURE_TYPE_"))


def instances(unit: int) -> int:
    """How many instances `unit` has (drive units: one per unit; sensors: one)."""
    return N_UNITS if unit in DRIVE_UNIT_FAULTS else 1


def fault_refusal(unit: int, failure_type: int, instance: int) -> str | None:
    """Why (unit, type, instance) cannot be injected, or None when it can. Instance 0 = every instance."""
    if unit not in SUPPORTED_FAULTS:
        return f"failure unit {unit} ({UNIT_NAMES.get(unit, 'unknown')}) not supported"
    if failure_type not in SUPPORTED_FAULTS[unit]:
        return (f"failure type {TYPE_NAMES.get(failure_type, failure_type)} not supported for "
                f"{UNIT_NAMES[unit]}")
    if not 0 <= instance <= instances(unit):
        return f"{UNIT_NAMES[unit]} instance {instance} outside 0..{instances(unit)}"
    return None


def degraded_fraction(value: float) -> float:
    """The thrust fraction of a degraded (FAILURE_TYPE_WRONG) motor: `value` if finite in [0, 1), else the
    default."""
    return value if math.isfinite(value) and 0.0 <= value < 1.0 else DEFAULT_DEGRADED_THRUST_FRACTION

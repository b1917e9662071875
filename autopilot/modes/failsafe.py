"""Failsafe triggers in VEHICLE time: GCS heartbeat loss, offboard setpoint loss, low battery, a failed motor or
servo, a failed navigation sensor (docs/faults.md §4).

Every timer compares vehicle times (sensor timestamps), so a failsafe fires after the same vehicle
seconds at any speed factor. The monitor only decides; the GCS server announces (STATUSTEXT) and the
commander acts. Actions are parameters (`NAV_DLL_ACT`, `COM_OBL_ACT`, `COM_LOW_BAT_ACT`, `COM_ACT_FAIL_ACT`,
`COM_NAV_FAIL_ACT`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum, IntEnum
from typing import Protocol

from autopilot.estimation.base import ACCEL, BARO, DVL, GPS, GYRO, MAG, MOTOR, SERVO, Failure
from autopilot.modes.navigation import Domain

_NAV_SENSORS_SURFACE = frozenset({GYRO, ACCEL, MAG, BARO, GPS})
_NAV_SENSORS_SWIM = frozenset({GYRO, ACCEL, MAG, BARO, DVL})


class FailsafeAction(IntEnum):
    """What to do when a failsafe fires (parameter values)."""

    WARN = 0
    HOLD = 1
    RTL = 2
    LAND = 3


class FailsafeKind(Enum):
    GCS_LOSS = "GCS link lost"
    OFFBOARD_LOSS = "offboard setpoints lost"
    BATTERY_LOW = "battery low"
    BATTERY_CRITICAL = "battery critical"
    ACTUATOR_FAILURE = "actuator failure"
    NAV_SENSOR_FAILURE = "navigation sensor failure"


@dataclass(frozen=True)
class FailsafeSettings:
    """Timeouts (s, vehicle time), battery thresholds (fraction 0..1) and actions."""

    gcs_loss_timeout_s: float = 10.0
    gcs_loss_action: FailsafeAction = FailsafeAction.RTL
    offboard_loss_timeout_s: float = 1.0
    offboard_loss_action: FailsafeAction = FailsafeAction.HOLD
    battery_low_fraction: float = 0.15
    battery_critical_fraction: float = 0.07
    battery_action: FailsafeAction = FailsafeAction.RTL
    actuator_failure_action: FailsafeAction = FailsafeAction.WARN
    nav_failure_action: FailsafeAction = FailsafeAction.LAND


class ParamReader(Protocol):
    """Anything that reads a parameter value by name (the `ParamStore`)."""

    def get(self, name: str) -> float: ...


def failsafe_settings(params: ParamReader) -> FailsafeSettings:
    """The failsafe parameters as `FailsafeSettings` (timeouts in vehicle seconds)."""
    return FailsafeSettings(
        gcs_loss_timeout_s=params.get("COM_DL_LOSS_T"), gcs_loss_action=FailsafeAction(int(params.get("NAV_DLL_ACT"))),
        offboard_loss_timeout_s=params.get("COM_OF_LOSS_T"),
        offboard_loss_action=FailsafeAction(int(params.get("COM_OBL_ACT"))),
        battery_low_fraction=params.get("BAT_LOW_THR"), battery_critical_fraction=params.get("BAT_CRIT_THR"),
        battery_action=FailsafeAction(int(params.get("COM_LOW_BAT_ACT"))),
        actuator_failure_action=FailsafeAction(int(params.get("COM_ACT_FAIL_ACT"))),
        nav_failure_action=FailsafeAction(int(params.get("COM_NAV_FAIL_ACT"))))


@dataclass(frozen=True)
class FailsafeEvent:
    """A failsafe onset (`cleared` False) or its end (`cleared` True), with the text to announce."""

    kind: FailsafeKind
    action: FailsafeAction
    cleared: bool
    text: str


@dataclass(frozen=True)
class FailsafeInputs:
    """One step's view: vehicle time, last GCS heartbeat and offboard setpoint (vehicle time, None = never); the
    failed actuators ("motor 3", "servo 2") and the failed navigation sensors the vehicle uses in its domain
    (`nav_sensors_in_use`) as the detector names them."""

    time_s: float
    armed: bool
    last_gcs_heartbeat_s: float | None
    offboard_active: bool
    last_offboard_setpoint_s: float | None
    battery_remaining: float  # 0..1, NaN if unknown
    failed_actuators: tuple[str, ...] = ()
    failed_nav_sensors: tuple[str, ...] = ()


def failed_parts(failures: tuple[Failure, ...], domain: Domain) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(failed actuators, failed navigation sensors in use) by name, for `FailsafeInputs`. Navigation in `domain`
    needs the IMU, magnetometer and pressure always, GPS out of the water and the DVL in it (docs/faults.md §4)."""
    if not failures:
        return (), ()
    in_use = _NAV_SENSORS_SWIM if domain == Domain.SWIM else _NAV_SENSORS_SURFACE
    return (tuple(f.name for f in failures if f.part in (MOTOR, SERVO)),
            tuple(f.name for f in failures if f.part in in_use))


class FailsafeMonitor:
    """Edge-triggered failsafe state: each condition reports once when it starts and once when it ends."""

    def __init__(self) -> None:
        self._active: set[FailsafeKind] = set()

    @property
    def active(self) -> frozenset[FailsafeKind]:
        return frozenset(self._active)

    def update(self, inputs: FailsafeInputs, settings: FailsafeSettings) -> list[FailsafeEvent]:
        """Events that started or ended at this step."""
        now = inputs.time_s
        gcs_lost = (inputs.last_gcs_heartbeat_s is not None
                    and now - inputs.last_gcs_heartbeat_s > settings.gcs_loss_timeout_s)
        offboard_lost = inputs.offboard_active and (
            inputs.last_offboard_setpoint_s is None
            or now - inputs.last_offboard_setpoint_s > settings.offboard_loss_timeout_s)
        battery = inputs.battery_remaining
        known = battery == battery  # not NaN
        critical = known and battery <= settings.battery_critical_fraction
        low = known and battery <= settings.battery_low_fraction and not critical
        actuator, nav = bool(inputs.failed_actuators), bool(inputs.failed_nav_sensors)
        if not (self._active or (gcs_lost and inputs.armed) or offboard_lost or low or critical or actuator or nav):
            return []  # nothing was active and nothing is: no edge
        conditions = {
            FailsafeKind.GCS_LOSS: (gcs_lost and inputs.armed, settings.gcs_loss_action),
            FailsafeKind.OFFBOARD_LOSS: (offboard_lost, settings.offboard_loss_action),
            FailsafeKind.BATTERY_LOW: (low, FailsafeAction.WARN),
            FailsafeKind.BATTERY_CRITICAL: (critical, settings.battery_action),
            FailsafeKind.ACTUATOR_FAILURE: (actuator, settings.actuator_failure_action),
            FailsafeKind.NAV_SENSOR_FAILURE: (nav, settings.nav_failure_action),
        }
        events = []
        for kind, (now_active, action) in conditions.items():
            if now_active and kind not in self._active:
                self._active.add(kind)
                events.append(FailsafeEvent(kind, action, False, _onset_text(kind, action, inputs, settings)))
            elif not now_active and kind in self._active:
                self._active.discard(kind)
                events.append(FailsafeEvent(kind, action, True, f"Failsafe cleared: {kind.value}"))
        return events


def _onset_text(kind: FailsafeKind, action: FailsafeAction, inputs: FailsafeInputs,
                settings: FailsafeSettings) -> str:
    detail = {
        FailsafeKind.GCS_LOSS: f"no GCS heartbeat for {settings.gcs_loss_timeout_s:g} s",
        FailsafeKind.OFFBOARD_LOSS: f"no setpoint for {settings.offboard_loss_timeout_s:g} s",
        FailsafeKind.BATTERY_LOW: f"{inputs.battery_remaining * 100:.0f} % left",
        FailsafeKind.BATTERY_CRITICAL: f"{inputs.battery_remaining * 100:.0f} % left",
        FailsafeKind.ACTUATOR_FAILURE: ", ".join(inputs.failed_actuators),
        FailsafeKind.NAV_SENSOR_FAILURE: ", ".join(inputs.failed_nav_sensors),
    }[kind]
    return f"Failsafe: {kind.value} ({detail}), action {action.name}"

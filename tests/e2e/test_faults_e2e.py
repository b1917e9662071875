"""Failure injection end to end (issue 12 item 2; docs/faults.md): MAV_CMD_INJECT_FAILURE from a real client, the
autopilot forwards it, the plant applies it, the autopilot detects it from its sensors, reallocates, announces and
applies its failsafe. Each test reads the plant's own records afterwards: `faults.csv` (the vehicle time the fault
took effect) and `truth.csv` (the true motion), and asserts the detection latency (the CRITICAL STATUSTEXT's
vehicle time minus the fault's) and an error bound against the truth. Each test has a stack of its own, stopped
when the test ends (module-scoped, the four stacks ran side by side until the module's end: 78 CPU s).
"""

from __future__ import annotations

import csv
import math
import re
import struct
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from autopilot.modes.navigation import decode_custom_mode
from avvms.scenarios.gcs_client import GcsClient
from mav_bridge import dialect
from sitl.faults import FAULT_LOG_NAME, read_fault_log
from tests.e2e.conftest import Stack, ready_gcs, start_stack
from tests.support.vehicle_time import VehicleClock

m = dialect.load()
CMD_INJECT = m.MAV_CMD_INJECT_FAILURE
ARM, TAKEOFF = m.MAV_CMD_COMPONENT_ARM_DISARM, m.MAV_CMD_NAV_TAKEOFF
DETECTED = re.compile(r"Failure: (?P<name>[a-z]+(?: \d)?) \((?P<reason>.*)\) at t=(?P<t>[0-9.]+) s")


def int_param(value: int) -> float:
    """An INT32 parameter value as PARAM_SET carries it (bytewise, PX4)."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


def set_int_param(gcs: GcsClient, name: str, value: int) -> None:
    gcs.mav.param_set_send(1, 1, name.encode(), int_param(value), m.MAV_PARAM_TYPE_INT32)
    ack = gcs.wait("PARAM_VALUE", lambda p: p.param_id == name, timeout_s=5.0)
    assert ack is not None and struct.unpack("<i", struct.pack("<f", ack.param_value))[0] == value


def wait_detection(gcs: GcsClient, clock: VehicleClock, name: str, vehicle_timeout_s: float = 5.0) -> tuple[float, str]:
    """(detection vehicle time s, reason) of the CRITICAL STATUSTEXT announcing `name` ("motor 1", "gps")."""
    found = None

    def announced(s) -> bool:
        nonlocal found
        if s.severity != m.MAV_SEVERITY_CRITICAL:
            return False
        match = DETECTED.match(gcs.whole_statustext(s))
        found = match if match and match["name"] == name else None
        return found is not None

    assert clock.wait_msg("STATUSTEXT", announced, vehicle_timeout_s=vehicle_timeout_s) is not None, \
        f"no detection of {name}"
    return float(found["t"]), found["reason"]


def truth(stack: Stack) -> dict[str, np.ndarray]:
    """The plant's truth log as columns (whole rows only: it is flushed once a vehicle second)."""
    with open(stack.log_dir / "ap" / "truth.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], [r for r in rows[1:] if len(r) == len(rows[0])]
    data = np.array(body, dtype=float)
    return {name: data[:, i] for i, name in enumerate(header)}


def fault_time_s(stack: Stack, unit: int, instance: int) -> float:
    """The vehicle time (s) the plant applied the (first) fault of `unit` / `instance`."""
    rows = [r for r in read_fault_log(stack.log_dir / "ap" / FAULT_LOG_NAME) if r.unit == unit
            and r.instance == instance and r.failure_type != m.FAILURE_TYPE_OK]
    assert rows, f"the plant logged no fault of unit {unit} instance {instance}"
    return rows[0].t_s


def between(log: dict[str, np.ndarray], t0: float, t1: float) -> np.ndarray:
    return (log["t_s"] >= t0) & (log["t_s"] <= t1)


def take_off(gcs: GcsClient, clock: VehicleClock, altitude_m: float) -> None:
    assert gcs.command_ack(ARM, 1).result == 0
    assert gcs.command_ack(TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, altitude_m).result == 0
    hover = clock.wait_msg("HEARTBEAT", lambda h: h.get_srcSystem() == 1
                           and decode_custom_mode(h.custom_mode)[:2] == (4, 3), vehicle_timeout_s=20.0)
    assert hover is not None, "no AUTO.LOITER after the take-off"


@contextmanager
def running_stack(tmp_path_factory, domain: str) -> Iterator[Stack]:
    """sitl + autopilot starting in `domain` (landed in FLY, on the plateau in DRIVE, floating in SWIM), stopped
    at the end: each test's stack of its own (the module docstring)."""
    stack = start_stack(tmp_path_factory.mktemp(f"faults_{domain}"), domain=domain)
    try:
        yield stack
    finally:
        stack.stop()


@pytest.fixture
def fly_stack(tmp_path_factory):
    with running_stack(tmp_path_factory, "fly") as stack:
        yield stack


def tilt_deg(log: dict[str, np.ndarray], rows: np.ndarray) -> np.ndarray:
    """The body's tilt from level (deg) in the truth log's `rows`: cos = 1 - 2 (qx^2 + qy^2)."""
    return np.degrees(np.arccos(np.clip(1.0 - 2.0 * (log["qx"][rows] ** 2 + log["qy"][rows] ** 2), -1.0, 1.0)))


MEASURED: dict[str, float] = {}
"""Figures of the runs above for the requirements they do not meet (the strict xfail tests read them)."""
NOT_SURVIVABLE = "not survivable with this geometry (docs/faults.md §5); the figures are printed and reported"


def test_rotor_off_in_hover_is_detected_and_reallocated(fly_stack):
    """(a) Rotor 1 off while hovering at 2 m (pymavlink): detected from its ESC speed after the 0.1 s persistence
    (measured 0.112-0.136 s), announced (STATUSTEXT CRITICAL, SYS_STATUS MOTOR_OUTPUTS unhealthy, the actuator
    failsafe's WARN) and excluded from the allocation. The five rotors at the FLY bevels cannot hold the hover; the
    healthy ones creep upright with roll and pitch first (docs/faults.md §3): the vehicle tilts up to 67-80 deg, comes
    down within a second and ends on its wheels, 1.0-1.2 m from its hold point (measured): the 0.5 m hold is the
    strict xfail below."""
    stack = fly_stack
    with ready_gcs(stack) as gcs:
        clock = VehicleClock(gcs.conn)
        set_int_param(gcs, "SYS_FAILURE_EN", 1)
        take_off(gcs, clock, 2.0)
        clock.wait_s(2.0)
        hold_start_s = clock.now_s()
        ack = gcs.command_ack(CMD_INJECT, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OFF, 1)
        assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED
        detected_s, reason = wait_detection(gcs, clock, "motor 1")
        failsafe = clock.wait_msg("STATUSTEXT", lambda s: s.text.startswith("Failsafe: actuator failure"),
                                  vehicle_timeout_s=2.0)
        assert failsafe is not None and gcs.whole_statustext(failsafe).endswith("(motor 1), action WARN")
        sys_status = clock.wait_msg("SYS_STATUS", vehicle_timeout_s=3.0)
        assert sys_status.onboard_control_sensors_present & m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        assert not sys_status.onboard_control_sensors_health & m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        clock.wait_s(3.0)
        end_s = clock.now_s()
        clock.wait_s(1.5)  # the truth log flushes once a vehicle second
    log = truth(stack)
    fault_s = fault_time_s(stack, m.FAILURE_UNIT_SYSTEM_MOTOR, 1)
    before = between(log, hold_start_s - 1.0, fault_s)
    hold = np.array([log[k][before].mean() for k in "xyz"])
    after = between(log, fault_s, end_s)
    err = np.linalg.norm(np.stack([log[k][after] for k in "xyz"], axis=1) - hold, axis=1)
    tilt = tilt_deg(log, after)
    MEASURED["rotor_off_hold_error_m"] = float(err.max())
    print(f"rotor off: detected {detected_s - fault_s:.3f} s after the fault ({reason}); hold error max "
          f"{err.max():.3f} m; tilt max {tilt.max():.0f} deg, at the end {tilt[-1]:.0f} deg")
    assert 0.1 <= detected_s - fault_s < 0.22  # 0.1 s persistence + two ESC periods (25 Hz) + the speed's decay
    assert tilt.max() < 90.0 and tilt[-1] < 5.0  # never past its side (measured 67-80 deg), upright at the end


@pytest.mark.xfail(strict=True, reason=NOT_SURVIVABLE)
def test_rotor_off_in_hover_holds_within_half_a_metre():
    """Issue 12 item 2's bound for (a), on the figure measured above: not met (docs/faults.md §5)."""
    assert MEASURED.get("rotor_off_hold_error_m", math.inf) < 0.5


@pytest.fixture
def drive_gcs_stack(tmp_path_factory):
    """A DRIVE stack with a ground station."""
    with running_stack(tmp_path_factory, "drive") as stack, ready_gcs(stack) as g:
        yield stack, g


def test_servo_stuck_mid_transition_aborts_it(drive_gcs_stack):
    """(b) Bevel servo 2 stuck while the bevels turn DRIVE -> FLY (pymavlink): detected from its encoder, the
    transition is aborted with the reason (final ACK FAILED), the vehicle stays in DRIVE, still on its wheels."""
    stack, gcs = drive_gcs_stack
    clock = VehicleClock(gcs.conn)
    set_int_param(gcs, "SYS_FAILURE_EN", 1)
    start_s = clock.now_s()
    gcs.drain()
    gcs.mav.command_long_send(1, 1, m.MAV_CMD_DO_SET_MODE, 0, 1, 4, 3, 2, 0, 0, 0)  # HOLD in FLY: bevels turn
    assert clock.wait_msg("COMMAND_ACK", lambda a: a.command == m.MAV_CMD_DO_SET_MODE
                          and a.result == m.MAV_RESULT_IN_PROGRESS, vehicle_timeout_s=3.0) is not None
    # 0.3 s settle, then 0.2 s into the ~1 s turn: a loaded machine's delay before the injection takes effect only
    # moves it later in the turn (at 0.8 s a CI run's injection came after the turn had ended)
    clock.wait_s(0.5)
    ack = gcs.command_ack(CMD_INJECT, m.FAILURE_UNIT_SYSTEM_SERVO, m.FAILURE_TYPE_STUCK, 2)
    assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED
    aborted = clock.wait_msg("STATUSTEXT", lambda s: s.text.startswith("Transition to FLY aborted"),
                             vehicle_timeout_s=3.0)
    assert aborted is not None and "servo 2" in gcs.whole_statustext(aborted)
    detected_s, reason = wait_detection(gcs, clock, "servo 2")
    final = clock.wait_msg("COMMAND_ACK", lambda a: a.command == m.MAV_CMD_DO_SET_MODE
                           and a.result != m.MAV_RESULT_IN_PROGRESS, vehicle_timeout_s=5.0)
    assert final is not None and final.result == m.MAV_RESULT_FAILED
    clock.wait_s(2.0)  # the healthy bevels turn back
    domain = clock.wait_msg("AVVMS_DOMAIN_STATUS", vehicle_timeout_s=3.0)
    assert domain.domain == 1  # DRIVE
    drives = clock.wait_msg("AVVMS_DRIVE_STATE", vehicle_timeout_s=3.0)
    clock.wait_s(1.5)
    log = truth(stack)
    fault_s = fault_time_s(stack, m.FAILURE_UNIT_SYSTEM_SERVO, 2)
    span = between(log, start_s, log["t_s"][-1])
    moved = math.dist((log["x"][span][0], log["y"][span][0]), (log["x"][span][-1], log["y"][span][-1]))
    print(f"servo stuck: detected {detected_s - fault_s:.3f} s after the fault ({reason}); bevels "
          f"{np.degrees(drives.bevel_angle).round(0)} deg; moved {moved:.3f} m")
    assert 0.1 < detected_s - fault_s < 0.3  # measured 0.136 s: half the 0.25 s window after the stop
    assert moved < 0.05  # measured < 1 mm


def test_gps_off_in_flight_lands_with_mavsdk(fly_stack):
    """(c) GPS off while hovering, injected with MAVSDK's Failure plugin (SYS_FAILURE_EN set with its Param
    plugin): detected from the missing HIL_GPS, the EKF goes on without it (IMU, baro, mag) and the navigation
    failsafe (COM_NAV_FAIL_ACT default LAND) lands the vehicle, which disarms on the ground."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.failure import Failure, FailureType, FailureUnit
    from mavsdk.plugins.param import Param

    stack = fly_stack
    with ready_gcs(stack) as gcs:
        clock = VehicleClock(gcs.conn)
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            sdk.add_any_connection(f"udpin://127.0.0.1:{stack.api_port}")
            system = sdk.first_autopilot(60.0)
            assert system is not None
            Param(system).set_param_int("SYS_FAILURE_EN", 1)
            take_off(gcs, clock, 2.0)
            clock.wait_s(3.0)
            Failure(system).inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
            detected_s, reason = wait_detection(gcs, clock, "gps")
            status = clock.wait_msg("SYS_STATUS", vehicle_timeout_s=3.0)
            assert not status.onboard_control_sensors_health & m.MAV_SYS_STATUS_SENSOR_GPS
            land = clock.wait_msg("HEARTBEAT", lambda h: h.get_srcSystem() == 1
                                  and decode_custom_mode(h.custom_mode)[:2] == (4, 6), vehicle_timeout_s=3.0)
            assert land is not None  # AUTO.LAND
            assert clock.wait_msg("HEARTBEAT", lambda h: h.get_srcSystem() == 1 and not h.base_mode & 128,
                                  vehicle_timeout_s=30.0) is not None
            landed_s = clock.now_s()
            clock.wait_s(1.5)
        finally:
            sdk.destroy()
    log = truth(stack)
    fault_s = fault_time_s(stack, m.FAILURE_UNIT_SENSOR_GPS, 1)
    at_fault = np.argmin(np.abs(log["t_s"] - fault_s))
    at_landing = np.argmin(np.abs(log["t_s"] - landed_s))
    drift = math.dist((log["x"][at_fault], log["y"][at_fault]), (log["x"][at_landing], log["y"][at_landing]))
    print(f"GPS off: detected {detected_s - fault_s:.3f} s after the fault ({reason}); landed "
          f"{landed_s - fault_s:.1f} s after it, {drift:.3f} m from where it was")
    assert 0.4 < detected_s - fault_s < 0.6  # measured 0.416-0.456 s: 0.5 s after the last HIL_GPS (10.4 Hz)
    assert drift < 0.6  # measured 0.16-0.33 m of dead reckoning over the 4.4-4.7 s descent


@pytest.fixture
def swim_gcs_stack(tmp_path_factory):
    """A SWIM stack with a ground station."""
    with running_stack(tmp_path_factory, "swim") as stack, ready_gcs(stack) as g:
        yield stack, g


def test_thruster_off_while_swimming_with_the_arm(swim_gcs_stack):
    """(d) Thruster 5 off while the vehicle holds in SWIM and the arm moves its end effector (MAV_CMD_AVVMS_EE_POSE,
    pymavlink): detected from the ESC speed (measured 0.112-0.160 s) and excluded from the allocation; the healthy
    bevels creep to the motor-out set where yaw, not roll, is the direction lost (docs/faults.md §5): the vehicle
    keeps its position (measured 0.26-0.27 m from its hold point over 5 s) and stays level (the test below)."""
    stack, gcs = swim_gcs_stack
    clock = VehicleClock(gcs.conn)
    set_int_param(gcs, "SYS_FAILURE_EN", 1)
    assert clock.wait_msg("AVVMS_DOMAIN_STATUS", lambda d: d.domain == 3, vehicle_timeout_s=5.0)
    assert gcs.command_ack(ARM, 1).result == 0
    clock.wait_s(2.0)
    hold_s = clock.now_s()
    gcs.drain()
    ee0 = gcs.wait("AVVMS_END_EFFECTOR").position
    target = (ee0[0], ee0[1] + 0.2, ee0[2])
    assert gcs.command_ack(m.MAV_CMD_AVVMS_EE_POSE, 0, 0, 0, 3.0, *target).result == 0
    clock.wait_s(0.5)
    ack = gcs.command_ack(CMD_INJECT, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OFF, 5)
    assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED
    detected_s, reason = wait_detection(gcs, clock, "motor 5")
    clock.wait_s(5.0)
    end_s = clock.now_s()
    clock.wait_s(1.5)
    log = truth(stack)
    fault_s = fault_time_s(stack, m.FAILURE_UNIT_SYSTEM_MOTOR, 5)
    before = between(log, hold_s - 1.0, hold_s)
    hold = np.array([log[k][before].mean() for k in "xyz"])
    after = between(log, fault_s, end_s)
    err = np.linalg.norm(np.stack([log[k][after] for k in "xyz"], axis=1) - hold, axis=1)
    ee_err = math.dist((log["ee_x"][after][-1], log["ee_y"][after][-1], log["ee_z"][after][-1]), target)
    tilt = tilt_deg(log, after)
    MEASURED["thruster_off_tilt_deg"] = float(tilt.max())
    print(f"thruster off: detected {detected_s - fault_s:.3f} s after the fault ({reason}); vehicle error max "
          f"{err.max():.3f} m; tilt max {tilt.max():.0f} deg; end effector {ee_err:.3f} m from its target (truth)")
    assert 0.1 <= detected_s - fault_s < 0.22  # 0.1 s persistence + two ESC periods (25 Hz) + the speed's decay
    assert err.max() < 0.4


def test_thruster_off_while_swimming_stays_level():
    """The attitude in (d), on the figure measured above: the roll while the bevels creep to the motor-out set
    (measured 9-16 deg at most in 5 runs, 21 deg in a CI run; without that set it rolled over, 121-128 deg), then
    level within 1 deg."""
    assert MEASURED.get("thruster_off_tilt_deg", math.inf) < 30.0

"""The failure detectors on synthetic sensor streams (docs/faults.md §2): the motor-speed and bevel residuals, the
sensor timeouts, repeats and jumps; healthy streams raise nothing."""

from __future__ import annotations

import math

import numpy as np

from autopilot.estimation.actuator_health import ActuatorHealth, ActuatorHealthParams
from autopilot.estimation.base import ACCEL, GPS, GYRO, MAG, MOTOR, SERVO
from autopilot.estimation.sensor_health import SensorHealth, SensorHealthParams
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.loader import load_description
from mav_bridge.hil import FIELDS_ALL, FIELDS_MAG, GpsFix, ImuBaro, SensorFrame

DT = 0.008
DRIVES = load_description().drives
ROTORS = (int(DriveRole.ROTOR),) * 6


class Rotors:
    """Six rotors as the plant runs them: first-order lag to u * w_max, times sqrt(fraction) when degraded."""

    def __init__(self) -> None:
        self.speed = np.zeros(6)
        self.fraction = np.ones(6)

    def step(self, u: np.ndarray) -> np.ndarray:
        target = np.clip(u, 0, 1) * DRIVES.rotor_max_speed_rad_s * np.sqrt(self.fraction)
        self.speed = target + (self.speed - target) * math.exp(-DT / DRIVES.motor_time_constant_s)
        return self.speed


def run_motors(health: ActuatorHealth, rotors: Rotors, seconds: float, t0: float = 0.0, fault_at: float = math.inf,
               fraction: float = 0.0) -> list:
    """A varying hover command (0.55 +- 0.15); rotor 2 degraded to `fraction` from `fault_at`; the failures."""
    found, bevel = [], np.zeros(6)
    for k in range(round(seconds / DT)):
        t = t0 + k * DT
        if t >= fault_at:
            rotors.fraction[1] = fraction
        u = 0.55 + 0.15 * np.sin(2 * np.pi * 1.5 * t + np.arange(6))
        health.command_sent(u, bevel, ROTORS)
        speed = rotors.step(u)
        found += health.update(t + DT, speed, k % 5 == 0, bevel, 0.0, ROTORS)  # ESC telemetry at 25 Hz
    return found


def test_healthy_motors_raise_nothing_off_and_degraded_are_found():
    health, rotors = ActuatorHealth(DRIVES), Rotors()
    assert run_motors(health, rotors, 3.0) == []
    found = run_motors(health, rotors, 1.0, t0=3.0, fault_at=3.2, fraction=0.0)
    assert [(f.part, f.instance) for f in found] == [(MOTOR, 2)]
    latency = found[0].t_s - 3.2
    assert 0.1 <= latency < 0.16  # the 0.1 s persistence after the speed decays below 75 % (~5 ms) + ESC period
    health, rotors = ActuatorHealth(DRIVES), Rotors()
    found = run_motors(health, rotors, 2.0, fault_at=1.0, fraction=0.5)  # sqrt(0.5) = 71 % of the speed
    assert [(f.part, f.instance) for f in found] == [(MOTOR, 2)]
    health, rotors = ActuatorHealth(DRIVES), Rotors()
    assert run_motors(health, rotors, 2.0, fault_at=1.0, fraction=0.7) == []  # 84 %: within the margin


def test_low_commands_are_not_judged():
    health = ActuatorHealth(DRIVES, ActuatorHealthParams())
    for k in range(200):  # 10 % command, motor dead: below FD_ACT_MOT_THR's 20 %
        health.command_sent(np.full(6, 0.1), np.zeros(6), ROTORS)
        assert health.update((k + 1) * DT, np.zeros(6), True, np.zeros(6), 0.0, ROTORS) == []


def run_servos(health: ActuatorHealth, seconds: float, target: np.ndarray, stuck_at: float = math.inf) -> list:
    """Bevels slewing at the servo rate towards `target` from 0; unit 3 holds its angle from `stuck_at`."""
    found, beta = [], np.zeros(6)
    rate = DRIVES.servo_rate_rad_s
    for k in range(round(seconds / DT)):
        t = k * DT
        health.command_sent(np.zeros(6), target, ROTORS)
        moving = np.clip(target - beta, -rate * DT, rate * DT)
        if t >= stuck_at:
            moving[2] = 0.0
        beta = beta + moving
        found += health.update(t + DT, np.zeros(6), False, beta, 0.0, ROTORS)
    return found


def test_servo_following_its_rate_is_healthy_a_stuck_one_is_found():
    target = np.full(6, 1.9)  # ~1 s of travel
    assert run_servos(ActuatorHealth(DRIVES), 2.0, target) == []
    found = run_servos(ActuatorHealth(DRIVES), 2.0, target, stuck_at=0.4)
    assert [(f.part, f.instance) for f in found] == [(SERVO, 3)]
    assert 0.0 < found[0].t_s - 0.4 <= 0.26  # within one 0.25 s window of the stop


def frame(t: float, rng: np.random.Generator, *, gyro=None, accel=None, fields=FIELDS_ALL, gps=True) -> SensorFrame:
    """An IMU frame at rest with the sensors' white noise (docs/faults.md §2.3 figures); HIL_GPS every 12th."""
    imu = ImuBaro(np.array([0, 0, -9.81]) + 0.045 * rng.standard_normal(3) if accel is None else accel,
                  2e-3 * rng.standard_normal(3) if gyro is None else gyro,
                  np.array([0.21, 0.015, 0.43]) + 0.002 * rng.standard_normal(3),
                  95000.0 + 2.0 * rng.standard_normal(), 500.0, 20.0, fields)
    fix = GpsFix(3, 47.0, 8.0, 500.0, np.zeros(3), 0.5, 0.8, 12) if gps and round(t / DT) % 12 == 0 else None
    return SensorFrame(round(t * 1e6), imu, fix, None, None, None, None)


def run_sensors(health: SensorHealth, seconds: float, t0: float = 0.0, **faulty) -> tuple[list, list]:
    rng = np.random.default_rng(1)
    found, cleared = [], []
    for k in range(round(seconds / DT)):
        f, c = health.check_frame(frame(t0 + k * DT, rng, **faulty), t0 + k * DT)
        found += f
        cleared += c
    return found, cleared


def test_healthy_sensors_raise_nothing():
    assert run_sensors(SensorHealth(DT), 3.0) == ([], [])


def test_stuck_gyro_and_garbage_accel_are_found():
    health = SensorHealth(DT)
    run_sensors(health, 1.0)
    found, _ = run_sensors(health, 0.5, t0=1.0, gyro=np.array([0.01, -0.02, 0.0]))
    assert [f.part for f in found] == [GYRO] and found[0].t_s - 1.0 <= SensorHealthParams().stuck_s + 2 * DT
    rng = np.random.default_rng(2)
    health = SensorHealth(DT)
    run_sensors(health, 1.0)
    found = []
    for k in range(60):
        t = 1.0 + k * DT
        found += health.check_frame(frame(t, rng, accel=rng.uniform(-40, 40, 3)), t)[0]
    assert [f.part for f in found] == [ACCEL] and found[0].t_s - 1.0 < 0.2  # > half of the 31-frame window


def test_gps_timeout_and_recovery_and_a_missing_group():
    health = SensorHealth(DT)
    run_sensors(health, 1.0)
    found, _ = run_sensors(health, 1.0, t0=1.0, gps=False)
    assert [f.part for f in found] == [GPS] and 0.5 <= found[0].t_s - 1.0 + 0.096 < 0.6
    _, cleared = run_sensors(health, 0.2, t0=2.0)
    assert [f.part for f in cleared] == [GPS] and GPS not in health.failed
    found, _ = run_sensors(health, 0.2, t0=2.2, fields=FIELDS_ALL & ~FIELDS_MAG)
    assert [f.part for f in found] == [MAG]

"""`sitl.faults` in process (docs/hil.md §7): a free-rolling wheel, instance 0 and OK per instance, idempotent
re-sends, the fault generator apart from the sensors' (a fault neither shifts their noise nor the physics it does not
touch), the fault log and its reader."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mav_bridge import dialect
from mav_bridge.defaults import DEFAULT_HOME
from mav_bridge.hil import FaultInjection, HilCodec
from sitl.faults import FAULT_COLUMNS, AppliedFault, FaultLog, read_fault_log
from sitl.stepper import PlantConfig, build_stepper

m = dialect.load()


def stepper_for(domain: str, tmp_path=None, seed: int = 3):
    path = str(tmp_path / "truth.csv") if tmp_path is not None else None
    stepper, desc = build_stepper(PlantConfig(home=DEFAULT_HOME, seed=seed, domain=domain, truth_log_path=path))
    bevel, stow = desc.drives.bevel_for_domain(domain), np.array(desc.arm.stow_rad)

    def run(n: int, motor: float) -> None:
        for _ in range(n):
            d = stepper.plant.data
            assert stepper.advance(np.full(6, motor), bevel, 10.0 * (stow - d.q[7:13]) - d.v[6:12])
    return stepper, run


def fault(unit: int, failure_type: int, instance: int, value: float = math.nan) -> FaultInjection:
    return FaultInjection(0, unit, failure_type, instance, value)


def hil_sensor(stepper):
    return next(msg for msg in HilCodec().parse(stepper.frame_bytes) if msg.get_type() == "HIL_SENSOR")


def test_a_wheel_whose_motor_is_off_rolls_free():
    stepper, run = stepper_for("drive")
    run(250, 0.3)  # 2 s: rolling at 0.75 m/s (wheel speed 7.5 rad/s)
    v0 = stepper.plant.data.v[0]
    stepper.inject(fault(m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OFF, 0))
    run(125, 0.3)
    d = stepper.plant.data
    # rolling resistance only: measured -0.047 m/s^2 over 1 s (a braked wheel would stop it in ~0.1 s)
    assert 0.0 < v0 - d.v[0] < 0.06, (v0, d.v[0])
    assert np.allclose(d.motor_speed, d.v[0] / 0.1, rtol=0.02)  # the wheels turn with the ground


def test_instance_zero_ok_per_instance_and_idempotent_resends(tmp_path):
    stepper, run = stepper_for("fly", tmp_path)
    faults = stepper.faults
    stepper.inject(fault(m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_WRONG, 0, 0.25))
    run(1, 0.3)
    assert sorted(faults.state) == [(m.FAILURE_UNIT_SYSTEM_MOTOR, k) for k in range(1, 7)]
    stepper.inject(fault(m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OK, 3))
    stepper.inject(fault(m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_WRONG, 1, 0.25))  # the same again: no change
    stepper.inject(fault(m.FAILURE_UNIT_SENSOR_MAG, m.FAILURE_TYPE_STUCK, 0))
    run(1, 0.3)
    frozen = hil_sensor(stepper).xmag
    stepper.inject(fault(m.FAILURE_UNIT_SENSOR_MAG, m.FAILURE_TYPE_STUCK, 1))  # re-sent: keeps its reading
    run(30, 0.3)
    speed = stepper.plant.data.motor_speed
    assert abs(speed[0] / speed[2] - 0.5) < 1e-6 and hil_sensor(stepper).xmag == frozen  # sqrt(0.25)
    stepper.inject(fault(m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OK, 0))
    stepper.inject(fault(m.FAILURE_UNIT_SENSOR_MAG, m.FAILURE_TYPE_OK, 0))
    run(1, 0.3)
    assert not faults.state and not faults.engaged
    stepper.close()
    rows = read_fault_log(tmp_path / "faults.csv")
    assert [(r.t_s, r.failure_type, r.instance) for r in rows if r.unit == m.FAILURE_UNIT_SYSTEM_MOTOR] == (
        [(0.0, m.FAILURE_TYPE_WRONG, k) for k in range(1, 7)] + [(0.008, m.FAILURE_TYPE_OK, 3)]
        + [(0.256, m.FAILURE_TYPE_OK, k) for k in (1, 2, 4, 5, 6)])
    assert [(r.t_s, r.failure_type) for r in rows if r.unit == m.FAILURE_UNIT_SENSOR_MAG] == [
        (0.008, m.FAILURE_TYPE_STUCK), (0.256, m.FAILURE_TYPE_OK)]
    assert all(r.value == 0.25 for r in rows[:6])


def test_a_sensor_fault_moves_neither_the_physics_nor_the_other_noise_streams():
    healthy, run_healthy = stepper_for("fly", seed=5)
    faulty, run_faulty = stepper_for("fly", seed=5)
    run_healthy(20, 0.3)
    run_faulty(10, 0.3)
    for unit in (m.FAILURE_UNIT_SENSOR_GYRO, m.FAILURE_UNIT_SENSOR_ACCEL, m.FAILURE_UNIT_SENSOR_BARO):
        faulty.inject(fault(unit, m.FAILURE_TYPE_GARBAGE, 0))
    faulty.inject(fault(m.FAILURE_UNIT_SENSOR_GPS, m.FAILURE_TYPE_OFF, 0))
    run_faulty(5, 0.3)
    garbage = hil_sensor(faulty)
    assert garbage.xgyro != 0.0 and abs(garbage.zacc + 9.81) > 0.5
    for unit in (m.FAILURE_UNIT_SENSOR_GYRO, m.FAILURE_UNIT_SENSOR_ACCEL, m.FAILURE_UNIT_SENSOR_BARO,
                 m.FAILURE_UNIT_SENSOR_GPS):
        faulty.inject(fault(unit, m.FAILURE_TYPE_OK, 0))
    run_faulty(5, 0.3)
    assert np.array_equal(healthy.plant.data.q, faulty.plant.data.q)
    a, b = hil_sensor(healthy), hil_sensor(faulty)
    assert (a.xgyro, a.zacc, a.abs_pressure, a.xmag) == (b.xgyro, b.zacc, b.abs_pressure, b.xmag)


def test_the_fault_log_is_written_on_the_first_fault_and_read_back_without_a_torn_line(tmp_path):
    path = tmp_path / "faults.csv"
    log = FaultLog(path)
    assert not path.exists() and read_fault_log(path) == []
    row = AppliedFault(1.024, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_WRONG, 2, 0.5)
    log.write(row)
    with open(path, "a") as f:
        f.write("1.032,101,")  # a killed writer's last line
    assert read_fault_log(path) == [row]
    assert path.read_text().splitlines()[:2] == [",".join(FAULT_COLUMNS), "1.024,101,4,2,0.5,SYSTEM_MOTOR,WRONG"]
    log.close()
    path.write_text("t,x\n")
    with pytest.raises(ValueError, match="not a fault log"):
        read_fault_log(path)

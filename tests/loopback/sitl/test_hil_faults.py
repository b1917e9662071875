"""Failure injection over the HIL link (docs/hil.md §7): a raw lockstep client sends AVVMS_FAULT_INJECT before a
step answer and sees each fault only in the sensors, as the autopilot would; the plant's fault log records it.
One plant (fly domain, resting on the plateau, rotors at a low command) serves the module; each test clears what
it injected."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.vehicle.loader import load_description
from mav_bridge import dialect
from mav_bridge.hil import FIELDS_ALL, FIELDS_BARO, FIELDS_GYRO, FaultInjection
from sitl.faults import FAULT_LOG_NAME, GARBAGE_RANGES, read_fault_log
from tests.support.processes import LockstepClient, start_sitl

m = dialect.load()
DESC = load_description()
FLY = DESC.drives.bevel_for_domain("fly")
STOW = np.array(DESC.arm.stow_rad)
MOTOR_CMD = 0.3  # rotors at 30 % of their speed range: far from lifting off (thrust ~ 9 % of the maximum)
PERIOD_S = 0.008


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("faults")
    proc = start_sitl(["--speed", "0", "--domain", "fly", "--seed", "4", "--log-dir", str(log_dir)], log_dir)
    try:
        yield proc
    finally:
        proc.stop()


@pytest.fixture(scope="module")
def client(plant):
    c = LockstepClient(plant.port)
    try:
        c.run(40, policy())  # rotors spun up (5 motor time constants ~ 0.09 s)
        yield c
    finally:
        c.close()
        assert plant.proc.poll() is None, plant.stderr_text()[-2000:]


def policy(bevel: np.ndarray = FLY):
    def answer(frame):
        arm = 10.0 * (STOW - frame.joints.position_rad) - frame.joints.velocity_rad_s
        return np.full(6, MOTOR_CMD), bevel, arm
    return answer


def inject(client: LockstepClient, unit: int, failure_type: int, instance: int, value: float = math.nan) -> int:
    """Send an injection before the current step's answer; returns the time (us) of the step it acts in."""
    t = client.current().time_usec
    client.send_raw(client.codec.pack_fault_injection(FaultInjection(t, unit, failure_type, instance, value)))
    return t


def messages(raw: bytes) -> list:
    """The messages (pymavlink) in a step's raw bytes."""
    return dialect.load().MAVLink(None).parse_buffer(raw) or []


def hil_sensor(raw: bytes):
    """The HIL_SENSOR message (pymavlink) in a step's raw bytes."""
    return next(msg for msg in messages(raw) if msg.get_type() == "HIL_SENSOR")


def esc_rad_s(frame) -> np.ndarray:
    return np.abs(frame.esc.motor_speed_rad_s)


def steps_with_esc(client, n, pol=None):
    """Answer `n` steps; the frames that carried ESC telemetry."""
    out = []
    for _ in range(n):
        frame = client.current()
        if frame.esc is not None:
            out.append(frame)
        client.answer(*(pol or policy())(frame))
    return out


def test_motor_off_stops_the_motor_and_ok_spins_it_up(plant, client):
    before = client.run(5, policy())
    commanded = DESC.drives.rotor_max_speed_rad_s * MOTOR_CMD
    t_fault = inject(client, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OFF, 2)
    frames = steps_with_esc(client, 20)
    # true speed in AVVMS_DRIVE_STATE every step: below 5 % of the commanded after 3 time constants, ~0.055 s
    speeds = [abs(f.drives.motor_speed_rad_s[1]) for f in client.steps[-20:]]
    below = next(k for k, s in enumerate(speeds) if s < 0.05 * commanded)
    assert 5 <= below <= 9, speeds  # measured 7 steps (0.056 s)
    assert all(esc_rad_s(f)[1] < 0.05 * commanded for f in frames[-2:])
    assert all(abs(esc_rad_s(f)[0] - commanded) < 0.01 * commanded for f in frames)  # unit 1 unaffected
    assert abs(esc_rad_s(before)[1] - commanded) < 0.01 * commanded
    inject(client, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OK, 2)
    frame = client.run(20, policy())
    assert abs(frame.drives.motor_speed_rad_s[1]) > 0.99 * commanded
    rows = read_fault_log(plant.log_dir / FAULT_LOG_NAME)
    assert rows[-2].t_s == t_fault / 1e6 and rows[-2].failure_type == m.FAILURE_TYPE_OFF and rows[-2].instance == 2
    assert rows[-1].failure_type == m.FAILURE_TYPE_OK and rows[-1].t_s == rows[-2].t_s + 20 * PERIOD_S


def test_degraded_motor_reaches_the_square_root_of_its_thrust_fraction(plant, client):
    inject(client, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_WRONG, 3, 0.5)
    frame = client.run(30, policy())
    ratio = frame.drives.motor_speed_rad_s[2] / frame.drives.motor_speed_rad_s[0]
    assert abs(ratio - math.sqrt(0.5)) < 1e-3, ratio  # thrust ~ omega^2: 0.5 of the commanded
    inject(client, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_WRONG, 3, math.nan)  # NaN: the default fraction 0.5
    inject(client, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OK, 0)  # instance 0: every motor
    frame = client.run(30, policy())
    assert abs(frame.drives.motor_speed_rad_s[2] / frame.drives.motor_speed_rad_s[0] - 1.0) < 1e-3
    rows = read_fault_log(plant.log_dir / FAULT_LOG_NAME)
    assert [(r.failure_type, r.instance, r.value) for r in rows[-2:]] == [(m.FAILURE_TYPE_WRONG, 3, 0.5),
                                                                          (m.FAILURE_TYPE_OK, 3, rows[-1].value)]


def test_stuck_servo_holds_its_angle_while_the_command_moves(plant, client):
    frame = client.current()
    held = frame.drives.bevel_rad[3]
    inject(client, m.FAILURE_UNIT_SYSTEM_SERVO, m.FAILURE_TYPE_STUCK, 4)
    turned = FLY + 0.5  # every bevel commanded 0.5 rad on: 0.25 s at the 2 rad/s slew limit
    client.run(40, policy(turned))
    bevels = np.array([f.drives.bevel_rad for f in client.steps[-40:]])
    assert np.all(np.abs(bevels[:, 3] - held) < 0.01)  # encoder noise + quantisation: measured < 2e-3 rad
    assert abs(bevels[-1, 0] - turned[0]) < 0.01  # the others turned
    inject(client, m.FAILURE_UNIT_SYSTEM_SERVO, m.FAILURE_TYPE_OK, 4)
    client.run(40, policy(turned))
    assert abs(client.current().drives.bevel_rad[3] - turned[3]) < 0.01  # follows again from where it was
    client.run(40, policy())  # back to the fly bevels


def test_gps_and_dvl_off_send_nothing_until_ok(plant, client):
    client.run(12, policy())
    inject(client, m.FAILURE_UNIT_SENSOR_GPS, m.FAILURE_TYPE_OFF, 0)
    inject(client, m.FAILURE_UNIT_SENSOR_VIO, m.FAILURE_TYPE_OFF, 1)
    client.run(37, policy())  # 3 GPS and DVL periods
    off = client.steps[-36:]
    assert all(f.gps is None and f.dvl is None for f in off)
    kinds = {msg.get_type() for raw in client.step_bytes[-36:] for msg in messages(raw)}
    assert not kinds & {"HIL_GPS", "VISION_POSITION_DELTA", "DISTANCE_SENSOR"}
    assert {"HIL_SENSOR", "ESC_STATUS", "AVVMS_DRIVE_STATE"} <= kinds  # the rest still comes
    inject(client, m.FAILURE_UNIT_SENSOR_GPS, m.FAILURE_TYPE_OK, 1)
    inject(client, m.FAILURE_UNIT_SENSOR_VIO, m.FAILURE_TYPE_OK, 0)
    client.run(13, policy())
    back = client.steps[-12:]
    assert sum(f.gps is not None for f in back) == 1 and sum(f.dvl is not None for f in back) == 1


def test_stuck_imu_mag_and_baro_repeat_one_reading(plant, client):
    units = (m.FAILURE_UNIT_SENSOR_GYRO, m.FAILURE_UNIT_SENSOR_ACCEL, m.FAILURE_UNIT_SENSOR_MAG,
             m.FAILURE_UNIT_SENSOR_BARO)
    for unit in units:
        inject(client, unit, m.FAILURE_TYPE_STUCK, 0)
    client.run(11, policy())
    stuck = [hil_sensor(raw) for raw in client.step_bytes[-10:]]
    for name in ("xacc", "zacc", "xgyro", "zgyro", "xmag", "abs_pressure", "temperature"):
        assert len({getattr(msg, name) for msg in stuck}) == 1, name  # bit-identical step after step
    for unit in units:
        inject(client, unit, m.FAILURE_TYPE_OK, 0)
    client.run(6, policy())
    live = [hil_sensor(raw) for raw in client.step_bytes[-5:]]
    assert len({msg.xgyro for msg in live}) == 5 and len({msg.abs_pressure for msg in live}) == 5  # noise again


def test_garbage_and_off_sensors(plant, client):
    healthy = hil_sensor(client.step_bytes[-1])
    inject(client, m.FAILURE_UNIT_SENSOR_GYRO, m.FAILURE_TYPE_GARBAGE, 1)
    inject(client, m.FAILURE_UNIT_SENSOR_BARO, m.FAILURE_TYPE_OFF, 1)
    client.run(11, policy())
    msgs = [hil_sensor(raw) for raw in client.step_bytes[-10:]]
    gyro = np.array([[msg.xgyro, msg.ygyro, msg.zgyro] for msg in msgs])
    lo, hi = GARBAGE_RANGES["gyro_frd"]
    assert np.all((gyro >= lo) & (gyro <= hi)) and np.max(np.abs(gyro)) > 1.0  # at rest: |gyro| < 0.01 rad/s
    assert all(msg.fields_updated == FIELDS_ALL & ~FIELDS_BARO for msg in msgs)
    assert all(msg.abs_pressure == 0.0 and msg.temperature == 0.0 for msg in msgs)
    assert all(abs(msg.xacc - healthy.xacc) < 0.5 for msg in msgs)  # the accelerometer is unaffected
    inject(client, m.FAILURE_UNIT_SENSOR_GYRO, m.FAILURE_TYPE_OFF, 1)
    inject(client, m.FAILURE_UNIT_SENSOR_BARO, m.FAILURE_TYPE_OK, 1)
    client.run(2, policy())
    msg = hil_sensor(client.step_bytes[-1])
    assert msg.fields_updated == FIELDS_ALL & ~FIELDS_GYRO and msg.xgyro == 0.0 and msg.abs_pressure > 9e2  # hPa
    inject(client, m.FAILURE_UNIT_SENSOR_GYRO, m.FAILURE_TYPE_OK, 1)
    client.run(2, policy())
    assert hil_sensor(client.step_bytes[-1]).fields_updated == FIELDS_ALL


def test_refused_injections_are_logged_and_the_plant_keeps_stepping(plant, client):
    rows = len(read_fault_log(plant.log_dir / FAULT_LOG_NAME))
    inject(client, m.FAILURE_UNIT_SENSOR_GPS, m.FAILURE_TYPE_STUCK, 0)  # type not supported for GPS
    inject(client, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OFF, 9)  # no motor 9
    inject(client, 200, m.FAILURE_TYPE_OFF, 0)  # no such unit
    frame = client.current()
    client.run(3, policy())
    assert client.current().time_usec == frame.time_usec + 3 * 8000
    log = plant.wait_for_log("failure unit 200")
    assert "failure type STUCK not supported for SENSOR_GPS" in log and "SYSTEM_MOTOR instance 9 outside 0..6" in log
    assert len(read_fault_log(plant.log_dir / FAULT_LOG_NAME)) == rows  # nothing applied

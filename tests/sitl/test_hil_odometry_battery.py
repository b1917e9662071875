"""ODOMETRY (float ground truth) and BATTERY_STATUS on the HIL link: wire conventions, round trips, the
order within a step, and both over the real `avvms sitl` link."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mav_bridge import hil
from tests.helpers import LockstepClient
from tests.sitl.test_hil_codec import decode_all, sample_frame
from tests.sitl.test_hil_domains import DRIVES, hold_arm, hover_motor_command, rotation_wxyz

ODOMETRY = hil.Odometry(np.array([6.123456789, -0.000123, 0.4987654321]), np.array([0.9998, 0.01, -0.02, 0.0]),
                        np.array([0.35001, 0.10002, -0.00003]), np.array([0.1, 0.2, -0.3]))
BATTERY = hil.BatteryStatus(voltage_v=15.6, cell_voltages_v=(3.9,) * 4, current_a=42.37, consumed_mah=1234.4,
                            energy_consumed_j=71234.0, remaining=0.873, time_remaining_s=1800.4, charge_state=1)


def full_frame(t: int = 8000) -> hil.SensorFrame:
    return dataclasses.replace(sample_frame(t), odometry=ODOMETRY, battery=BATTERY)


def test_step_order_and_odometry_conventions():
    data = hil.HilCodec().pack_sensor_frame(full_frame())
    msgs = hil.HilCodec().parse(data)
    assert [m.get_type() for m in msgs] == ["HIL_STATE_QUATERNION", "ODOMETRY", "AVVMS_JOINT_STATE",
                                            "AVVMS_DRIVE_STATE", "AVVMS_CONTACT_STATE", "BATTERY_STATUS", "HIL_GPS",
                                            "HIL_SENSOR"]
    odo = msgs[1]
    mav = hil.HilCodec().mavlink
    assert (odo.frame_id, odo.child_frame_id) == (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD)
    assert odo.estimator_type == mav.MAV_ESTIMATOR_TYPE_NAIVE and odo.quality == 100 and odo.time_usec == 8000
    assert math.isnan(odo.pose_covariance[0]) and math.isnan(odo.velocity_covariance[0])  # "unknown"
    (back,) = decode_all(data)
    np.testing.assert_allclose(back.odometry.position_ned_m, ODOMETRY.position_ned_m, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(back.odometry.vel_body_frd_m_s, ODOMETRY.vel_body_frd_m_s, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(back.odometry.quat_wxyz, ODOMETRY.quat_wxyz, rtol=1e-7)
    np.testing.assert_allclose(back.odometry.rates_frd, ODOMETRY.rates_frd, rtol=1e-7)
    # far finer than HIL_STATE_QUATERNION (1e-7 deg ~ 1.1 cm, 1 cm/s)
    assert abs(back.odometry.position_ned_m[0] - 6.123456789) < 1e-6
    assert abs(back.truth.vel_ned_m_s[0] - 1.2) < 0.01


def test_battery_status_conventions_and_round_trip():
    data = hil.HilCodec().pack_sensor_frame(full_frame())
    msg = next(m for m in hil.HilCodec().parse(data) if m.get_type() == "BATTERY_STATUS")
    assert list(msg.voltages) == [3900] * 4 + [65535] * 6  # mV per cell, UINT16_MAX for unused cells
    assert (msg.current_battery, msg.current_consumed, msg.energy_consumed) == (4237, 1234, 712)  # cA, mAh, hJ
    assert (msg.battery_remaining, msg.time_remaining, msg.charge_state, msg.temperature) == (87, 1800, 1, 32767)
    assert msg.type == 1 and msg.battery_function == 1  # LIPO, ALL
    (back,) = decode_all(data)
    b = back.battery
    assert b.voltage_v == pytest.approx(15.6) and b.cell_voltages_v == pytest.approx((3.9,) * 4)
    assert (b.current_a, b.consumed_mah, b.energy_consumed_j) == pytest.approx((42.37, 1234.0, 71200.0))
    assert (b.remaining, b.time_remaining_s, b.charge_state) == (0.87, 1800.0, 1)
    assert math.isnan(b.temperature_c)


def test_unknown_battery_values_use_the_mavlink_sentinels():
    unknown = hil.BatteryStatus(voltage_v=math.nan, cell_voltages_v=(math.nan, 1e9), current_a=math.nan,
                                consumed_mah=math.inf, energy_consumed_j=-math.inf, remaining=math.nan,
                                time_remaining_s=math.nan, charge_state=0)
    data = hil.HilCodec().pack_sensor_frame(dataclasses.replace(sample_frame(), battery=unknown))
    msg = next(m for m in hil.HilCodec().parse(data) if m.get_type() == "BATTERY_STATUS")
    assert list(msg.voltages[:2]) == [0, 65534]  # never raises: non-finite -> 0, too large -> clipped
    assert (msg.current_battery, msg.current_consumed, msg.energy_consumed, msg.battery_remaining) == (-1,) * 4
    assert msg.time_remaining == 0
    (back,) = decode_all(data)
    assert all(math.isnan(x) for x in (back.battery.current_a, back.battery.consumed_mah,
                                       back.battery.energy_consumed_j, back.battery.remaining,
                                       back.battery.time_remaining_s))


def test_battery_status_belongs_to_the_next_hil_sensor_and_odometry_to_its_stamp():
    """BATTERY_STATUS has no time field: it joins the next HIL_SENSOR; an ODOMETRY of another step does not."""
    codec = hil.HilCodec()
    step1 = hil.HilCodec().parse(codec.pack_sensor_frame(full_frame(8000)))
    step2 = hil.HilCodec().parse(codec.pack_sensor_frame(dataclasses.replace(sample_frame(16000), battery=None)))
    assembler = hil.SensorFrameAssembler()
    frames = [f for f in (assembler.add(m) for m in step1 + step2) if f is not None]
    assert [f.battery is not None for f in frames] == [True, False]
    odometry_of_step1 = step1[1]
    assembler.add(odometry_of_step1)
    frame = assembler.add(step2[-1])
    assert frame.time_usec == 16000 and frame.odometry is None


def test_over_the_link_odometry_every_step_battery_at_5_hz_draining_with_the_rotors(sitl):
    """A half-charged 5 Ah pack: idle, then hover thrust in free air; BATTERY_STATUS on steps 0, 25, 50, 75."""
    proc = sitl("--domain", "fly", "--world", "sky", "--no-perturb", "--battery-start", "0.5",
                "--battery-capacity-mah", "5000")
    client = LockstepClient(proc.port)
    fly = DRIVES.bevel_for_domain("fly")
    hover = hover_motor_command()
    client.run(25, lambda f: (np.zeros(6), fly, hold_arm(f)))
    client.run(51, lambda f: (hover, fly, hold_arm(f)))
    client.close()
    assert all(f.odometry is not None for f in client.steps)
    batteries = {k: f.battery for k, f in enumerate(client.steps) if f.battery is not None}
    assert sorted(batteries) == [0, 25, 50, 75]
    b0, b25, b50, b75 = (batteries[k] for k in (0, 25, 50, 75))
    assert b0.remaining == 0.5 and b0.consumed_mah == 0.0 and b0.current_a == 0.0
    assert b0.voltage_v == pytest.approx(4 * 3.82, abs=0.004)  # OCV of the curve at 50 %, mV resolution
    assert 0.0 < b25.current_a < 1.0  # idle: avionics only
    assert b50.current_a > 20.0 and b75.current_a > 20.0  # the rotors carry the weight
    assert b75.consumed_mah > b50.consumed_mah > b25.consumed_mah
    assert b75.voltage_v < b25.voltage_v < b0.voltage_v  # load sag
    for f in client.steps:
        odo, truth = f.odometry, f.truth
        np.testing.assert_allclose(odo.quat_wxyz, truth.quat_wxyz, atol=1e-6)
        rot = rotation_wxyz(odo.quat_wxyz)
        np.testing.assert_allclose(rot @ odo.vel_body_frd_m_s, truth.vel_ned_m_s, atol=0.006)  # cm/s quantised


"""ODOMETRY (float ground truth) and BATTERY_STATUS on the HIL link: wire conventions, round trips and
the order within a step."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mav_bridge import hil
from tests.unit.sitl.test_hil_codec import decode_all, sample_frame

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

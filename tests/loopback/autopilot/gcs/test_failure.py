"""MAV_CMD_INJECT_FAILURE over loopback (docs/faults.md §1): DENIED + STATUSTEXT while SYS_FAILURE_EN = 0,
UNSUPPORTED + STATUSTEXT for what the vehicle cannot fail, DENIED for NaN / inf parameters, ACCEPTED and forwarded
(one FaultInjection, the command's fields and vehicle time) once enabled; the HIL client's queue to a real plant."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from avvms.bench.gcs_harness import Harness
from mav_bridge import dialect
from mav_bridge.hil import FaultInjection

m = dialect.load()
INJECT = m.MAV_CMD_INJECT_FAILURE
MOTOR, GPS = m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_UNIT_SENSOR_GPS


@pytest.fixture
def injected() -> list[FaultInjection]:
    return []


@pytest.fixture
def harness(tmp_path, injected):
    h = Harness(tmp_path, forward_fault=injected.append)
    try:
        yield h
    finally:
        h.close()


def test_refused_while_disabled_then_accepted_and_forwarded(harness, injected):
    harness.drain()
    ack, _ = harness.command(INJECT, MOTOR, m.FAILURE_TYPE_OFF, 3)
    assert ack.result == m.MAV_RESULT_DENIED
    assert "SYS_FAILURE_EN" in harness.statustext()
    assert injected == []
    harness.params.set("SYS_FAILURE_EN", 1)
    ack, _ = harness.command(INJECT, MOTOR, m.FAILURE_TYPE_WRONG, 3, 0.4)
    assert ack.result == m.MAV_RESULT_ACCEPTED
    assert len(injected) == 1
    fault = injected[0]
    assert (fault.failure_unit, fault.failure_type, fault.instance) == (MOTOR, m.FAILURE_TYPE_WRONG, 3)
    assert abs(fault.value - 0.4) < 1e-6 and fault.time_usec > 0
    ack, _ = harness.command(INJECT, GPS, m.FAILURE_TYPE_OFF, 0)  # NaN param4: the default (not a fraction)
    assert ack.result == m.MAV_RESULT_ACCEPTED and math.isnan(injected[1].value)


@pytest.mark.parametrize("unit, failure_type, instance, needle", [
    (m.FAILURE_UNIT_SENSOR_AIRSPEED, m.FAILURE_TYPE_OFF, 0, "not supported"),
    (GPS, m.FAILURE_TYPE_GARBAGE, 0, "failure type GARBAGE not supported for SENSOR_GPS"),
    (MOTOR, m.FAILURE_TYPE_OFF, 9, "instance 9 outside 0..6"),
])
def test_unsupported_with_the_reason(harness, injected, unit, failure_type, instance, needle):
    harness.params.set("SYS_FAILURE_EN", 1)
    harness.drain()
    ack, _ = harness.command(INJECT, unit, failure_type, instance)
    assert ack.result == m.MAV_RESULT_UNSUPPORTED
    assert needle in harness.statustext()
    assert injected == []


@pytest.mark.parametrize("params, needle", [
    ((math.nan, m.FAILURE_TYPE_OFF, 1), "param1 (failure unit) is NaN"),
    ((MOTOR, math.inf, 1), "param2 (failure type) is infinite"),
    ((MOTOR, m.FAILURE_TYPE_WRONG, 1, math.inf), "param4 (thrust fraction) is infinite"),
    ((MOTOR, m.FAILURE_TYPE_WRONG, 1, 1.5), "param4 (thrust fraction) = 1.5"),
])
def test_nan_inf_out_of_range_denied(harness, injected, params, needle):
    harness.params.set("SYS_FAILURE_EN", 1)
    harness.drain()
    ack, _ = harness.command(INJECT, *params)
    assert ack.result == m.MAV_RESULT_DENIED
    assert needle in harness.statustext()
    assert injected == []


def test_no_plant_link_is_unsupported(tmp_path):
    h = Harness(tmp_path)
    try:
        h.params.set("SYS_FAILURE_EN", 1)
        ack, _ = h.command(INJECT, MOTOR, m.FAILURE_TYPE_OFF, 1)
        assert ack.result == m.MAV_RESULT_UNSUPPORTED
    finally:
        h.close()


def test_hil_client_forwards_a_queued_injection_to_the_plant(tmp_path):
    """`HilClient.send_fault` (from another thread, as the GCS side may) reaches a real `avvms sitl`: the plant
    applies it from its next step (its fault log) and its HIL_GPS stops."""
    from autopilot.hil_client import HilClient
    from sitl.faults import FAULT_LOG_NAME, read_fault_log
    from tests.support.processes import start_sitl

    plant = start_sitl(["--speed", "0", "--domain", "fly", "--log-dir", str(tmp_path)], tmp_path)
    client = HilClient(plant.url)
    frames, gps_after = [], []

    def step(frame):
        frames.append(frame.time_usec)
        if len(frames) == 50:
            threading.Thread(target=client.send_fault, args=(FaultInjection(frame.time_usec, GPS, m.FAILURE_TYPE_OFF,
                                                                             0),)).start()
        if len(frames) > 60 and frame.gps is not None:
            gps_after.append(frame.time_usec)
        return np.zeros(6), np.zeros(6), np.zeros(6)

    try:
        client.run(step, lambda: len(frames) >= 120)
    finally:
        plant.stop()
    rows = read_fault_log(tmp_path / FAULT_LOG_NAME)
    assert [(r.unit, r.failure_type) for r in rows] == [(GPS, m.FAILURE_TYPE_OFF)] and client.faults_sent == 1
    assert frames[49] * 1e-6 < rows[0].t_s <= frames[52] * 1e-6  # sent before the answer to frame 50 or 51
    assert gps_after == []  # 60 steps without HIL_GPS (it comes every 12th otherwise)

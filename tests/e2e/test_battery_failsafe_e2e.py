"""Low-battery failsafe against the real sitl + autopilot (issue 4 item 7): the plant's pack starts just above
BAT_LOW_THR with a small capacity, so hovering drains it across the low threshold (a warning STATUSTEXT) and then
across BAT_CRIT_THR (raised to 0.12 here so it comes within seconds), whose action COM_LOW_BAT_ACT = LAND lands
the vehicle, which disarms on the ground. Waits for the vehicle count vehicle time."""

from __future__ import annotations

import math
import struct

import pytest

from autopilot.modes.navigation import decode_custom_mode
from tests.e2e.conftest import ready_gcs, start_stack
from tests.support.vehicle_time import VehicleClock

ACTION_LAND = struct.unpack("<f", struct.pack("<i", 3))[0]  # INT32 parameter, bytewise


@pytest.fixture(scope="module")
def low_battery(tmp_path_factory):
    stack = start_stack(tmp_path_factory.mktemp("bat"), domain="fly",
                        sitl_args=("--battery-start", "0.16", "--battery-capacity-mah", "3000"))
    try:
        with ready_gcs(stack) as g:
            yield g
    finally:
        stack.stop()


def test_low_then_critical_battery_lands_and_disarms(low_battery):
    gcs, clock = low_battery, VehicleClock(low_battery.conn)
    gcs.mav.param_set_send(1, 1, b"BAT_CRIT_THR", 0.12, 9)
    assert abs(gcs.wait("PARAM_VALUE", lambda m: m.param_id == "BAT_CRIT_THR", timeout_s=3.0).param_value - 0.12) < 1e-6
    gcs.mav.param_set_send(1, 1, b"COM_LOW_BAT_ACT", ACTION_LAND, 6)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "COM_LOW_BAT_ACT", timeout_s=3.0) is not None
    start = clock.wait_msg("BATTERY_STATUS", vehicle_timeout_s=5.0)
    assert 14 < start.battery_remaining <= 16  # percent, above the low threshold
    ground_z = gcs.wait("LOCAL_POSITION_NED").z
    assert gcs.command_ack(400, 1).result == 0
    assert gcs.command_ack(22, 0, 0, 0, math.nan, math.nan, math.nan, 2.0).result == 0
    low = clock.wait_msg("STATUSTEXT", lambda m: "battery low" in m.text, vehicle_timeout_s=30.0)
    assert low is not None and "WARN" in low.text
    critical = clock.wait_msg("STATUSTEXT", lambda m: "battery critical" in m.text, vehicle_timeout_s=30.0)
    assert critical is not None and critical.severity == 2
    assert gcs.whole_statustext(critical).endswith("action LAND")
    hb = clock.wait_msg("HEARTBEAT", lambda m: m.get_srcSystem() == 1 and
                        decode_custom_mode(m.custom_mode)[:2] == (4, 6), vehicle_timeout_s=3.0)
    assert hb is not None and hb.base_mode & 128  # AUTO.LAND, still armed
    battery, here = clock.wait_msg("BATTERY_STATUS", vehicle_timeout_s=3.0), gcs.wait("LOCAL_POSITION_NED")
    print(f"critical: {battery.battery_remaining} %, {battery.current_battery / 100:.1f} A, "
          f"{ground_z - here.z:.2f} m above the ground")
    assert battery.battery_remaining <= 12 and battery.current_battery > 5000  # > 50 A: drawn by the rotors (cA)
    assert here.z < ground_z - 1.0  # in the air when it fired
    assert clock.wait_msg("HEARTBEAT", lambda m: m.get_srcSystem() == 1 and not m.base_mode & 128,
                          vehicle_timeout_s=30.0)
    assert abs(gcs.wait("LOCAL_POSITION_NED").z - ground_z) < 0.2  # landed where it took off

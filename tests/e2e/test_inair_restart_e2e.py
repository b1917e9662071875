"""In-air restart over the real processes (issue 12 item 7, docs/crash_safety.md §1): the autopilot is SIGKILLed
while the vehicle hovers in HOLD and started again with the same flags and --log-dir. It reconnects to the plant
(which holds its step until answered), reloads the parameters and the mission, finds from its sensors that it flies,
comes up armed in HOLD where it is, says so in a STATUSTEXT and holds. The altitude lost and the hold error are read
from the plant's truth log; the vehicle time does not jump across the outage (lockstep: no answer, no step)."""

from __future__ import annotations

import csv
import math
import re
import time

import numpy as np
import pytest

from autopilot.mission.store import Cmd, MissionItem
from autopilot.modes.navigation import decode_custom_mode
from mav_bridge.frames import Frame
from tests.e2e.conftest import ready_gcs, start_stack
from tests.support.vehicle_time import VehicleClock

TAKEOFF, HOLD = (4, 2), (4, 3)  # AUTO.TAKEOFF, AUTO.LOITER (main, sub)
CRUISE_M_S = 1.5  # a parameter set before the crash, read back after it
HOVER_ALT_M = 2.0


def _mission(n: int) -> list[MissionItem]:
    """n local waypoints around the start (kept, never flown)."""
    return [MissionItem(seq=i, frame=int(Frame.LOCAL_NED), command=int(Cmd.NAV_WAYPOINT), x=int(i * 1e4), y=0,
                        z=-HOVER_ALT_M) for i in range(n)]


def _truth(path) -> np.ndarray:
    """(t_s, x, y, z) rows of the plant's truth log."""
    with open(path, newline="") as f:
        rows = [(float(r["t_s"]), float(r["x"]), float(r["y"]), float(r["z"])) for r in csv.DictReader(f)]
    return np.array(rows)


@pytest.fixture
def hovering(tmp_path):
    """A FLY stack hovering in HOLD at HOVER_ALT_M, with a parameter set and a mission uploaded."""
    stack = start_stack(tmp_path, domain="fly")
    try:
        with ready_gcs(stack) as gcs:
            gcs.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", CRUISE_M_S, 9)
            assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE", timeout_s=5.0) is not None
            gcs.upload_mission(_mission(3))
            assert gcs.command_ack(400, 1).result == 0  # arm
            assert gcs.command_ack(22, 0, 0, 0, math.nan, math.nan, math.nan, HOVER_ALT_M).result == 0  # take off
            for mode in (TAKEOFF, HOLD):  # climbing, then holding at the take-off altitude
                assert gcs.wait("HEARTBEAT", lambda m, mode=mode: m.get_srcSystem() == 1 and
                                decode_custom_mode(m.custom_mode)[:2] == mode, timeout_s=60.0) is not None
            VehicleClock(gcs.conn).wait_s(3.0)  # settled in the hold
            yield stack, gcs
    finally:
        stack.stop()


def test_sigkill_while_hovering_then_restart_holds_in_the_air(hovering):
    stack, gcs = hovering
    clock = VehicleClock(gcs.conn)
    hold = gcs.wait("LOCAL_POSITION_NED")
    t_kill_s = clock.now_s()
    first = stack.endpoints.autopilot
    first.process.kill()
    first.process.wait()
    wall_kill = time.monotonic()
    restarted = stack.group.start("autopilot-restarted", first.argv[3:])  # python -m avvms <the same flags>
    text = gcs.wait("STATUSTEXT", lambda m: m.text.startswith("In-air restart"), timeout_s=60.0)
    assert text is not None, restarted.log_path.read_text()[-3000:]
    outage_wall_s = time.monotonic() - wall_kill
    assert text.severity == 2  # MAV_SEVERITY_CRITICAL
    hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1 and m.base_mode & 128, timeout_s=10.0)
    assert hb is not None and decode_custom_mode(hb.custom_mode)[:2] == HOLD  # armed, HOLD
    t_back_s = clock.now_s()
    clock.wait_s(5.0)
    gcs.mav.param_request_read_send(1, 1, b"MPC_XY_CRUISE", -1)
    cruise = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE", timeout_s=5.0)
    assert cruise is not None and abs(cruise.param_value - CRUISE_M_S) < 1e-6  # reloaded from params.json
    gcs.mav.mission_request_list_send(1, 1, 0)
    count = gcs.wait("MISSION_COUNT", timeout_s=5.0)
    assert count is not None and count.count == 3  # reloaded from mission.json
    stack.stop()  # SIGTERM: the plant writes its whole truth log
    truth = _truth(stack.log_dir / "ap" / "truth.csv")
    t = truth[:, 0]
    before = truth[(t > t_kill_s - 1.0) & (t <= t_kill_s)]
    after = truth[(t > t_kill_s) & (t <= t_kill_s + 5.0)]
    z_hold = float(before[:, 3].mean())
    drop_m = float(after[:, 3].max()) - z_hold  # NED: down is +z
    settled = truth[(t > t_back_s + 2.0) & (t <= t_back_s + 5.0)]
    hold_err_m = float(np.max(np.linalg.norm(settled[:, 1:4] - before[:, 1:4].mean(axis=0), axis=1)))
    step_s = float(np.max(np.diff(t[(t > t_kill_s - 1.0) & (t <= t_kill_s + 5.0)])))
    taken_over_s = float(re.search(r"t=([0-9.]+) s", text.text).group(1)) - t_kill_s
    print(f"in-air restart: outage {outage_wall_s:.1f} s wall, taken over {taken_over_s * 1e3:.0f} ms of vehicle "
          f"time after the last GCS sample, largest step {step_s * 1e3:.1f} ms, altitude lost {drop_m * 100:.1f} cm, "
          f"hold error {hold_err_m * 100:.1f} cm (GCS hold at z {hold.z:.2f} m)")
    assert step_s < 0.0081  # no vehicle time passes without an answer: every step is one 8 ms period
    assert taken_over_s < 0.3  # measured 0.09 s: three IMU frames and the next 10 Hz GPS fix, plus the GCS lag
    assert drop_m < 0.12  # measured 6.5 cm: 1 cm while the rotors are held, the rest while the new EKF settles
    assert hold_err_m < 0.25  # measured 12 cm (the new EKF's first attitude and velocity)

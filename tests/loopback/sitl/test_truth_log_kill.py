"""A SIGKILLed `avvms sitl` leaves its truth log and fault log readable up to their last flush (issue 12 item 7,
docs/hil.md §8): the truth log is written in whole lines once per second of vehicle time, the fault log row by
row."""

from __future__ import annotations

import csv
import math
import signal

import numpy as np

from autopilot.vehicle.loader import load_description
from avvms.scenarios.report import load_truth
from mav_bridge import dialect
from mav_bridge.hil import FaultInjection
from sitl.faults import FAULT_LOG_NAME, read_fault_log
from sitl.truth_log import COLUMNS, FLUSH_PERIOD_US
from tests.support.processes import LockstepClient, start_sitl

m = dialect.load()
DESC = load_description()
DRIVE = DESC.drives.bevel_for_domain("drive")
STEPS = 300  # 2.4 s of vehicle time: rows 0 .. 2.4 s written, flushed up to 2.0 s
PERIOD_US = 8000


def test_a_killed_plant_leaves_its_logs_readable_up_to_the_last_flush(tmp_path):
    proc = start_sitl(["--speed", "0", "--domain", "drive", "--seed", "2", "--log-dir", str(tmp_path)], tmp_path)
    try:
        client = LockstepClient(proc.port)
        stow = np.array(DESC.arm.stow_rad)
        client.run(STEPS // 2, lambda f: (np.full(6, 0.2), DRIVE, 10.0 * (stow - f.joints.position_rad)))
        t_fault = client.current().time_usec
        client.send_raw(client.codec.pack_fault_injection(
            FaultInjection(t_fault, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OFF, 5, math.nan)))
        client.run(STEPS // 2, lambda f: (np.full(6, 0.2), DRIVE, 10.0 * (stow - f.joints.position_rad)))
        proc.proc.send_signal(signal.SIGKILL)
        proc.proc.wait(timeout=10)
        client.close()
    finally:
        proc.stop()
    assert proc.proc.returncode == -signal.SIGKILL
    path = tmp_path / "truth.csv"
    flushed = STEPS * PERIOD_US // FLUSH_PERIOD_US * FLUSH_PERIOD_US  # the last flush: the row at 2.0 s
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == COLUMNS and all(len(row) == len(COLUMNS) for row in rows[1:])
    steps = np.rint(np.array([float(row[0]) for row in rows[1:]]) * 1e6).astype(int)
    assert np.array_equal(steps, np.arange(0, flushed + 1, PERIOD_US))  # monotonic, none lost before the flush
    truth = load_truth(path)  # the project's reader: the same rows, all numbers
    assert len(truth["t_s"]) == len(steps) and np.all(np.isfinite(truth["x"])) and np.all(np.diff(truth["t_s"]) > 0)
    faults = read_fault_log(tmp_path / FAULT_LOG_NAME)
    assert [(r.t_s, r.unit, r.failure_type, r.instance) for r in faults] == [
        (t_fault / 1e6, m.FAILURE_UNIT_SYSTEM_MOTOR, m.FAILURE_TYPE_OFF, 5)]

"""`PlantStepper` in process: what the frame of a step does not need (the truth-log row, the battery on steps whose
frame does not report it) waits for `finish_step`; `advance` and `close` run it if the caller did not, each step's
work once and in order."""

from __future__ import annotations

import numpy as np

from mav_bridge.defaults import DEFAULT_HOME
from sitl.stepper import PlantConfig, build_stepper


def test_the_rest_of_a_step_waits_for_finish_step_and_runs_once(tmp_path):
    stepper, desc = build_stepper(PlantConfig(home=DEFAULT_HOME, domain="drive",
                                              truth_log_path=str(tmp_path / "truth.csv")))
    drive = desc.drives.bevel_for_domain("drive")
    log, suite = stepper.truth_log, stepper.suite
    assert log.rows == 0  # the initial state's row too
    stepper.finish_step()
    stepper.finish_step()
    assert log.rows == 1 and stepper.battery_data.steps == 0
    assert stepper.advance(np.full(6, 0.2), drive, np.zeros(6))
    assert not suite.uses_battery(1)
    assert log.rows == 1 and stepper.battery_data.steps == 0  # step 1's frame reports no battery: both wait
    stepper.finish_step()
    assert log.rows == 2 and stepper.battery_data.steps == 1
    for k in range(2, 6):
        assert stepper.advance(np.full(6, 0.2), drive, np.zeros(6))  # the previous step's rest first
        assert log.rows == k and stepper.battery_data.steps == (k if suite.uses_battery(k) else k - 1)
    assert suite.uses_battery(5)  # its frame carries the battery integrated over steps 1-5
    stepper.close()
    stepper.close()
    assert log.rows == 6 and stepper.battery_data.steps == 5

"""The loop flies on the estimator it is configured with (in-process plant stepper, real HIL encoding): the paper
script starts only once the EKF has converged, at once with the truth estimator on a truth link; the recorder
rows carry the estimate at the frame's vehicle time."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.loop import AutopilotConfig, AutopilotLoop
from autopilot.modes.navigation import Domain
from autopilot.scenarios.paper import PaperPlan, PaperScript
from avvms.scenarios.report import load_series
from mav_bridge.defaults import DEFAULT_HOME
from mav_bridge.hil import HilCodec, SensorFrameAssembler
from sitl.stepper import PlantConfig, build_stepper

DT_S = 0.008


def fly(estimator: str, n_steps: int, tmp_path, truth_link: bool = False,
        plan: PaperPlan | None = None) -> tuple[list, list, AutopilotLoop]:
    """(per step: the estimate's converged flag or None, the script's phase) over `n_steps` of the paper start."""
    stepper, desc = build_stepper(PlantConfig(home=DEFAULT_HOME, world="amphibious", domain="drive",
                                              truth_link=truth_link))
    script = PaperScript(desc, plan, dt_s=DT_S)
    loop = AutopilotLoop(desc, AutopilotConfig(domain=Domain.DRIVE, controller="smc", control_period_s=DT_S,
                                               estimator=estimator, record_path=tmp_path / "ts.csv"), script)
    estimates: list = []
    update = loop.estimator.update
    loop.estimator.update = lambda frame: estimates.append(update(frame)) or estimates[-1]  # observe, not replace
    codec, assembler = HilCodec(), SensorFrameAssembler()
    converged, phases = [], []
    for _ in range(n_steps):
        frame = None
        for msg in codec.parse(stepper.frame_bytes):
            frame = assembler.add(msg) or frame
        motor, bevel, torque = loop.step(frame)
        stepper.advance(motor, np.clip(bevel, -np.pi, np.pi), torque)
        converged.append(None if estimates[-1] is None else estimates[-1].status.converged)
        phases.append(script.phase)
    loop.recorder.close()
    return converged, phases, loop


def test_the_script_waits_for_the_ekf_to_converge(tmp_path):
    converged, phases, loop = fly("ekf", 60, tmp_path)
    assert loop.estimator.name == "ekf"
    first = converged.index(True)
    assert 0 < first < 50  # measured: no estimate for 12 steps, converged at step 24 (0.19 s) on the plateau
    assert set(phases[:first]) == {"start"} and phases.index("settle") <= first + 1  # armed as soon as converged
    series = load_series(tmp_path / "ts.csv")
    assert series["t"].size >= 60 - first and np.all(np.diff(series["t"]) == pytest.approx(DT_S))


def test_the_truth_estimator_on_a_truth_link_starts_the_script_at_once(tmp_path):
    converged, phases, loop = fly("truth", 5, tmp_path, truth_link=True)
    assert loop.estimator.name == "truth" and converged == [True] * 5
    assert phases[1:] == ["settle"] * 4  # armed at the second step, as before the estimator choice


def test_an_unscored_phase_that_does_not_end_aborts_the_script(tmp_path):
    """`PaperPlan.phase_timeout_s`: an unscored phase still running after it ends the script as failed (a campaign run
    lost in the air would otherwise wait in "drop" for a water it never reaches). Here the 1 s settle outlasts a
    0.2 s budget: the script fails 0.2 s into it, one step past the budget."""
    _, phases, loop = fly("ekf", 100, tmp_path, plan=PaperPlan(phase_timeout_s=0.2))
    assert "settle" in phases and phases[-1] == "failed" and loop.script.finished
    first_settle, first_failed = phases.index("settle"), phases.index("failed")
    assert (first_failed - first_settle) * DT_S == pytest.approx(0.2 + DT_S, abs=DT_S)

"""The plant's energy in report.json (docs/power.md §4): per phase, per run and per script phase from the truth log's
cumulative energy, through the real recorder and truth-log CSV files, and on to the campaign's figures and table; a
truth log without the energy columns (before issue 13) still scores, without energy keys."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from avvms.campaign.table import markdown_table
from avvms.campaign.worker import result_of_report
from avvms.scenarios.report import controller_report, phase_metrics, scored_series
from sitl.truth_log import COLUMNS
from tests.unit.avvms.scenarios.test_report import DT_US, config, write_recorder, write_truth

# script phase -> (rows, pack power W): the autopilot's rows 50-54 are lost (their steps' energy is still counted)
PHASES = {"start": (range(0, 5), 10.0), "land": (range(5, 40), 20.0), "to_fly": (range(40, 45), 100.0),
          "air": (range(45, 80), 1000.0), "water": (range(80, 100), 300.0)}
DT_S = DT_US / 1e6


def phase_of(k: int) -> str:
    return next(name for name, (rows, _) in PHASES.items() if k in rows)


def power_of(k: int) -> float:
    return PHASES[phase_of(k)][1]


def write_energy_truth(path, steps) -> None:
    """A truth log with every column (sitl.truth_log.COLUMNS): the motion of `config`, bevels 1 rad, the pack power of
    each step's phase and its running energy."""
    energy = 0.0
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for k in steps:
            q = config([0.01 * k, 0.0, -1.0])
            ee = np.r_[q[:3] + [1.0, 0.0, 0.5], q[3:7]]
            power = power_of(k) if k else 0.0
            energy += power * DT_S
            w.writerow([repr(k * DT_S), *(repr(float(x)) for x in np.r_[q[:7], np.zeros(6), q[7:], ee]), 1, 0.0,
                        *[repr(1.0)] * 6, repr(power), repr(energy)])


def test_energy_per_phase_adds_up_to_the_run_and_mean_power_is_energy_over_time(tmp_path):
    kept = [k for k in range(100) if k not in range(50, 55)]
    write_recorder(tmp_path / "ts.csv", kept, phase_of, lambda k: config([0.01 * k, 0.0, -1.0]),
                   lambda k: config([0.01 * k, 0.0, -1.0]))
    write_energy_truth(tmp_path / "truth.csv", range(100))
    joined, counts = scored_series(tmp_path, tmp_path / "ts.csv")
    report = controller_report(joined, counts, wall_s=1.0)
    total_wh = sum(power_of(k) for k in range(1, 100)) * DT_S / 3600.0
    assert report["energy_wh"] == pytest.approx(total_wh, rel=1e-12)
    assert report["mean_power_w"] * report["sim_s"] / 3600.0 == pytest.approx(total_wh, rel=1e-12)
    by_phase = report["energy_by_phase_wh"]
    assert list(by_phase) == list(PHASES)  # every script phase, in order
    assert sum(by_phase.values()) == pytest.approx(report["energy_wh"], rel=1e-12)
    for name, (rows, power) in PHASES.items():
        steps = len([k for k in rows if k > 0])  # row 0 has no step before it
        assert by_phase[name] == pytest.approx(steps * power * DT_S / 3600.0, rel=1e-9), name
    for name in ("land", "air", "water"):
        figures = report["phases"][name]
        assert figures["energy_wh"] == by_phase[name]
        assert figures["mean_power_w"] == pytest.approx(PHASES[name][1], rel=1e-9)  # the lost rows' steps included
    result = result_of_report(_task(), {"controllers": {"smc": report}}, 1.0)
    assert result["figures"]["total.energy_wh"] == report["energy_wh"]
    assert result["figures"]["air.energy_wh"] == by_phase["air"]
    campaign = {"controllers": ["smc"], "summary": {"smc": {"runs": 1, "success_rate": 1.0, "figures": {
        name: {"median": value, "p95": value} for name, value in result["figures"].items()}}}}
    table = markdown_table(campaign)
    assert "| total | battery energy (plant), whole run | " in table and " Wh / " in table


def test_a_truth_log_without_energy_columns_scores_without_energy(tmp_path):
    write_recorder(tmp_path / "ts.csv", range(100), phase_of, lambda k: config([0.01 * k, 0.0, -1.0]),
                   lambda k: config([0.01 * k, 0.0, -1.0]))
    write_truth(tmp_path / "truth.csv", range(100), lambda k: config([0.01 * k, 0.0, -1.0]))
    joined, counts = scored_series(tmp_path, tmp_path / "ts.csv")
    report = controller_report(joined, counts, wall_s=1.0)
    assert "energy_wh" not in report and "energy_by_phase_wh" not in report
    assert "energy_wh" not in phase_metrics(joined, "air")
    assert "power_w" not in joined and "beta0" not in joined  # so no bevel and power plot (its PNG: test_paper.py)


def _task():
    from avvms.campaign.tasks import RunTask

    return RunTask("paper", 1, "smc", "ekf", None, 10.0, "/tmp/run")

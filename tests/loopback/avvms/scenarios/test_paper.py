"""Issue 3 item 10: the paper scenario through the real processes over the HIL link, SMC and the paper's PID.

Targets are the paper's reported bounds (docs/paper.md §2): land and air vehicle position <= 0.05 m and
orientation <= 2 deg; in water end effector <= 0.15 m and <= 3 deg, joints <= 2 deg; SMC better than the paper's
plain PID (`pid-plain`) in every phase. The fair PID baseline (`pid`) is compared over many seeds by the campaign
(docs/campaign.md), not on one seed here. Every error is against the plant's truth log with the default EKF. The run
also sets a parameter the mission does not use (`--param RTL_RETURN_ALT=12.5`: it reaches the autopilots and
report.json) and reports the plant's energy (issue 13, docs/power.md §4).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.processes import REPO_ROOT

ROOT = REPO_ROOT
PARAM = "RTL_RETURN_ALT=12.5"  # RTL only: the scripted mission flies the same with it


def _fly_paper(out: Path, *args: str) -> dict:
    """`avvms scenario run paper` into `out` with `args`; its report.json (with `_out`)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "avvms", "scenario", "run", "paper", "--out", str(out), *args],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data = json.loads((out / "report.json").read_text())
    data["_out"] = str(out)
    return data


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory) -> tuple[dict, dict]:
    """Seed 1 of the paper mission: SMC and the paper's PID at the fixed bevels, flown at the same time (`report`),
    then SMC with the energy-optimal bevels (`energy_report`, issue 13; after the first, so that no more than two
    flights load the machine)."""
    out, energy_out = tmp_path_factory.mktemp("paper"), tmp_path_factory.mktemp("paper-energy")
    fixed = _fly_paper(out, "--controller", "smc,pid-plain", "--param", PARAM)
    return fixed, _fly_paper(energy_out, "--controller", "smc", "--param", "CA_BEVEL_OPT=energy")


@pytest.fixture(scope="module")
def report(paper_runs) -> dict:
    return paper_runs[0]


@pytest.fixture(scope="module")
def energy_report(paper_runs) -> dict:
    return paper_runs[1]


def test_report_has_the_contract_keys_and_outputs(report):
    assert report["scenario"] == "paper" and report["seed"] == 1
    out = Path(report["_out"])
    for ctrl in ("smc", "pid-plain"):
        c = report["controllers"][ctrl]
        assert c["sim_s"] > 72.0 and c["wall_s"] > 0 and c["real_time_factor"] > 0
        assert set(c["phases"]) == {"land", "air", "water"}
        assert (out / ctrl / "timeseries.csv").stat().st_size > 0
        for fig in ("vehicle_position", "vehicle_orientation", "end_effector", "joints", "control", "bevels_power"):
            assert (out / ctrl / f"{ctrl}_{fig}.png").stat().st_size > 1000


def test_the_param_reaches_every_autopilot_and_the_report(report):
    assert report["params"] == {"RTL_RETURN_ALT": 12.5}
    for ctrl in ("smc", "pid-plain"):  # the autopilot's own parameter file: what it stored and flew with
        assert json.loads((Path(report["_out"]) / ctrl / "params.json").read_text())["RTL_RETURN_ALT"] == 12.5


def test_the_plants_energy_per_phase_adds_up_and_is_mean_power_over_time(report):
    """Issue 13 item 1: the battery energy from the plant's truth log. Seed 1 measured (smc / pid-plain): whole run
    23.7 / 19.1 Wh; mean power land 15.3 / 15.7 W (servos, avionics, wheels), air 1516 / 984 W (rotors at the fixed
    70 deg bevels; the plain PID sits on the ground for the first 13 s of it), water 37.2 / 35.3 W."""
    for ctrl in ("smc", "pid-plain"):
        c = report["controllers"][ctrl]
        by_phase = c["energy_by_phase_wh"]
        assert sum(by_phase.values()) == pytest.approx(c["energy_wh"], rel=1e-9)
        assert c["mean_power_w"] * c["sim_s"] / 3600.0 == pytest.approx(c["energy_wh"], rel=1e-9)
        for phase, figures in c["phases"].items():
            assert figures["energy_wh"] == by_phase[phase]
            # mean power over the phase's steps: its duration_s is one 8 ms step shorter
            assert figures["mean_power_w"] * figures["duration_s"] / 3600.0 == pytest.approx(figures["energy_wh"],
                                                                                              rel=2e-3)
        power = {phase: figures["mean_power_w"] for phase, figures in c["phases"].items()}
        assert 12.0 < power["land"] < 20.0 and 28.0 < power["water"] < 48.0, (ctrl, power)
        assert (1300.0 < power["air"] < 1750.0) if ctrl == "smc" else (800.0 < power["air"] < 1200.0), (ctrl, power)


def test_smc_meets_the_papers_bounds(report):
    ph = report["controllers"]["smc"]["phases"]
    for phase in ("land", "air"):
        assert ph[phase]["vehicle_pos_err_max_m"] <= 0.05, phase
        assert ph[phase]["vehicle_att_err_max_deg"] <= 2.0, phase
    assert ph["water"]["ee_pos_err_max_m"] <= 0.15
    assert ph["water"]["ee_att_err_max_deg"] <= 3.0
    assert ph["water"]["joint_err_max_deg"] <= 2.0


def test_smc_is_better_than_the_papers_pid_in_every_phase(report):
    """Against truth and on the control error (the estimate vs the reference). On land the position error of both
    controllers is the EKF's and they tie (seed 1, max / RMS against truth: smc 2.38 / 0.98 cm, pid 2.15 / 0.94 cm;
    est_pos_err 2.4 / 1.1 cm for both), so land is compared on heading (RMS smc 0.47 deg, pid 0.83 deg)."""
    smc, pid = report["controllers"]["smc"]["phases"], report["controllers"]["pid-plain"]["phases"]
    keys = (("land", ("vehicle_att_err_rms_deg", "ctrl_vehicle_att_err_rms_deg")),
            ("air", ("vehicle_pos_err_max_m", "ctrl_vehicle_pos_err_max_m")),
            ("water", ("ee_pos_err_max_m", "ee_att_err_max_deg", "joint_err_max_deg", "ctrl_ee_pos_err_max_m",
                       "ctrl_ee_att_err_max_deg", "ctrl_joint_err_max_deg")))
    for phase, names in keys:
        for key in names:
            assert smc[phase][key] < pid[phase][key], (phase, key, smc[phase][key], pid[phase][key])


def test_scored_against_plant_truth_with_the_ekf(report):
    """The default estimator is the EKF, and the report splits the error: estimation (estimate vs truth) and
    control (estimate vs reference); seed 1 measured est_pos_err_max land 2.4 cm, air 2.5 cm, water 2.3 cm."""
    assert report["estimator"] == "ekf"
    for ctrl in ("smc", "pid-plain"):
        c = report["controllers"][ctrl]
        assert c["truth_join"]["joined_rows"] > 0.95 * c["truth_join"]["autopilot_rows"]
        for phase in ("land", "air", "water"):
            assert c["phases"][phase]["est_pos_err_max_m"] < 0.04, (ctrl, phase)
            assert c["phases"][phase]["est_att_err_max_deg"] < 1.0, (ctrl, phase)


def test_the_drawn_factors_reach_the_plant_and_the_report(report):
    """report.json's `drawn_factors` are what the scenario's plant drew (`avvms sitl --log-dir` records them): the
    same factors as the plant built in process from the same seed, whose true parameters they scale."""
    from mav_bridge.defaults import DEFAULT_HOME
    from sitl.stepper import PlantConfig, build_stepper

    stepper, nominal = build_stepper(PlantConfig(home=DEFAULT_HOME, seed=report["seed"]))
    model = stepper.plant.model
    drawn = report["drawn_factors"]
    assert drawn == {name: list(values) for name, values in model.perturbation.items()}
    assert model.description.body.mass_kg == nominal.body.mass_kg * drawn["body_mass"][0]
    assert 0.8 <= drawn["body_mass"][0] <= 1.2 and drawn["body_mass"][0] != 1.0
    settings = report["plant_draw"]
    assert settings["seed"] == 1 and settings["perturbed"] and settings["spreads"]["rigid"] == 0.2
    assert settings["current_ned_m_s"] == [0.35, 0.1, 0.0] and settings["wind_ned_m_s"] == [0.0, 0.0, 0.0]


def test_no_single_step_effort_spike(report):
    """Issue 11 items 5 and 7: no commanded effort peaks above 3x its phase's 99th percentile, for every controller and
    phase, on the body force, the body moment and the joint torques. Seed 1 measured the largest peak / p99 at 1.43
    (smc air moment, pid-plain land moment); before the hover-window blend (docs/trajectory.md (4.2)) the SMC's water
    force peaked at 201.7 N, 14.6x its p99, and the joint torque at 6.6 N m, 15x."""
    for ctrl, c in report["controllers"].items():
        for phase, figures in c["phases"].items():
            for quantity in ("force_{}_n", "moment_{}_n_m", "joint_{}_n_m"):
                peak, p99 = (figures["effort_" + quantity.format(stat)] for stat in ("peak", "p99"))
                assert 0.0 < p99 and peak <= 3.0 * p99, (ctrl, phase, quantity, peak, p99)


def test_the_vehicle_enters_the_water_level_and_stays_upright_until_the_dive_ends(report):
    """Water entry (docs/paper.md §3.1), SMC, against the plant's truth: the hull touches the water level, the held
    FLY -> SWIM keeps it level through the splash, and the bevel turn leaves it recoverable. Seed 1, max |roll|,
    |pitch| measured: 1.3 deg from descend to the touch, 3.8 deg in the hold's first 0.5 s (before this entry,
    passive there: 19 deg), 29.2 deg from to_swim to the end of submerge (the passive bevel turn; before: 35.8 deg,
    and 60-80 deg with the water phase lost on 6 of 30 seeds), 0.3 deg in the dive's last second."""
    import csv

    import numpy as np

    from autopilot.vehicle.angles import euler_of

    out = Path(report["_out"]) / "smc"
    with (out / "timeseries.csv").open() as f:
        rows = [(float(r["t"]), r["phase"]) for r in csv.DictReader(f)]
    start = {}
    for t, phase in rows:
        start.setdefault(phase, t)
    assert {"hover", "touchdown", "drop", "to_swim", "level", "submerge", "deploy"} <= set(start)
    truth = np.loadtxt(out / "truth.csv", delimiter=",", skiprows=1, usecols=(0, 4, 5, 6, 7))
    tilt = np.rad2deg(np.max(np.abs(euler_of(truth[:, 1:5])[:, :2]), axis=1))

    def max_tilt(t0: float, t1: float) -> float:
        return float(np.max(tilt[(truth[:, 0] >= t0) & (truth[:, 0] < t1)]))

    assert max_tilt(start["descend"], start["to_swim"]) <= 3.0
    assert max_tilt(start["to_swim"], start["to_swim"] + 0.5) <= 6.0
    assert max_tilt(start["to_swim"], start["deploy"]) <= 35.0
    assert max_tilt(start["deploy"] - 1.0, start["deploy"]) <= 1.0  # level when the dive ends


def test_energy_bevels_save_a_fifth_of_the_missions_energy_at_equal_tracking(report, energy_report):
    """Issue 13's regression on seed 1 (docs/allocation.md §6): SMC with `CA_BEVEL_OPT=energy` against the fixed
    bevels, energy from the plant's power model (docs/power.md). Measured (energy / fixed): the whole mission 17.71 /
    23.65 Wh = 0.749 (16 seeds: 0.733-0.782), the air phase 0.744 (1128 W against 1517 W mean: the rotors' tilt no
    longer cancels itself), land identical; the allocation saturated on 8.5 % of the air steps against 49.8 %; every
    max error of the paper's bounds within 10 % of the fixed run's (largest ratio 0.999, the water EE attitude)."""
    fixed, energy = report["controllers"]["smc"], energy_report["controllers"]["smc"]
    assert energy_report["params"] == {"CA_BEVEL_OPT": 1.0}
    assert energy["energy_wh"] <= 0.79 * fixed["energy_wh"], (energy["energy_wh"], fixed["energy_wh"])
    f_ph, e_ph = fixed["phases"], energy["phases"]
    assert e_ph["air"]["energy_wh"] <= 0.79 * f_ph["air"]["energy_wh"]
    assert e_ph["land"]["energy_wh"] == pytest.approx(f_ph["land"]["energy_wh"], rel=1e-6)  # DRIVE: no bevels to pick
    assert e_ph["air"]["saturation_frac"] <= 0.15 < 0.35 <= f_ph["air"]["saturation_frac"]
    bounded = {"land": ("vehicle_pos_err_max_m", "vehicle_att_err_max_deg"),
               "air": ("vehicle_pos_err_max_m", "vehicle_att_err_max_deg"),
               "water": ("ee_pos_err_max_m", "ee_att_err_max_deg", "joint_err_max_deg", "ctrl_ee_pos_err_max_m",
                         "ctrl_ee_att_err_max_deg", "ctrl_joint_err_max_deg")}
    for phase, names in bounded.items():
        for key in names:
            assert e_ph[phase][key] <= 1.10 * f_ph[phase][key], (phase, key, e_ph[phase][key], f_ph[phase][key])

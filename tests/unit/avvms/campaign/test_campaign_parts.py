"""The campaign's pure parts: seed and controller lists, the cut of a shortened run, statistics and success
against the paper's bounds, the CSV, the factor correlation plots and the plain progress lines."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from avvms.campaign.aggregate import campaign_summary, csv_text, run_success
from avvms.campaign.plots import factor_scatter, most_correlated
from avvms.campaign.progress import Progress
from avvms.campaign.tasks import parse_controllers, parse_seeds
from avvms.campaign.worker import flatten
from avvms.scenarios.report import completed_phases, truncated


def test_seed_lists_and_ranges():
    assert parse_seeds("1-3") == [1, 2, 3]
    assert parse_seeds("1,4,7-9") == [1, 4, 7, 8, 9]
    assert parse_seeds("5, 2,2-3") == [2, 3, 5]
    for bad in ("", "a", "3-1", "1-", "-2"):
        with pytest.raises(ValueError):
            parse_seeds(bad)


def test_controller_lists_take_the_known_names():
    known = ("smc", "pid", "pid-plain")
    assert parse_controllers("smc,pid-plain,smc", known) == ["smc", "pid-plain"]
    for bad in ("", "smc,lqr"):
        with pytest.raises(ValueError):
            parse_controllers(bad, known)


def test_a_cut_series_scores_only_the_phases_flown_to_their_end():
    t = np.arange(10, dtype=float)
    phase = np.array(["start"] * 2 + ["land"] * 4 + ["to_fly"] * 2 + ["air"] * 2)
    series = {"t": t, "phase": phase}
    assert completed_phases(truncated(series, 6.0)) == ["land"]  # a to_fly row follows land
    assert completed_phases(truncated(series, 5.0)) == []  # cut inside land
    assert completed_phases(series) == ["land"]  # air is the last phase: not known to have ended


def _result(controller: str, seed: int, pos: float, att: float, status: str = "ok", factors=None) -> dict:
    return {"key": f"{controller}-seed{seed}", "seed": seed, "controller": controller, "estimator": "ekf",
            "status": status, "reason": None if status == "ok" else "RuntimeError: autopilot exited with -9\ntail",
            "wall_s": 10.0, "sim_s": 14.0, "host": "h", "worker_pid": 1, "phases_scored": ["land"],
            "figures": {"land.vehicle_pos_err_max_m": pos, "land.vehicle_att_err_max_deg": att} if status == "ok"
            else {}, "factors": factors}


def test_statistics_and_success_against_the_papers_bounds():
    results = [_result("smc", 1, 0.01, 1.0), _result("smc", 2, 0.03, 1.5), _result("smc", 3, 0.06, 0.5),
               _result("smc", 4, 0, 0, status="failed")]
    s = campaign_summary(results, ["smc"])["smc"]
    assert (s["runs"], s["ok"], s["failed"]) == (4, 3, 1)
    pos = s["figures"]["land.vehicle_pos_err_max_m"]
    assert pos["median"] == 0.03 and pos["worst"] == 0.06 and pos["bound"] == 0.05
    assert pos["p95"] == pytest.approx(np.percentile([0.01, 0.03, 0.06], 95))
    assert pos["success_rate"] == 0.5  # 2 of 4 runs: the failed run counts as a failure
    assert s["success_rate"] == 0.5
    assert [run_success(r) for r in results] == [True, True, False, False]


def test_csv_has_one_row_per_run_with_figures_and_factors():
    results = [_result("smc", 1, 0.01, 1.0, factors={"mass": 1.02}), _result("pid", 1, 0, 0, status="failed")]
    rows = list(csv.DictReader(io.StringIO(csv_text(results))))
    assert [r["key"] for r in rows] == ["smc-seed1", "pid-seed1"]
    assert float(rows[0]["land.vehicle_pos_err_max_m"]) == 0.01 and rows[0]["factor.mass"] == "1.02"
    assert rows[1]["status"] == "failed" and rows[1]["reason"] == "RuntimeError: autopilot exited with -9"
    assert rows[1]["land.vehicle_pos_err_max_m"] == "" and rows[1]["success"] == "0"


def test_flatten_keeps_the_numbers_under_dotted_keys():
    assert flatten({"land": {"a": 1, "b": {"c": 2.5}}, "name": "x", "flag": True}) == {"land.a": 1.0,
                                                                                      "land.b.c": 2.5}


def test_the_most_correlated_factors_are_plotted(tmp_path):
    rng = np.random.default_rng(0)
    results = []
    for seed in range(20):
        mass, noise = rng.normal(1.0, 0.1), rng.normal(0.0, 1.0)
        results.append(_result("smc", seed, 0.02 + 0.1 * (mass - 1.0), 1.0,
                               factors={"mass": mass, "noise": noise, "fixed": 1.0}))
    top = most_correlated(results, "land.vehicle_pos_err_max_m")
    assert top[0][0] == "mass" and top[0][1] == pytest.approx(1.0)
    assert "fixed" not in dict(top)
    paths = factor_scatter(results, ["smc"], tmp_path)
    assert [p.name for p in paths] == ["factors_land.png"] and paths[0].stat().st_size > 5000
    assert factor_scatter([{**r, "factors": None} for r in results], ["smc"], tmp_path / "none") == []


def test_plain_progress_lines_when_not_a_terminal():
    out = io.StringIO()
    progress = Progress(3, skipped=1, stream=out)
    progress.update(_result("smc", 2, 0.01, 1.0))
    progress.update(_result("smc", 3, 0, 0, status="failed"))
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("campaign: 2/3 smc-seed2 ok") and "0 failed" in lines[0]
    assert lines[1].startswith("campaign: 3/3 smc-seed3 failed: RuntimeError: autopilot exited with -9")
    assert "1 failed" in lines[1]


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_progress_bar_on_a_terminal():
    out = _Terminal()
    progress = Progress(2, stream=out)
    progress.update(_result("smc", 1, 0.01, 1.0))
    progress.update(_result("pid", 1, 0, 0, status="failed"))
    progress.close()
    text = out.getvalue()
    assert "2/2" in text and "failed=1" in text and "\r" in text


def test_usage_errors_exit_2_before_any_run(capsys):
    from avvms.cli import main

    assert main(["campaign", "run", "paper", "--seeds", "3-1"]) == 2
    assert main(["campaign", "run", "paper", "--controller", "smc,lqr"]) == 2
    assert main(["campaign", "run", "mission"]) == 2
    assert main(["campaign", "run", "paper", "--duration", "0"]) == 2
    assert "--seeds" in capsys.readouterr().err


def test_table_values_have_three_digits_in_their_unit():
    from avvms.campaign.table import format_value

    assert format_value(0.02376, "m") == "23.8 mm"
    assert format_value(2.712, "m") == "2.71 m"
    assert format_value(1.2312, "deg") == "1.23°"
    assert format_value(0.0123, "%") == "1.23 %"
    assert format_value(46.82, "N") == "46.8 N"
    assert format_value(float("nan"), "m") == "nan"


def test_table_rows_follow_the_summary_and_skip_figures_no_run_has():
    from avvms.campaign.table import markdown_table

    results = [{"key": f"{c}-seed{s}", "seed": s, "controller": c, "status": "ok", "phases_scored": ["land"],
                "figures": {"land.vehicle_pos_err_max_m": 0.01 * s, "land.vehicle_att_err_max_deg": 0.5 * s}}
               for c in ("smc", "pid") for s in (1, 2, 3, 4, 5)]
    campaign = {"controllers": ["smc", "pid"], "summary": campaign_summary(results, ["smc", "pid"]),
                "bounds": {"land": {"vehicle_pos_err_max_m": 0.05, "vehicle_att_err_max_deg": 2.0}}}
    lines = markdown_table(campaign).splitlines()
    assert lines[2] == "| land | vehicle position, max | 30 mm / 48 mm | 30 mm / 48 mm | 50 mm |"
    assert lines[3] == "| land | vehicle heading, max | 1.5° / 2.4° | 1.5° / 2.4° | 2° |"
    assert lines[-1] == "| — | runs within every bound | 4 / 5 (80%) | 4 / 5 (80%) | |"
    assert len(lines) == 5

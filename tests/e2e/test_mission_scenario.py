"""The shipped drive-fly-swim mission files and `avvms scenario run mission` over the real processes."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import astuple

import pytest

from autopilot.mission.plan_files import load_mission_file
from avvms.scenarios.mission import drive_fly_swim_items
from tests.helpers import REPO_ROOT, subprocess_env


def _same(a, b) -> bool:
    return all((isinstance(x, float) and math.isnan(x) and math.isnan(y)) or x == pytest.approx(y)
               for x, y in zip(astuple(a), astuple(b)))


@pytest.mark.parametrize("name", ["drive_fly_swim.plan", "drive_fly_swim.waypoints"])
def test_shipped_example_is_the_drive_fly_swim_mission(name):
    plan = load_mission_file(REPO_ROOT / "examples" / name)
    expected = drive_fly_swim_items()
    assert len(plan.items) == len(expected)
    assert all(_same(a, b) for a, b in zip(plan.items, expected))
    assert [it.command for it in plan.items] == [16, 176, 22, 16, 21, 176, 16, 46100]
    assert [it.param4 for it in plan.items if it.command == 176] == [2, 3]  # FLY then SWIM


def test_scenario_run_mission_to_the_end(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "avvms", "scenario", "run", "mission", "--mission",
                           str(REPO_ROOT / "examples" / "drive_fly_swim.plan"), "--out", str(out)],
                          capture_output=True, text=True, env=subprocess_env(), cwd=REPO_ROOT, timeout=400)
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-2000:]
    report = json.loads((out / "report.json").read_text())
    assert report["complete"] and [r["seq"] for r in report["reached"]] == list(range(8))
    assert report["final_domain"] == 3 and report["final_position_ned"][2] > 1.0  # swimming, dived
    times = [r["t_s"] for r in report["reached"]]
    assert times == sorted(times)
    assert (out / "autopilot.tlog").stat().st_size > 0

"""The shipped drive-fly-swim mission files hold the mission scenario's items."""

from __future__ import annotations

import math
from dataclasses import astuple

import pytest

from autopilot.mission.plan_files import load_mission_file
from avvms.scenarios.mission import drive_fly_swim_items
from tests.support.processes import REPO_ROOT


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

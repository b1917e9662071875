"""Mission items: validation, persistence, `.plan` and `QGC WPL 110` round trips."""

from __future__ import annotations

import json
import math

import pytest

from autopilot.mission.plan_files import (
    MissionPlan,
    PlanFileError,
    load_mission_file,
    load_plan,
    load_wpl,
    save_mission_file,
    save_plan,
    save_wpl,
)
from autopilot.mission.store import MissionItem, MissionResult, MissionStore, validate_item

HOME = (47.397742, 8.545594, 488.0)


def sample() -> list[MissionItem]:
    return [
        MissionItem(0, 1, 16, z=0.0, x=50_000, y=-20_000),                        # drive: local NED 5 m, -2 m
        MissionItem(1, 2, 176, param1=1, param2=4, param3=4, param4=2),             # domain → FLY
        MissionItem(2, 6, 22, param4=math.nan, x=473977420, y=85455940, z=5.0),     # take off
        MissionItem(3, 3, 16, x=473979000, y=85456000, z=5.0),
        MissionItem(4, 2, 178, param1=1, param2=1.5, param3=-1),
        MissionItem(5, 6, 19, param1=3.0, x=473979000, y=85456000, z=5.0),
        MissionItem(6, 1, 46100, param1=0.1, param2=0.0, param3=0.2, param4=2.0, x=3000, y=0, z=0.4),
        MissionItem(7, 2, 20),
    ]


def test_sample_items_valid():
    assert all(validate_item(it)[0] == MissionResult.ACCEPTED for it in sample())


@pytest.mark.parametrize("item, code", [
    (MissionItem(0, 6, 16, x=910_000_000, z=1.0), MissionResult.INVALID_PARAM5_X),
    (MissionItem(0, 6, 16, y=1_810_000_000, z=1.0), MissionResult.INVALID_PARAM6_Y),
    (MissionItem(0, 6, 16, z=math.nan), MissionResult.INVALID_PARAM7),
    (MissionItem(0, 6, 16, param1=math.inf, z=1.0), MissionResult.INVALID_PARAM1),
    (MissionItem(0, 4, 16, z=1.0), MissionResult.UNSUPPORTED_FRAME),
    (MissionItem(0, 6, 31000), MissionResult.UNSUPPORTED),
    (MissionItem(0, 2, 176, param4=7), MissionResult.INVALID_PARAM4),
    (MissionItem(0, 6, 19, param1=-1, z=1.0), MissionResult.INVALID_PARAM1),
])
def test_invalid_items(item, code):
    assert validate_item(item)[0] == code


def test_frames_synonyms_accepted():
    for frame in (0, 3, 5, 6, 10, 11, 1):
        assert validate_item(MissionItem(0, frame, 16, z=2.0))[0] == MissionResult.ACCEPTED


def test_store_persistence(tmp_path):
    p = tmp_path / "m.json"
    s = MissionStore(p)
    s.replace(sample())
    assert s.version == 1
    t = MissionStore(p)
    assert _same(t.items(), s.items())
    assert t.count() == 8 and math.isnan(t.items()[2].param4)
    p.write_text("{broken")
    assert MissionStore(p).count() == 0


def _same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    def key(it):
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in vars(it).values())
    return [key(x) for x in a] == [key(x) for x in b]


def test_plan_round_trip(tmp_path):
    plan = MissionPlan(sample(), HOME)
    text = save_plan(plan)
    doc = json.loads(text)
    assert doc["fileType"] == "Plan" and doc["mission"]["items"][2]["params"][3] is None
    assert doc["mission"]["items"][3]["params"][4] == pytest.approx(47.3979)
    back = load_plan(text)
    assert _same(back.items, plan.items) and back.home == HOME
    path = tmp_path / "m.plan"
    save_mission_file(path, plan)
    assert _same(load_mission_file(path).items, plan.items)


def test_wpl_round_trip(tmp_path):
    plan = MissionPlan(sample(), HOME)
    text = save_wpl(plan)
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110" and lines[1].split("\t")[8:11] == ["47.397742", "8.545594", "488.0"]
    back = load_wpl(text)
    assert _same(back.items, plan.items) and back.home == HOME
    path = tmp_path / "m.waypoints"
    save_mission_file(path, plan)
    assert _same(load_mission_file(path).items, plan.items)


def test_bad_files_raise_with_location():
    with pytest.raises(PlanFileError, match="SimpleItem"):
        load_plan(json.dumps({"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem"}]}}))
    with pytest.raises(PlanFileError, match="7 numbers"):
        load_plan(json.dumps({"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "params": [1]}]}}))
    with pytest.raises(PlanFileError, match="first line"):
        load_wpl("hello\n")
    with pytest.raises(PlanFileError, match="line 3"):
        load_wpl("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n1\t0\t3\n")

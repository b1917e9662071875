"""Mission files: QGroundControl `.plan` JSON (SimpleItems) and the `QGC WPL 110` text format.

`.plan`: `mission.items[*]` with `command`, `frame`, `autoContinue` and `params` [p1..p4, lat/x, lon/y,
alt/z] (null = NaN), `plannedHomePosition` [lat, lon, alt AMSL]. Complex items (surveys) are refused.
`QGC WPL 110`: one tab-separated row per item, `seq current frame command p1 p2 p3 p4 x y z autocontinue`;
as QGroundControl and Mission Planner write it, row 0 is the home position and the items follow.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from autopilot.mission.store import MissionItem
from mav_bridge.frames import xy_scale

WPL_HEADER = "QGC WPL 110"


class PlanFileError(ValueError):
    """A mission file that cannot be read; the message says where and why."""


@dataclass(frozen=True)
class MissionPlan:
    """Items plus the planned home (lat deg, lon deg, alt m AMSL) if the file has one."""

    items: list[MissionItem]
    home: tuple[float, float, float] | None = None


def _to_float(v) -> float:
    return math.nan if v is None else float(v)


def _item_from_floats(seq: int, frame: int, command: int, params: list[float], autocontinue: bool,
                      current: int = 0) -> MissionItem:
    scale = xy_scale(frame)
    x, y = params[4], params[5]
    return MissionItem(seq=seq, frame=frame, command=command, current=current, autocontinue=int(bool(autocontinue)),
                       param1=params[0], param2=params[1], param3=params[2], param4=params[3],
                       x=0 if math.isnan(x) else round(x * scale), y=0 if math.isnan(y) else round(y * scale),
                       z=params[6])


def item_floats(item: MissionItem) -> list[float]:
    """[p1, p2, p3, p4, x, y, z] with x/y in degrees or metres (the non-INT representation)."""
    scale = xy_scale(item.frame)
    return [item.param1, item.param2, item.param3, item.param4, item.x / scale, item.y / scale, item.z]


def load_plan(text: str) -> MissionPlan:
    """Parse QGroundControl `.plan` JSON text."""
    try:
        doc = json.loads(text)
    except ValueError as e:
        raise PlanFileError(f".plan: not JSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan" or not isinstance(doc.get("mission"), dict):
        raise PlanFileError(".plan: expected an object with fileType 'Plan' and a 'mission' object")
    mission = doc["mission"]
    items = []
    for i, raw in enumerate(mission.get("items", [])):
        where = f".plan mission.items[{i}]"
        if not isinstance(raw, dict) or raw.get("type") != "SimpleItem":
            kind = raw.get("type") if isinstance(raw, dict) else raw
            raise PlanFileError(f"{where}: only SimpleItem is supported (got {kind!r})")
        params = raw.get("params")
        if not isinstance(params, list) or len(params) != 7:
            raise PlanFileError(f"{where}: 'params' must be a list of 7 numbers or null")
        try:
            floats = [_to_float(p) for p in params]
            items.append(_item_from_floats(len(items), int(raw["frame"]), int(raw["command"]), floats,
                                           raw.get("autoContinue", True)))
        except (KeyError, TypeError, ValueError) as e:
            raise PlanFileError(f"{where}: {e}") from None
    home = mission.get("plannedHomePosition")
    home_t = tuple(float(v) for v in home) if isinstance(home, list) and len(home) == 3 else None
    return MissionPlan(items, home_t)


def save_plan(plan: MissionPlan) -> str:
    """QGroundControl `.plan` JSON text (NaN written as null)."""
    items = [{"type": "SimpleItem", "autoContinue": bool(it.autocontinue), "command": int(it.command),
              "doJumpId": i + 1, "frame": int(it.frame),
              "params": [None if math.isnan(v) else v for v in item_floats(it)]} for i, it in enumerate(plan.items)]
    home = list(plan.home) if plan.home is not None else [0.0, 0.0, 0.0]
    doc = {"fileType": "Plan", "version": 1, "groundStation": "AVVMS",
           "geoFence": {"circles": [], "polygons": [], "version": 2},
           "rallyPoints": {"points": [], "version": 2},
           "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 2, "hoverSpeed": 2,
                       "plannedHomePosition": home, "items": items}}
    return json.dumps(doc, indent=2)


def load_wpl(text: str) -> MissionPlan:
    """Parse `QGC WPL 110` text; row 0 is taken as home."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0].strip() != WPL_HEADER:
        raise PlanFileError(f"WPL: first line must be {WPL_HEADER!r}")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        cols = line.split("\t") if "\t" in line else line.split()
        if len(cols) != 12:
            raise PlanFileError(f"WPL line {n}: expected 12 columns, got {len(cols)}")
        try:
            rows.append((int(cols[1]), int(cols[2]), int(cols[3]), [float(c) for c in cols[4:11]], int(cols[11])))
        except ValueError as e:
            raise PlanFileError(f"WPL line {n}: {e}") from None
    home = None
    if rows:
        _cur, _frame, _cmd, params, _ac = rows.pop(0)
        home = (params[4], params[5], params[6])
    items = [_item_from_floats(i, frame, cmd, params, ac) for i, (_cur, frame, cmd, params, ac) in enumerate(rows)]
    return MissionPlan(items, home)


def save_wpl(plan: MissionPlan) -> str:
    """`QGC WPL 110` text: home row (frame 0, NAV_WAYPOINT) then the items renumbered from 1."""
    home = plan.home if plan.home is not None else (0.0, 0.0, 0.0)
    rows = [[0, 1, 0, 16, 0.0, 0.0, 0.0, 0.0, home[0], home[1], home[2], 1]]
    for i, it in enumerate(plan.items, start=1):
        rows.append([i, 0, int(it.frame), int(it.command), *item_floats(it), int(it.autocontinue)])
    out = [WPL_HEADER]
    for r in rows:
        out.append("\t".join(_fmt(v) for v in r))
    return "\n".join(out) + "\n"


def _fmt(v) -> str:
    if isinstance(v, int):
        return str(v)
    return "nan" if math.isnan(v) else repr(float(v))


def load_mission_file(path: str | Path) -> MissionPlan:
    """Load a `.plan` (JSON) or `QGC WPL 110` file, told apart by content."""
    text = Path(path).read_text()
    return load_wpl(text) if text.lstrip().startswith("QGC WPL") else load_plan(text)


def save_mission_file(path: str | Path, plan: MissionPlan) -> None:
    """Write `plan` as `.plan` JSON if the name ends in `.plan`, else as `QGC WPL 110`."""
    path = Path(path)
    path.write_text(save_plan(plan) if path.suffix == ".plan" else save_wpl(plan))

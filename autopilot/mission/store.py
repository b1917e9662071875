"""Mission items as the INT mission protocol carries them, their validation and atomic persistence.

An item keeps MISSION_ITEM_INT's fields: x/y are degE7 in global frames, metres x 1e4 in local frames
and raw integers in MAV_FRAME_MISSION (`mav_bridge.frames.xy_scale`); z is metres in the frame's altitude
reference. The store holds one list per mission type (0 mission, 1 fence, 2 rally) and counts versions
so the executor sees a change.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict, dataclass, replace
from enum import IntEnum
from pathlib import Path

from autopilot.persistence import atomic_write_text, discard_stale_temporaries
from mav_bridge import dialect
from mav_bridge.frames import (
    GLOBAL_FRAMES,
    Frame,
)

mavlink = dialect.load()

log = logging.getLogger(__name__)


class Cmd(IntEnum):
    """Mission item commands we execute."""

    NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
    NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
    NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    NAV_LAND = mavlink.MAV_CMD_NAV_LAND
    NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
    DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
    DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
    AVVMS_EE_POSE = mavlink.MAV_CMD_AVVMS_EE_POSE


class MissionResult(IntEnum):
    """MAV_MISSION_RESULT values we answer with."""

    ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
    ERROR = mavlink.MAV_MISSION_ERROR
    UNSUPPORTED_FRAME = mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    UNSUPPORTED = mavlink.MAV_MISSION_UNSUPPORTED
    NO_SPACE = mavlink.MAV_MISSION_NO_SPACE
    INVALID = mavlink.MAV_MISSION_INVALID
    INVALID_PARAM1 = mavlink.MAV_MISSION_INVALID_PARAM1
    INVALID_PARAM2 = mavlink.MAV_MISSION_INVALID_PARAM2
    INVALID_PARAM3 = mavlink.MAV_MISSION_INVALID_PARAM3
    INVALID_PARAM4 = mavlink.MAV_MISSION_INVALID_PARAM4
    INVALID_PARAM5_X = mavlink.MAV_MISSION_INVALID_PARAM5_X
    INVALID_PARAM6_Y = mavlink.MAV_MISSION_INVALID_PARAM6_Y
    INVALID_PARAM7 = mavlink.MAV_MISSION_INVALID_PARAM7
    INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE
    DENIED = mavlink.MAV_MISSION_DENIED
    OPERATION_CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED


MISSION_LOCAL_FRAMES = frozenset({Frame.LOCAL_NED})  # the only local frame mission items may use
POSITION_COMMANDS = frozenset({Cmd.NAV_WAYPOINT, Cmd.NAV_LOITER_TIME, Cmd.NAV_LAND, Cmd.NAV_TAKEOFF})
MAX_ITEMS = 1000


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT (see the module docstring for x/y units)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = 0


def validate_item(item: MissionItem) -> tuple[MissionResult, str]:
    """(ACCEPTED, "") or the MAV_MISSION_RESULT and reason for refusing `item`."""
    try:
        cmd = Cmd(item.command)
    except ValueError:
        return MissionResult.UNSUPPORTED, f"item {item.seq}: command {item.command} not supported"
    for i, p in enumerate((item.param1, item.param2, item.param3, item.param4, item.z), start=1):
        if math.isinf(p):
            code = MissionResult.INVALID_PARAM7 if i == 5 else MissionResult(MissionResult.INVALID_PARAM1 + i - 1)
            return code, f"item {item.seq}: param{7 if i == 5 else i} is infinite"
    if cmd in POSITION_COMMANDS or cmd == Cmd.NAV_RETURN_TO_LAUNCH:
        allowed = GLOBAL_FRAMES | MISSION_LOCAL_FRAMES | ({Frame.MISSION} if cmd == Cmd.NAV_RETURN_TO_LAUNCH else set())
    elif cmd == Cmd.AVVMS_EE_POSE:
        allowed = MISSION_LOCAL_FRAMES | {Frame.MISSION}
    else:
        allowed = {Frame.MISSION} | GLOBAL_FRAMES  # DO_ items: position fields unused
    if item.frame not in allowed:
        return MissionResult.UNSUPPORTED_FRAME, f"item {item.seq}: frame {item.frame} not valid for {cmd.name}"
    if cmd in POSITION_COMMANDS and item.frame in GLOBAL_FRAMES:
        if not -90e7 <= item.x <= 90e7:
            return MissionResult.INVALID_PARAM5_X, f"item {item.seq}: latitude {item.x / 1e7} out of range"
        if not -180e7 <= item.y <= 180e7:
            return MissionResult.INVALID_PARAM6_Y, f"item {item.seq}: longitude {item.y / 1e7} out of range"
    if cmd in POSITION_COMMANDS and cmd != Cmd.NAV_TAKEOFF and math.isnan(item.z):
        return MissionResult.INVALID_PARAM7, f"item {item.seq}: altitude is NaN"
    if cmd == Cmd.NAV_LOITER_TIME and not (item.param1 >= 0.0):
        return MissionResult.INVALID_PARAM1, f"item {item.seq}: loiter time {item.param1} must be >= 0"
    if cmd == Cmd.DO_SET_MODE and not (item.param4 != item.param4 or item.param4 in (0, 1, 2, 3)):
        return MissionResult.INVALID_PARAM4, f"item {item.seq}: domain {item.param4} not 0..3"
    if cmd == Cmd.AVVMS_EE_POSE and not all(math.isfinite(v) for v in (item.param1, item.param2, item.param3, item.z)):
        return MissionResult.INVALID, f"item {item.seq}: end-effector pose must be finite"
    return MissionResult.ACCEPTED, ""


class MissionStore:
    """Mission lists per type, with an optional JSON file written atomically on each change (`atomic_write_text`:
    a SIGKILL during an upload leaves the previous mission file, docs/crash_safety.md §2)."""

    def __init__(self, path: str | Path | None = None) -> None:
        self._lists: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self._path = Path(path) if path is not None else None
        self.version = 0
        if self._path is not None:
            discard_stale_temporaries(self._path)  # left by an upload cut short (SIGKILL): the file is whole
            if self._path.exists():
                self._load()

    def items(self, mission_type: int = 0) -> list[MissionItem]:
        return list(self._lists.get(mission_type, []))

    def count(self, mission_type: int = 0) -> int:
        return len(self._lists.get(mission_type, []))

    def replace(self, items: list[MissionItem], mission_type: int = 0) -> None:
        """Install a whole list (seq renumbered 0..n-1) and persist it."""
        if mission_type not in self._lists:
            raise ValueError(f"mission type {mission_type} not stored")
        self._lists[mission_type] = [replace(it, seq=i, mission_type=mission_type) for i, it in enumerate(items)]
        self.version += 1
        self._persist()

    def clear(self, mission_type: int = 0) -> None:
        """Empty a list and persist it; a list already empty is left alone (no version, no write: a flood of
        MISSION_CLEAR_ALL must not cost a file write and fsync each, in the control loop)."""
        if mission_type in self._lists and not self._lists[mission_type]:
            return
        self.replace([], mission_type)

    def _persist(self) -> None:
        if self._path is None:
            return
        data = {str(t): [asdict(it) for it in items] for t, items in self._lists.items()}
        text = json.dumps(data, indent=1).replace("NaN", "null")
        atomic_write_text(self._path, text)

    def _load(self) -> None:
        assert self._path is not None
        try:
            data = json.loads(self._path.read_text())
            lists = {int(t): [MissionItem(**{k: (math.nan if v is None else v) for k, v in it.items()})
                              for it in items] for t, items in data.items()}
        except (OSError, ValueError, TypeError) as e:
            log.error("mission file %s unreadable (%s): starting empty", self._path, e)
            return
        for t, items in lists.items():
            if t in self._lists:
                self._lists[t] = items

"""Navigation modes and the PX4-layout `custom_mode` encoding (docs/interfaces.md §3).

`custom_mode = sub << 24 | main << 16 | domain << 8`: MAVSDK and pymavlink/MAVProxy read the main mode
from bits 16-23 and the sub mode from bits 24-31 (PX4 layout) and ignore the low 16 bits, where the
domain travels. Which modes exist in which domain is a table here; no sockets, no MAVLink bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from autopilot.vehicle.domains import Domain


class MainMode(IntEnum):
    """PX4 main modes we implement."""

    MANUAL = 1
    POSCTL = 3
    AUTO = 4
    OFFBOARD = 6


class AutoSub(IntEnum):
    """PX4 AUTO sub modes we implement (0 for the non-AUTO main modes)."""

    NONE = 0
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class StandardMode(IntEnum):
    """MAV_STANDARD_MODE values we map to (docs/mavlink.md §6)."""

    NON_STANDARD = 0
    POSITION_HOLD = 1
    SAFE_RECOVERY = 5
    MISSION = 6
    LAND = 7
    TAKEOFF = 8


MODE_PROPERTY_AUTO = 4  # MAV_MODE_PROPERTY_AUTO_MODE


@dataclass(frozen=True)
class NavMode:
    """A navigation mode: PX4 main and sub mode."""

    main: int
    sub: int = 0

    @property
    def name(self) -> str:
        return mode_name(self.main, self.sub)


MANUAL = NavMode(MainMode.MANUAL)
POSCTL = NavMode(MainMode.POSCTL)
OFFBOARD = NavMode(MainMode.OFFBOARD)
TAKEOFF = NavMode(MainMode.AUTO, AutoSub.TAKEOFF)
HOLD = NavMode(MainMode.AUTO, AutoSub.LOITER)
MISSION = NavMode(MainMode.AUTO, AutoSub.MISSION)
RTL = NavMode(MainMode.AUTO, AutoSub.RTL)
LAND = NavMode(MainMode.AUTO, AutoSub.LAND)

# Names as pymavlink's interpret_px4_mode prints them (MAVProxy), MAVSDK FlightMode in the comment.
_NAMES = {
    MANUAL: "MANUAL", POSCTL: "POSCTL", OFFBOARD: "OFFBOARD", TAKEOFF: "TAKEOFF",
    HOLD: "LOITER",  # MAVSDK: HOLD
    MISSION: "MISSION", RTL: "RTL", LAND: "LAND",
}
# Human names for AVAILABLE_MODES.mode_name (PX4's own wording).
_DISPLAY = {
    MANUAL: "Manual", POSCTL: "Position", OFFBOARD: "Offboard", TAKEOFF: "Takeoff", HOLD: "Hold",
    MISSION: "Mission", RTL: "Return", LAND: "Land",
}
_ALL_DOMAINS = frozenset(Domain)
# Which modes exist per domain: take-off and land only make sense with rotors.
_AVAILABLE = {
    MANUAL: _ALL_DOMAINS, POSCTL: _ALL_DOMAINS, OFFBOARD: _ALL_DOMAINS, HOLD: _ALL_DOMAINS,
    MISSION: _ALL_DOMAINS, RTL: _ALL_DOMAINS,
    TAKEOFF: frozenset({Domain.FLY}), LAND: frozenset({Domain.FLY}),
}
_ORDER = (MANUAL, POSCTL, HOLD, MISSION, RTL, TAKEOFF, LAND, OFFBOARD)


def encode_custom_mode(main: int, sub: int, domain: int) -> int:
    """HEARTBEAT.custom_mode for (main, sub, domain), each 0..255."""
    for label, value in (("main", main), ("sub", sub), ("domain", domain)):
        if not 0 <= int(value) <= 255:
            raise ValueError(f"{label} mode {value} outside 0..255")
    return (int(sub) << 24) | (int(main) << 16) | (int(domain) << 8)


def decode_custom_mode(custom_mode: int) -> tuple[int, int, int]:
    """(main, sub, domain) from HEARTBEAT.custom_mode."""
    cm = int(custom_mode) & 0xFFFFFFFF
    return (cm >> 16) & 0xFF, (cm >> 24) & 0xFF, (cm >> 8) & 0xFF


def mode_name(main: int, sub: int) -> str:
    """PX4 mode name ("LOITER", "MISSION", ...) or "UNKNOWN(main/sub)"."""
    return _NAMES.get(NavMode(int(main), int(sub)), f"UNKNOWN({int(main)}/{int(sub)})")


def display_name(mode: NavMode) -> str:
    return _DISPLAY.get(mode, mode.name)


def parse_mode(main: float, sub: float) -> NavMode | None:
    """The NavMode for DO_SET_MODE's param2/param3 (NaN sub = 0), or None if we do not implement it."""
    if not (math.isfinite(main) and float(main).is_integer()):
        return None
    sub = 0.0 if not math.isfinite(sub) else sub
    if not float(sub).is_integer():
        return None
    mode = NavMode(int(main), int(sub))
    return mode if mode in _NAMES else None


def mode_available(mode: NavMode, domain: Domain) -> str | None:
    """None if `mode` exists in `domain`, else the reason it does not."""
    domains = _AVAILABLE.get(mode)
    if domains is None:
        return f"mode {mode_name(mode.main, mode.sub)} not implemented"
    if domain not in domains:
        return f"{_NAMES[mode]} not available in {Domain(domain).name}"
    return None


def available_modes(domain: Domain) -> list[NavMode]:
    """Modes valid in `domain`, in a fixed order (AVAILABLE_MODES lists them 1-based in this order)."""
    return [m for m in _ORDER if domain in _AVAILABLE[m]]


def standard_mode(mode: NavMode, domain: Domain) -> StandardMode:
    """MAV_STANDARD_MODE of `mode`; POSITION_HOLD is only claimed with rotors (multicopter-only by the spec)."""
    if mode == POSCTL:
        return StandardMode.POSITION_HOLD if domain == Domain.FLY else StandardMode.NON_STANDARD
    return {MISSION: StandardMode.MISSION, RTL: StandardMode.SAFE_RECOVERY, LAND: StandardMode.LAND,
            TAKEOFF: StandardMode.TAKEOFF}.get(mode, StandardMode.NON_STANDARD)


def mode_for_standard(std: int, domain: Domain) -> NavMode | None:
    """Inverse of `standard_mode` within `domain` (MAV_CMD_DO_SET_STANDARD_MODE)."""
    for mode in available_modes(domain):
        if standard_mode(mode, domain) == std and std != StandardMode.NON_STANDARD:
            return mode
    return None


def is_auto(mode: NavMode) -> bool:
    return mode.main in (MainMode.AUTO, MainMode.OFFBOARD)

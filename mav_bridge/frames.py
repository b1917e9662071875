"""MAV_FRAME vocabulary: which frames are global or local, their altitude reference, the integer scaling of
x/y in the `_INT` messages, and the conversion of a (frame, x, y, z) position to local NED about a home.

Global frames carry latitude/longitude (deg) and an altitude (m) above mean sea level (`GLOBAL`, `GLOBAL_INT`),
above home (`*_RELATIVE_ALT*`) or above terrain (`*_TERRAIN_ALT*`; there is no terrain model, so terrain
altitudes are taken relative to home, as today). In COMMAND_INT, MISSION_ITEM_INT and
SET_POSITION_TARGET_GLOBAL_INT x/y are int32: degrees x 1e7 in global frames (the `_INT` variants and, in
these messages, the plain ones alike), metres x 1e4 in the local NED frames, raw integers otherwise
(`MISSION`). Local NED frames: `LOCAL_NED` (about the world origin), `LOCAL_OFFSET_NED` (relative to the
current position), `BODY_NED` (velocities rotated by the heading) and `BODY_OFFSET_NED` (both).

The flat-earth conversion is `mav_bridge.hil.geodesy.GeodeticOrigin`: north depends on latitude only, east on
longitude only and down on altitude only, so a NaN input gives a NaN on its own axis and nowhere else.
"""

from __future__ import annotations

from enum import Enum, IntEnum
from typing import Protocol

import numpy as np

from mav_bridge import dialect
from mav_bridge.hil.geodesy import GeodeticOrigin

mavlink = dialect.load()


class Frame(IntEnum):
    """The MAV_FRAME values this stack reads (values from the pymavlink dialect)."""

    GLOBAL = mavlink.MAV_FRAME_GLOBAL
    LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
    MISSION = mavlink.MAV_FRAME_MISSION
    GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT
    GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    LOCAL_OFFSET_NED = mavlink.MAV_FRAME_LOCAL_OFFSET_NED
    BODY_NED = mavlink.MAV_FRAME_BODY_NED
    BODY_OFFSET_NED = mavlink.MAV_FRAME_BODY_OFFSET_NED
    GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT
    GLOBAL_TERRAIN_ALT_INT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT


class AltitudeReference(Enum):
    """What the altitude of a global frame is measured from."""

    AMSL = "amsl"
    HOME = "home"
    TERRAIN = "terrain"


_ALTITUDE_REFERENCE = {
    Frame.GLOBAL: AltitudeReference.AMSL,
    Frame.GLOBAL_INT: AltitudeReference.AMSL,
    Frame.GLOBAL_RELATIVE_ALT: AltitudeReference.HOME,
    Frame.GLOBAL_RELATIVE_ALT_INT: AltitudeReference.HOME,
    Frame.GLOBAL_TERRAIN_ALT: AltitudeReference.TERRAIN,
    Frame.GLOBAL_TERRAIN_ALT_INT: AltitudeReference.TERRAIN,
}
GLOBAL_FRAMES: frozenset[Frame] = frozenset(_ALTITUDE_REFERENCE)
INT_FRAMES: frozenset[Frame] = frozenset({Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT,
                                          Frame.GLOBAL_TERRAIN_ALT_INT})
LOCAL_FRAMES: frozenset[Frame] = frozenset({Frame.LOCAL_NED, Frame.LOCAL_OFFSET_NED, Frame.BODY_NED,
                                            Frame.BODY_OFFSET_NED})
OFFSET_FRAMES: frozenset[Frame] = frozenset({Frame.LOCAL_OFFSET_NED, Frame.BODY_OFFSET_NED})
BODY_FRAMES: frozenset[Frame] = frozenset({Frame.BODY_NED, Frame.BODY_OFFSET_NED})

DEG_E7 = 1e7  # int32 units per degree of latitude/longitude
METRE_E4 = 1e4  # int32 units per metre of x/y in local frames


class GeodeticPoint(Protocol):
    """Anything with a latitude/longitude (deg) and an altitude (m AMSL)."""

    @property
    def lat_deg(self) -> float: ...
    @property
    def lon_deg(self) -> float: ...
    @property
    def alt_m(self) -> float: ...


def is_global(frame: int) -> bool:
    """True for the frames whose x/y are latitude/longitude."""
    return frame in GLOBAL_FRAMES


def is_local(frame: int) -> bool:
    """True for the local NED frames (x/y/z in metres)."""
    return frame in LOCAL_FRAMES


def altitude_reference(frame: int) -> AltitudeReference:
    """The altitude reference of a global frame; ValueError for any other frame."""
    try:
        return _ALTITUDE_REFERENCE[frame]
    except KeyError:
        raise ValueError(f"MAV_FRAME {frame} is not a global frame") from None


def xy_scale(frame: int) -> float:
    """int32 units per float unit of x/y in `frame`: 1e7 (degrees), 1e4 (metres, local frames) or 1 (raw)."""
    if frame in GLOBAL_FRAMES:
        return DEG_E7
    if frame in LOCAL_FRAMES:
        return METRE_E4
    return 1.0


def altitude_amsl(frame: int, alt_m: float, home_alt_m: float) -> float:
    """Altitude (m AMSL) of `alt_m` given in global `frame`; relative and terrain altitudes are about home."""
    if altitude_reference(frame) == AltitudeReference.AMSL:
        return alt_m
    return home_alt_m + alt_m


def global_to_ned(frame: int, lat_deg: float, lon_deg: float, alt_m: float, origin: GeodeticPoint,
                  home_alt_m: float) -> np.ndarray:
    """Local NED (m) about `origin` of a position in global `frame` (`home_alt_m`: home altitude, m AMSL).

    A NaN latitude, longitude or altitude gives NaN in north, east or down only.
    """
    alt = altitude_amsl(frame, alt_m, home_alt_m)
    return GeodeticOrigin(origin.lat_deg, origin.lon_deg, origin.alt_m).to_ned(lat_deg, lon_deg, alt)


def position_to_ned(frame: int, x: float, y: float, z: float, origin: GeodeticPoint, home_alt_m: float,
                    current_ned: np.ndarray) -> np.ndarray:
    """Local NED (m) of (x, y, z) as floats in `frame` (global: deg, deg, m; `LOCAL_NED`: m); NaN axes keep
    `current_ned`. ValueError for frames that are neither global nor `LOCAL_NED`."""
    if frame == Frame.LOCAL_NED:
        ned = np.array([x, y, z], dtype=float)
    elif frame in GLOBAL_FRAMES:
        ned = global_to_ned(frame, x, y, z, origin, home_alt_m)
    else:
        raise ValueError(f"MAV_FRAME {frame} not supported for a position")
    return np.where(np.isnan(ned), np.asarray(current_ned, dtype=float), ned)


def mission_item_to_ned(frame: int, x: int, y: int, z: float, origin: GeodeticPoint, home_alt_m: float,
                        current_ned: np.ndarray) -> np.ndarray:
    """Local NED (m) of a MISSION_ITEM_INT position (x/y int32, z m in the frame's altitude reference).

    Global frames: lat/lon both 0 keep the current horizontal position. Any other frame (`LOCAL_NED`, and
    `MISSION` for AVVMS_EE_POSE) carries metres x 1e4 in x/y and metres in z.
    """
    if frame not in GLOBAL_FRAMES:
        return np.array([x / METRE_E4, y / METRE_E4, z])
    ned = global_to_ned(frame, x / DEG_E7, y / DEG_E7, z, origin, home_alt_m)
    if x == 0 and y == 0:
        ned[:2] = np.asarray(current_ned, dtype=float)[:2]
    return ned


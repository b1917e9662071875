"""Scenario `mission`: a mission file flown end to end through the real processes over MAVLink.

`drive_fly_swim_items()` is the shipped example (examples/drive_fly_swim.plan / .waypoints) in the
"amphibious" world (autopilot/vehicle and sitl/world.py): start on the plateau at NED (-6, 0), drive
1.5 m north, turn the bevels to rotors, take off to 1.5 m, fly over the basin (x = 5 m), land on the
water, turn the bevels to thrusters, dive 2 m, move the end effector. Positions are
GLOBAL_RELATIVE_ALT_INT around the world origin (--home), the EE pose is LOCAL_NED.
"""

from __future__ import annotations

import math

from autopilot.gcs.vehicle_api import GeoPoint, ned_to_geo
from autopilot.mission.store import Cmd, Frame, MissionItem

WORLD_ORIGIN = GeoPoint(47.397742, 8.545594, 488.0)
REL = Frame.GLOBAL_RELATIVE_ALT_INT


def _wp(seq: int, command: int, north: float, east: float, rel_alt: float, origin: GeoPoint, **params) -> MissionItem:
    geo = ned_to_geo(origin, (north, east, 0.0))
    return MissionItem(seq, REL, command, param4=math.nan, x=round(geo.lat_deg * 1e7), y=round(geo.lon_deg * 1e7),
                       z=rel_alt, **params)


def _here(seq: int, command: int, rel_alt: float) -> MissionItem:
    """An item at the current horizontal position (lat = lon = 0)."""
    return MissionItem(seq, REL, command, param4=math.nan, x=0, y=0, z=rel_alt)


def _domain(seq: int, domain: int) -> MissionItem:
    """DO_SET_MODE keeping the navigation mode (custom, AUTO.MISSION) with the domain in param4 (DESIGN.md §3)."""
    return MissionItem(seq, Frame.MISSION, Cmd.DO_SET_MODE, param1=1, param2=4, param3=4, param4=domain)


EE_TARGET_NED = (5.3, 0.0, 2.3)  # m: 0.3 m ahead of where the work pose puts the EE under the dived hull


def drive_fly_swim_items(origin: GeoPoint = WORLD_ORIGIN, water_north_m: float = 5.0) -> list[MissionItem]:
    """The drive → fly → swim example mission (see the module docstring)."""
    ee_n, ee_e, ee_d = EE_TARGET_NED
    ee_n += water_north_m - 5.0
    return [
        _wp(0, Cmd.NAV_WAYPOINT, -4.5, 0.0, 0.0, origin),
        _domain(1, 2),
        _here(2, Cmd.NAV_TAKEOFF, 1.5),
        _wp(3, Cmd.NAV_WAYPOINT, water_north_m, 0.0, 1.5, origin),
        _here(4, Cmd.NAV_LAND, 0.0),
        _domain(5, 3),
        _wp(6, Cmd.NAV_WAYPOINT, water_north_m, 0.0, -2.0, origin),
        MissionItem(7, Frame.LOCAL_NED, Cmd.AVVMS_EE_POSE, param1=0.0, param2=0.0, param3=0.0, param4=4.0,
                    x=round(ee_n * 1e4), y=round(ee_e * 1e4), z=ee_d),
    ]

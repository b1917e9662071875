"""Flat-earth conversion between the world NED frame (m) and geodetic coordinates about a home.

Both ends of the HIL link use it (plant: GPS and ground truth; autopilot: home, GCS targets), so the
geodetic positions on the wire and the local NED positions agree to the metre over the test fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius


@dataclass(frozen=True)
class GeodeticOrigin:
    """Home (lat, lon in deg, alt in m AMSL) of the world NED frame; flat-earth conversion."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def to_geodetic(self, p_ned: np.ndarray) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) of a NED point (m) about this origin."""
        lat = self.lat_deg + math.degrees(float(p_ned[0]) / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(float(p_ned[1]) / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return lat, lon, self.alt_m - float(p_ned[2])

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """NED point (m) of a geodetic position; inverse of `to_geodetic`."""
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        east = math.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))
        return np.array([north, east, self.alt_m - alt_m])

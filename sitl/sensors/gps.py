"""GPS: geodetic position about the home (flat earth), NED velocity, accuracy; no fix under water."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mav_bridge.defaults import DEFAULT_HOME
from mav_bridge.hil import GPS_FIX_3D, GPS_FIX_NONE, GeodeticOrigin, GpsFix
from sitl.sensors.imu import rotation_body_to_ned


@dataclass(frozen=True)
class GpsParams:
    """Home, water surface (NED z; the antenna at the body origin deeper than it has no fix), noise sigmas."""

    origin: GeodeticOrigin = GeodeticOrigin(*DEFAULT_HOME)
    water_surface_z: float = 1.0e9
    horizontal_sigma_m: float = 0.2
    vertical_sigma_m: float = 0.3
    velocity_sigma_m_s: float = 0.05
    satellites: int = 10


def read_gps(data: Any, params: GpsParams, rng: np.random.Generator) -> GpsFix:
    """GPS fix of the plant snapshot `data` (q: p_ned, quat x, y, z, w; v: v_body FRD). Always draws the
    same number of random numbers, so losing the fix does not shift later noise."""
    noise = rng.standard_normal(6)
    p_ned = np.asarray(data.q[0:3], dtype=float)
    if p_ned[2] > params.water_surface_z:
        return GpsFix(GPS_FIX_NONE, 0.0, 0.0, 0.0, np.zeros(3), 0.0, 0.0, 0)
    sig = np.array([params.horizontal_sigma_m, params.horizontal_sigma_m, params.vertical_sigma_m])
    lat, lon, alt = params.origin.to_geodetic(p_ned + sig * noise[:3])
    vel_ned = rotation_body_to_ned(data.q[3:7]) @ np.asarray(data.v[0:3], dtype=float)
    return GpsFix(GPS_FIX_3D, lat, lon, alt, vel_ned + params.velocity_sigma_m_s * noise[3:], params.horizontal_sigma_m,
                  params.vertical_sigma_m, params.satellites)

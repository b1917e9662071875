"""Worlds of the SITL: ground height, water surface, current and wind fields (world NED, SI units).

The geometry of each named world (amphibious, flat, pool, sky) is data, `autopilot/vehicle/worlds.toml`,
shared with the scenarios; this module builds the plant's `World` from it and adds the fields: current and
wind, constant and uniform, zero unless set.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.vehicle.worlds import DEFAULT_WORLD, NO_WATER_Z, WorldGeometry, load_worlds, world_geometry


@dataclass
class World:
    """A piecewise-linear ground profile along x (uniform in y), a flat water surface and uniform fields.

    `profile_x_m` / `profile_z_m`: breakpoints of the ground height (NED z) along world x, held constant
    beyond the ends. Current and wind are plain attributes and may be set between steps.
    """

    name: str
    profile_x_m: tuple[float, ...]
    profile_z_m: tuple[float, ...]
    water_surface_z: float = NO_WATER_Z
    current_velocity_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    wind_velocity_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    land_start_xy: tuple[float, float] = (0.0, 0.0)  # where DRIVE/FLY runs start (on the plateau)
    water_start_xy: tuple[float, float] = (0.0, 0.0)  # where SWIM runs start (in the basin)

    @classmethod
    def from_geometry(cls, geometry: WorldGeometry) -> World:
        """A world with the given geometry and still air and water."""
        return cls(geometry.name, geometry.ground_x_m, geometry.ground_z_m, geometry.water_surface_z,
                   land_start_xy=geometry.land_start_xy, water_start_xy=geometry.water_start_xy)

    def __post_init__(self) -> None:
        if len(self.profile_x_m) != len(self.profile_z_m) or not self.profile_x_m:
            raise ValueError("ground profile needs matching, non-empty x and z breakpoints")
        if np.any(np.diff(self.profile_x_m) <= 0):
            raise ValueError("ground profile x breakpoints must increase")
        self._xs = np.asarray(self.profile_x_m, dtype=float)
        self._zs = np.asarray(self.profile_z_m, dtype=float)
        self._slopes = np.r_[0.0, np.diff(self._zs) / np.diff(self._xs), 0.0]  # zero beyond both ends

    @property
    def ground_profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(breakpoints x (m), their NED z (m), the slopes `ground_slope` indexes: zero beyond both ends) as float
        arrays, not to be modified (the plant's compiled kernels read them)."""
        return self._xs, self._zs, self._slopes

    def ground_height_ned(self, x: np.ndarray | float, y: np.ndarray | float = 0.0) -> np.ndarray:
        """NED z (m) of the ground surface below world (x, y)."""
        return np.interp(x, self._xs, self._zs)

    def ground_slope(self, x: np.ndarray | float) -> np.ndarray:
        """dz/dx of the ground at x (the ground is uniform in y)."""
        return self._slopes[np.searchsorted(self._xs, x, side="right")]

    def current_ned(self, p_ned: np.ndarray | None = None) -> np.ndarray:
        """Water current velocity (m/s, NED) at p (uniform field)."""
        return self.current_velocity_ned

    def wind_ned(self, p_ned: np.ndarray | None = None) -> np.ndarray:
        """Wind velocity (m/s, NED) at p (uniform field)."""
        return self.wind_velocity_ned

    def set_current(self, v_ned: np.ndarray) -> None:
        self.current_velocity_ned = _finite3(v_ned, "current")

    def set_wind(self, v_ned: np.ndarray) -> None:
        self.wind_velocity_ned = _finite3(v_ned, "wind")

    def has_water(self) -> bool:
        return self.water_surface_z < NO_WATER_Z


def _finite3(v: np.ndarray, what: str) -> np.ndarray:
    arr = np.asarray(v, dtype=float).reshape(3)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} velocity must be finite, got {arr}")
    return arr.copy()


def make_world(name: str = DEFAULT_WORLD) -> World:
    """A fresh world by name (`--world NAME`, one of `world_names()`); raises KeyError with the known names."""
    return World.from_geometry(world_geometry(name))


def world_names() -> list[str]:
    """The names `make_world` knows, sorted."""
    return sorted(load_worlds())

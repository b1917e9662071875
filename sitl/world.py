"""Worlds of the SITL: ground height, water surface, current and wind fields (world NED, SI units).

The default "amphibious" world fits the paper's phases (MATH.md §0):

- land plateau: ground at z = 0 for x <= 0 (the land phase runs at x = -6 ... -2 m);
- shore: a straight ramp from z = 0 at x = 0 down to the basin floor z = +3 m at x = 4 m (slope 0.75, 36.9°:
  steep for the wheels (μ = 0.8), the paper flies over it);
- water basin: floor at z = +3 m for x >= 4 m; the water surface is at z = +0.5 m everywhere (half a
  metre below the plateau, so the plateau is dry and the water meets the ramp at x = 0.667 m);
- current and wind: constant, uniform fields, zero unless set (the paper's current is [0.35, 0.1, 0] m/s).

Other worlds: "flat" (land everywhere, no water), "pool" (deep water everywhere, surface at z = 0, floor at
z = +50 m), "sky" (neither ground nor water, for free-fall and tumbling tests).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

NO_GROUND_Z = 1.0e9  # NED z of "no ground" (far below)
NO_WATER_Z = 1.0e9  # NED z of "no water" (surface far below everything)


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

    def __post_init__(self) -> None:
        if len(self.profile_x_m) != len(self.profile_z_m) or not self.profile_x_m:
            raise ValueError("ground profile needs matching, non-empty x and z breakpoints")
        if np.any(np.diff(self.profile_x_m) <= 0):
            raise ValueError("ground profile x breakpoints must increase")
        self._xs = np.asarray(self.profile_x_m, dtype=float)
        self._zs = np.asarray(self.profile_z_m, dtype=float)
        self._slopes = np.r_[0.0, np.diff(self._zs) / np.diff(self._xs), 0.0]  # zero beyond both ends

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


def amphibious() -> World:
    return World("amphibious", (0.0, 4.0), (0.0, 3.0), water_surface_z=0.5, land_start_xy=(-6.0, 0.0),
                 water_start_xy=(6.0, 0.0))


def flat() -> World:
    return World("flat", (0.0,), (0.0,))


def pool() -> World:
    return World("pool", (0.0,), (50.0,), water_surface_z=0.0)


def sky() -> World:
    return World("sky", (0.0,), (NO_GROUND_Z,))


WORLDS: dict[str, Callable[[], World]] = {"amphibious": amphibious, "flat": flat, "pool": pool, "sky": sky}
DEFAULT_WORLD = "amphibious"


def make_world(name: str = DEFAULT_WORLD) -> World:
    """A fresh world by registry name (`--world NAME`); raises KeyError with the known names."""
    try:
        return WORLDS[name]()
    except KeyError:
        raise KeyError(f"unknown world {name!r}; known: {', '.join(sorted(WORLDS))}") from None


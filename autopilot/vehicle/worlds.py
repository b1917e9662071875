"""World geometry, loaded from `worlds.toml`: ground profile, water surface and start points (world NED, m).

The plant builds its `sitl.world.World` from a `WorldGeometry`, and the scenarios take the same numbers (the
water surface, where to come down onto the water), so the geometry has one definition. Data only: the
current and wind fields and the physics live in sitl.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any

NO_GROUND_Z = 1.0e9  # NED z of "no ground" (far below)
NO_WATER_Z = 1.0e9  # NED z of "no water" (surface far below everything)
DEFAULT_WORLD = "amphibious"

_KEYS = {"ground_x_m", "ground_z_m", "water_surface_z_m", "land_start_xy_m", "water_start_xy_m", "water_entry_xy_m"}


class WorldError(ValueError):
    """A world in the data file is malformed; the message names the world and the key."""


@dataclass(frozen=True)
class WorldGeometry:
    """One named world: ground breakpoints along x (NED z), water surface (NED z) and start points (x, y)."""

    name: str
    ground_x_m: tuple[float, ...]
    ground_z_m: tuple[float, ...]
    water_surface_z: float = NO_WATER_Z
    land_start_xy: tuple[float, float] = (0.0, 0.0)  # where DRIVE/FLY runs start
    water_start_xy: tuple[float, float] = (0.0, 0.0)  # where SWIM runs start
    water_entry_xy: tuple[float, float] = (0.0, 0.0)  # where scripted missions come down onto the water

    @property
    def has_water(self) -> bool:
        return self.water_surface_z < NO_WATER_Z


def _numbers(name: str, key: str, value: Any, count: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list) or not value or (count is not None and len(value) != count):
        raise WorldError(f"world {name!r}: {key} must be an array of {count or 'one or more'} numbers")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise WorldError(f"world {name!r}: {key} holds {v!r}, not a finite number")
        out.append(float(v))
    return tuple(out)


def parse_world(name: str, raw: Any) -> WorldGeometry:
    """Validate one world table of the data file."""
    if not isinstance(raw, dict):
        raise WorldError(f"world {name!r} must be a table")
    unknown = set(raw) - _KEYS
    if unknown:
        raise WorldError(f"world {name!r}: unknown key {sorted(unknown)[0]!r}")
    if ("ground_x_m" in raw) != ("ground_z_m" in raw):
        raise WorldError(f"world {name!r}: ground_x_m and ground_z_m go together")
    if "ground_x_m" in raw:
        xs, zs = _numbers(name, "ground_x_m", raw["ground_x_m"]), _numbers(name, "ground_z_m", raw["ground_z_m"])
        if len(xs) != len(zs) or any(b <= a for a, b in zip(xs, xs[1:], strict=False)):
            raise WorldError(f"world {name!r}: ground_x_m must increase and match ground_z_m in length")
    else:
        xs, zs = (0.0,), (NO_GROUND_Z,)
    water = _numbers(name, "water_surface_z_m", [raw["water_surface_z_m"]])[0] if "water_surface_z_m" in raw \
        else NO_WATER_Z
    xy = {k: _numbers(name, k, raw[k], 2) for k in ("land_start_xy_m", "water_start_xy_m", "water_entry_xy_m")
          if k in raw}
    water_start = xy.get("water_start_xy_m", (0.0, 0.0))
    return WorldGeometry(name, xs, zs, water, xy.get("land_start_xy_m", (0.0, 0.0)), water_start,
                         xy.get("water_entry_xy_m", water_start))


@cache
def load_worlds() -> dict[str, WorldGeometry]:
    """Every world of the packaged `worlds.toml`, by name (parsed once)."""
    raw = tomllib.loads(resources.files("autopilot.vehicle").joinpath("worlds.toml").read_text())
    return {name: parse_world(name, table) for name, table in raw.items()}


def world_geometry(name: str = DEFAULT_WORLD) -> WorldGeometry:
    """The named world; raises KeyError listing the known names."""
    worlds = load_worlds()
    try:
        return worlds[name]
    except KeyError:
        raise KeyError(f"unknown world {name!r}; known: {', '.join(sorted(worlds))}") from None

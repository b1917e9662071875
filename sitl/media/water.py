"""Water: buoyancy with partial submersion, added mass (+ its Coriolis and J̇ζ terms) and damping on the
velocity relative to the current (docs/models.md §4, (3.2); docs/parameters.md §2, §3).

Partial submersion: the submerged fraction f of a body follows the depth of its centre of buoyancy over
its vertical extent (hull: a box of height body.height_m; links: cylinders, smoothstep). The buoyancy
ρ g ∇ f acts at the centre of the submerged part, taken as the centre of buoyancy lowered by (1 − f) h / 2
along the world vertical. Added mass and damping are scaled by f.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.vehicle.hydrodynamics import (
    HydroBodies,
    added_mass_wrenches,
    buoyancy_wrenches,
    damping_wrenches,
    relative_twists,
    submerged_fraction,
    vertical_extent,
)
from sitl.dynamics import BodyKinematics
from sitl.world import World


@dataclass(frozen=True)
class WaterMedium:
    hydro: HydroBodies
    density_kg_m3: float
    gravity_m_s2: float
    buoyancy_on: bool = True
    damping_on: bool = True
    added_mass_on: bool = True
    _clearance_m: np.ndarray = field(init=False, repr=False)
    _dry: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_clearance_m", self.hydro.clearance_m)
        dry = np.zeros(len(self.hydro.volume_m3))
        dry.flags.writeable = False
        object.__setattr__(self, "_dry", dry)

    def submersion(self, kin: BodyKinematics, world: World) -> tuple[np.ndarray, np.ndarray]:
        """(submerged fraction (7,), vertical extent (7,) in m) of each body."""
        h = self.hydro
        if np.count_nonzero(kin.positions_ned[:, 2] + self._clearance_m >= world.water_surface_z) == 0:
            return self._dry, h.fixed_extent_m
        centres_z = kin.positions_ned[:, 2] + np.sum(kin.rotations[:, 2, :] * h.buoyancy_centre_m, axis=1)
        extent = vertical_extent(kin.rotations, h.axis_local, h.length_m, h.radius_m, h.fixed_extent_m)
        return submerged_fraction(centres_z - world.water_surface_z, extent, h.smooth_submersion), extent

    def point_submersion(self, points_ned: np.ndarray, extent_m: float, world: World) -> np.ndarray:
        """Submerged fraction (smoothstep over `extent_m`) of objects centred at `points_ned` (n, 3)."""
        z = points_ned[:, 2] - world.water_surface_z
        if np.count_nonzero(z >= -0.5 * extent_m) == 0:
            return np.zeros(len(points_ned))
        s = np.clip(0.5 + z / extent_m, 0.0, 1.0)
        return s * s * (3.0 - 2.0 * s)

    def added_mass(self, submerged: np.ndarray) -> np.ndarray | None:
        """Effective added mass f M_A (7, 6, 6), None when switched off or dry."""
        if not self.added_mass_on or np.count_nonzero(submerged) == 0:
            return None
        return submerged[:, None, None] * self.hydro.added_mass

    def body_wrenches(self, kin: BodyKinematics, submerged: np.ndarray, world: World,
                      extent: np.ndarray | None = None) -> np.ndarray:
        """Buoyancy − f [D(ν_r) ν_r + M_A(a + ω × Rᵀv_c) + C_A(ν_r) ν_r] (LOCAL frames)."""
        h = self.hydro
        out = np.zeros((len(submerged), 6))
        if np.count_nonzero(submerged) == 0:
            return out
        current = world.current_ned()
        if self.buoyancy_on:
            ext = h.fixed_extent_m if extent is None else extent
            lowering = ((1.0 - submerged) * 0.5 * ext)[:, None] * kin.rotations[:, 2, :]  # Rᵀ e_z (1-f) h/2
            force = self.density_kg_m3 * self.gravity_m_s2 * h.volume_m3 * submerged
            out += buoyancy_wrenches(kin.rotations, force, h.buoyancy_centre_m + lowering)
        if self.damping_on:
            nu_r = relative_twists(kin.twists, kin.rotations, current)
            out -= submerged[:, None] * damping_wrenches(h.to_hydro, h.linear_damping, h.quadratic_damping, nu_r)
        if self.added_mass_on:
            out -= submerged[:, None] * added_mass_wrenches(h.added_mass, kin.twists, kin.bias_accelerations,
                                                            kin.rotations, current)
        return out

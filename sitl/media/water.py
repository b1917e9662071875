"""Water: buoyancy with partial submersion, added mass (+ its Coriolis and J̇ζ terms) and damping on the
velocity relative to the current (docs/models.md §4, (3.2); docs/parameters.md §2, §3).

Partial submersion: the submerged fraction f of a body follows the depth of its centre of buoyancy over
its vertical extent (hull: a box of height body.height_m; links: cylinders, smoothstep). The buoyancy
ρ g ∇ f acts at the centre of the submerged part, taken as the centre of buoyancy lowered by (1 − f) h / 2
along the world vertical. Added mass and damping are scaled by f.

Cost: the constants of the seven bodies are stacked once; a vehicle whose bodies are all clear of the
surface (joint origin more than `clearance_m` above or below it) is dry or fully submerged without
computing depths and extents, and the buoyancy wrenches are one precomputed (7, 6, 3) map of the world
vertical, scaled by f.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.vehicle.hydrodynamics import (
    HydroBodies,
    added_mass_coriolis,
    added_mass_wrenches,
    damping_wrenches,
    relative_twists,
    skew,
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
    _half_extent_m: np.ndarray = field(init=False, repr=False)
    _dry: np.ndarray = field(init=False, repr=False)
    _wet: np.ndarray = field(init=False, repr=False)
    _full_buoyancy: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        h = self.hydro
        n = len(h.volume_m3)
        dry, wet = np.zeros(n), np.ones(n)
        buoyancy = self.density_kg_m3 * self.gravity_m_s2 * h.volume_m3  # ρ g ∇ (N), fully submerged
        # applied wrench of the full buoyancy at the centres of buoyancy: −F [I; S(c_b)] Rᵀ e_z
        full = -buoyancy[:, None, None] * np.concatenate([np.broadcast_to(np.eye(3), (n, 3, 3)),
                                                          np.array([skew(c) for c in h.buoyancy_centre_m])], axis=1)
        for name, value in (("_clearance_m", h.clearance_m), ("_half_extent_m", h.half_extent_m), ("_dry", dry),
                            ("_wet", wet), ("_full_buoyancy", full)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    def kernel_constants(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The constants of `sitl._kernels.evaluate` for the media: (geometry (7, 12), to_hydro, added mass,
        damping (3, 7, 6): water linear, water quadratic, air quadratic; full buoyancy map (7, 6, 3)), packed as
        that module describes."""
        h = self.hydro
        geometry = np.column_stack([self._clearance_m, self._half_extent_m, h.buoyancy_centre_m, h.axis_local,
                                    h.length_m, h.radius_m, h.fixed_extent_m, h.smooth_submersion.astype(float)])
        damping = np.stack([h.linear_damping, h.quadratic_damping, h.air_quadratic_drag])
        return geometry, np.ascontiguousarray(h.to_hydro), np.ascontiguousarray(h.added_mass), damping, \
            np.ascontiguousarray(self._full_buoyancy)

    def submersion(self, kin: BodyKinematics, world: World) -> tuple[np.ndarray, np.ndarray]:
        """(submerged fraction (7,), vertical extent (7,) in m) of each body."""
        h = self.hydro
        height = world.water_surface_z - kin.positions_ned[:, 2]  # joint origins above the surface (m)
        if np.count_nonzero(height <= self._clearance_m) == 0:
            return self._dry, h.fixed_extent_m
        if np.count_nonzero(height >= -self._clearance_m) == 0:
            return self._wet, h.fixed_extent_m  # every centre at least half an extent deep: f = 1
        depth = np.vecdot(kin.rotations[:, 2, :], h.buoyancy_centre_m) - height  # centres of buoyancy (m, +down)
        if np.count_nonzero(depth > -self._half_extent_m) == 0:
            return self._dry, h.fixed_extent_m  # every centre at least half its largest extent high: f = 0
        extent = vertical_extent(kin.rotations, h.axis_local, h.length_m, h.radius_m, h.fixed_extent_m)
        return submerged_fraction(depth, extent, h.smooth_submersion), extent

    def fully_submerged(self, submerged: np.ndarray) -> bool:
        """Whether `submerged` is the fully-submerged result of `submersion` (every body clear below the
        surface), for which the loads take their shortcuts; identity, not a comparison of values."""
        return submerged is self._wet

    def point_submersion(self, points_ned: np.ndarray, extent_m: float, world: World) -> np.ndarray:
        """Submerged fraction (smoothstep over `extent_m`) of objects centred at `points_ned` (n, 3)."""
        z = points_ned[:, 2] - world.water_surface_z
        if np.count_nonzero(z >= -0.5 * extent_m) == 0:
            return np.zeros(len(points_ned))
        s = np.minimum(np.maximum(0.5 + z / extent_m, 0.0), 1.0)  # np.clip, without its call overhead
        return s * s * (3.0 - 2.0 * s)

    def added_mass(self, submerged: np.ndarray) -> np.ndarray | None:
        """Effective added mass f M_A (7, 6, 6), None when switched off or dry."""
        if not self.added_mass_on or np.count_nonzero(submerged) == 0:
            return None
        if self.fully_submerged(submerged):
            return self.hydro.added_mass
        return submerged[:, None, None] * self.hydro.added_mass

    def body_wrenches(self, kin: BodyKinematics, submerged: np.ndarray, world: World) -> np.ndarray:
        """Buoyancy − f [D(ν_r) ν_r + M_A(a + ω × Rᵀv_c) + C_A(ν_r) ν_r] (LOCAL frames)."""
        h = self.hydro
        if np.count_nonzero(submerged) == 0:
            return np.zeros((len(submerged), 6))
        full = self.fully_submerged(submerged)
        current = world.current_ned()
        moving = np.count_nonzero(current) > 0
        resist = None  # D(ν_r) ν_r + M_A(a + ω × Rᵀv_c) + C_A(ν_r) ν_r
        if self.damping_on:
            nu_r = relative_twists(kin.twists, kin.rotations, current) if moving else kin.twists
            resist = damping_wrenches(h.to_hydro, h.linear_damping, h.quadratic_damping, nu_r)
        if self.added_mass_on:
            acc = kin.bias_accelerations if full else kin.bias_accelerations_of(np.flatnonzero(submerged))
            if moving:
                inertial = added_mass_wrenches(h.added_mass, kin.twists, acc, kin.rotations, current)
            else:  # the same without the current's terms
                inertial = np.matvec(h.added_mass, acc) + added_mass_coriolis(h.added_mass, kin.twists)
            resist = inertial if resist is None else resist + inertial
        if self.buoyancy_on:  # f ρ g ∇ at the centre of buoyancy; its lowering by (1 − f) h / 2 is along the
            # world vertical, the force's own line of action, so it leaves the moment unchanged
            out = np.matvec(self._full_buoyancy, kin.rotations[:, 2, :])
            if not full:
                out *= submerged[:, None]
        else:
            out = np.zeros((len(submerged), 6))
        if resist is not None:
            out = out - (resist if full else submerged[:, None] * resist)
        return out

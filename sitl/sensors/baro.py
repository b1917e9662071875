"""Barometer: ISA static pressure in air, hydrostatic pressure under the water surface; temperature.

Air: p = p0 (1 - 2.25577e-5 h)^5.25588 with h = home_alt - z (m AMSL, troposphere), T = 15 - 0.0065 h degC.
Water (sensor at the body origin deeper than the surface): p = p_atm(surface) + rho g (z - z_surface).
The pressure altitude is the ISA inverse of the measured pressure (negative depth offsets under water).
The sensor (at the body origin) adds a constant turn-on offset (drawn once per run by `SensorSuite`) and white
noise (docs/hil.md §4.2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mav_bridge.defaults import DEFAULT_HOME

P0_PA = 101325.0
_ISA_K = 2.25577e-5
_ISA_EXP = 5.25588


def isa_pressure_pa(alt_amsl_m: float) -> float:
    """ISA static pressure (Pa) at an altitude (m AMSL)."""
    return P0_PA * (1.0 - _ISA_K * alt_amsl_m) ** _ISA_EXP


def isa_altitude_m(pressure_pa: float) -> float:
    """ISA pressure altitude (m AMSL) of a static pressure (Pa); inverse of `isa_pressure_pa`."""
    return (1.0 - (max(pressure_pa, 1.0) / P0_PA) ** (1.0 / _ISA_EXP)) / _ISA_K


@dataclass(frozen=True)
class BaroParams:
    """Home altitude (m AMSL at NED z = 0), water surface (NED z; huge = no water), water density and gravity."""

    home_alt_m: float = DEFAULT_HOME[2]
    water_surface_z: float = 1.0e9
    water_density_kg_m3: float = 1000.0
    gravity_m_s2: float = 9.81
    water_temperature_c: float = 15.0
    pressure_noise_sigma_pa: float = 2.0
    turn_on_offset_sigma_pa: float = 10.0
    temperature_noise_sigma_c: float = 0.01


@dataclass(frozen=True)
class BaroReading:
    abs_pressure_pa: float
    pressure_alt_m: float
    temperature_c: float


def true_pressure_pa(z_ned: float, params: BaroParams) -> float:
    """Noise-free absolute pressure (Pa) at NED depth coordinate z (m)."""
    if z_ned > params.water_surface_z:
        surface = isa_pressure_pa(params.home_alt_m - params.water_surface_z)
        return surface + params.water_density_kg_m3 * params.gravity_m_s2 * (z_ned - params.water_surface_z)
    return isa_pressure_pa(params.home_alt_m - z_ned)


def draw_turn_on_offset_pa(params: BaroParams, rng: np.random.Generator) -> float:
    """The sensor's constant pressure offset (Pa) of one run, N(0, turn_on_offset_sigma_pa^2)."""
    return float(params.turn_on_offset_sigma_pa * rng.standard_normal())


def read_baro(data: Any, params: BaroParams, rng: np.random.Generator, offset_pa: float = 0.0,
              noise: Sequence[float] | None = None) -> BaroReading:
    """Pressure sample at the body origin of the plant snapshot `data` (uses q[2], the NED z) with the run's
    turn-on `offset_pa` (Pa). Uses two standard normals, drawn from `rng` unless `noise` holds them (drawn ahead)."""
    z = float(data.q[2])
    if noise is None:
        noise = rng.standard_normal(2).tolist()  # Python floats: the same values, cheaper arithmetic
    noise_p, noise_t = noise
    pressure = true_pressure_pa(z, params) + offset_pa + params.pressure_noise_sigma_pa * noise_p
    in_water = z > params.water_surface_z
    temperature = params.water_temperature_c if in_water else 15.0 - 0.0065 * (params.home_alt_m - z)
    return BaroReading(pressure, isa_altitude_m(pressure), temperature + params.temperature_noise_sigma_c * noise_t)

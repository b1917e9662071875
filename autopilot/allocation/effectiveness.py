"""Drive-unit effectiveness: bevel angles + drive geometry -> 6x6 wrench matrix and thrust limits
(docs/allocation.md §1).

Pure functions, never inverts anything (the allocator does: docs/allocation.md). Wrench convention:
tau = [F; M] in body FRD, moment about the CG; column i is the wrench of 1 N of thrust of unit i.
Roles (`DriveRole`, or its name): ROTOR (air, unidirectional, T = k_f w^2) and THRUSTER (water, bidirectional,
T = k_w w|w|).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from autopilot.vehicle.description import DrivesDescription
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.geometry import unit_axes_frd

Role = DriveRole | str  # ROTOR or THRUSTER, as a member or its lower-case name


def _sign(x: float) -> float:
    """np.sign of a finite Python float (0.0 for either zero)."""
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0


@functools.cache
def is_rotor(role: Role) -> bool:
    """True for ROTOR, False for THRUSTER; raises ValueError for the roles that make no thrust."""
    parsed = DriveRole.parse(role)
    if parsed not in (DriveRole.ROTOR, DriveRole.THRUSTER):
        raise ValueError(f"drive role {parsed.name} has no thrust curve (rotor or thruster only)")
    return parsed == DriveRole.ROTOR


@dataclass(frozen=True)
class ThrustLimits:
    """Per-unit thrust bounds (N) along each unit's axis."""

    min_n: np.ndarray  # (6,)
    max_n: np.ndarray  # (6,)


def compute_effectiveness(drives: DrivesDescription, beta_rad: np.ndarray, medium_moment_constant: float) -> np.ndarray:
    """(6, 6) effectiveness B: column i = [a_i ; r_i x a_i + s_i kappa a_i] (docs/allocation.md (1.1)).

    `beta_rad` (6,) are the (measured) bevel angles, `medium_moment_constant` is kappa = Q/T (m) of the
    role in use (rotor_moment_constant_m in air, water_moment_constant_m in water).
    """
    axes = unit_axes_frd(drives, np.asarray(beta_rad, dtype=float))  # (6, 3) FRD unit thrust directions
    positions, spins = _unit_constants(drives)
    ax, ay, az = axes.T
    px, py, pz = positions.T
    out = np.empty((6, axes.shape[0]))
    out[:3] = axes.T
    out[3] = py * az - pz * ay  # r_i x a_i, row by row
    out[4] = pz * ax - px * az
    out[5] = px * ay - py * ax
    out[3:] += (spins * medium_moment_constant) * out[:3]
    return out


@functools.lru_cache(maxsize=8)
def _unit_constants(drives: DrivesDescription) -> tuple[np.ndarray, np.ndarray]:
    """((6, 3) unit positions (m, FRD about the CG), (6,) spin signs) of a drive set; constants."""
    return drives.unit_positions_m(), np.array([u.spin for u in drives.units], dtype=float)


def role_moment_constant(drives: DrivesDescription, role: Role) -> float:
    """kappa = Q/T (m) of the role."""
    return drives.rotor_moment_constant_m if is_rotor(role) else drives.water_moment_constant_m


def thrust_limits(drives: DrivesDescription, role: Role, failed: np.ndarray | None = None) -> ThrustLimits:
    """Thrust bounds per unit: rotor 0..k_f w_max^2, thruster +-k_w w_max^2; a failed unit gets 0..0."""
    if is_rotor(role):
        t_max = drives.rotor_thrust_coefficient * drives.rotor_max_speed_rad_s**2
        lo, hi = np.zeros(6), np.full(6, t_max)
    else:
        t_max = drives.water_thrust_coefficient * drives.water_max_speed_rad_s**2
        lo, hi = np.full(6, -t_max), np.full(6, t_max)
    if failed is not None:
        mask = np.asarray(failed, dtype=bool)
        lo[mask] = 0.0
        hi[mask] = 0.0
    return ThrustLimits(lo, hi)


def motor_command_from_thrust(drives: DrivesDescription, role: Role, thrust_n: np.ndarray) -> np.ndarray:
    """Inverse thrust curve: thrust per unit (N) -> normalised motor channel u in [-1, 1].

    Rotor: T = k_f (u w_max)^2, u in [0, 1] (negative thrust is clipped to 0).
    Thruster: T = k_w w|w| with w = u w_max_water, u in [-1, 1]. Non-finite thrust maps to 0.
    """
    t = np.asarray(thrust_n, dtype=float)
    values = [x if math.isfinite(x) else 0.0 for x in t.ravel().tolist()]  # Python floats round as numpy
    if is_rotor(role):
        k, w_max = drives.rotor_thrust_coefficient, drives.rotor_max_speed_rad_s
        u = [math.sqrt((x if x > 0.0 else 0.0) / k) / w_max for x in values]
        return np.array([x if x < 1.0 else 1.0 for x in u]).reshape(t.shape)  # u >= 0 already
    k, w_max = drives.water_thrust_coefficient, drives.water_max_speed_rad_s
    u = [_sign(x) * math.sqrt(abs(x) / k) / w_max for x in values]
    return np.array([-1.0 if x < -1.0 else 1.0 if x > 1.0 else x for x in u]).reshape(t.shape)


def thrust_from_motor_command(drives: DrivesDescription, role: Role, command: np.ndarray) -> np.ndarray:
    """Forward thrust curve (N) of a normalised motor command, the inverse of `motor_command_from_thrust`."""
    u = np.asarray(command, dtype=float)
    if is_rotor(role):
        return drives.rotor_thrust_coefficient * (np.clip(u, 0.0, 1.0) * drives.rotor_max_speed_rad_s) ** 2
    w = np.clip(u, -1.0, 1.0) * drives.water_max_speed_rad_s
    return drives.water_thrust_coefficient * w * np.abs(w)

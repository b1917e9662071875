"""Magnetometer: a fixed NED Earth field (gauss) seen in body FRD axes, plus white noise."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sitl.sensors.imu import Rotation, rotation_rows


@dataclass(frozen=True)
class MagParams:
    """Earth field at home in NED (gauss; default ~ Zurich, PX4 SITL's home), noise sigma per axis (gauss) and the
    residual hard-iron offset in body FRD (gauss; the plant draws it, docs/parameters.md §5)."""

    field_ned_gauss: tuple[float, float, float] = (0.21, 0.015, 0.43)
    noise_sigma_gauss: float = 0.002
    hard_iron_gauss: tuple[float, float, float] = (0.0, 0.0, 0.0)


def read_mag(data: Any, params: MagParams, rng: np.random.Generator, rot: Rotation | None = None,
             noise: Sequence[float] | None = None) -> np.ndarray:
    """Field in body FRD (gauss): R^T m_ned + hard iron + noise, R from the plant snapshot's quaternion (x, y, z, w)
    (`rot`: R if the caller has it). Uses 3 standard normals, drawn from `rng` unless `noise` holds them."""
    if rot is None:
        rot = rotation_rows(data.q[3:7])
    if noise is None:
        noise = rng.standard_normal(3).tolist()
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rot
    m0, m1, m2 = params.field_ned_gauss
    sigma = params.noise_sigma_gauss
    b0, b1, b2 = params.hard_iron_gauss
    return np.array([r00 * m0 + r10 * m1 + r20 * m2 + b0 + sigma * noise[0],
                     r01 * m0 + r11 * m1 + r21 * m2 + b1 + sigma * noise[1],
                     r02 * m0 + r12 * m1 + r22 * m2 + b2 + sigma * noise[2]])

"""IMU: specific force and body rates in FRD with white noise and a slowly drifting (Gauss-Markov) bias.

Noise model after the RotorS / PX4 Gazebo IMU plugin (ADIS16448 figures): white noise of density
sigma (per sqrt(Hz)) is sampled as sigma / sqrt(dt); the bias follows b <- phi b + sigma_bd w with
phi = exp(-dt / tau) and sigma_bd^2 = sigma_b^2 tau / 2 (1 - exp(-2 dt / tau)), plus a turn-on bias.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

IMU_NOISE_DRAWS = 12  # read_imu: accel bias walk, gyro bias walk, accel white, gyro white (3 each)
Rotation = Sequence[Sequence[float]]
"""A 3x3 rotation body FRD -> world NED: `rotation_rows`' tuples of Python floats or `rotation_body_to_ned`'s array."""


def rotation_rows(quat_xyzw: Sequence[float]) -> tuple[tuple[float, float, float], ...]:
    """Rows of the rotation R (body FRD -> world NED) of a unit quaternion stored x, y, z, w (pinocchio order), as
    Python floats (for per-axis sensor arithmetic without numpy calls)."""
    x, y, z, w = np.asarray(quat_xyzw, dtype=float).tolist()
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


def rotation_body_to_ned(quat_xyzw: np.ndarray) -> np.ndarray:
    """3x3 rotation R (body FRD -> world NED) of a unit quaternion stored x, y, z, w (pinocchio order)."""
    return np.array(rotation_rows(quat_xyzw))


@dataclass(frozen=True)
class ImuParams:
    """IMU noise figures (SI units) and the gravity the plant uses (m/s^2, +z in NED)."""

    gravity_m_s2: float = 9.81
    accel_noise_density: float = 4.0e-3  # m/s^2 / sqrt(Hz)
    accel_bias_random_walk: float = 6.0e-3  # m/s^3 / sqrt(Hz)
    accel_bias_correlation_time_s: float = 300.0
    accel_turn_on_bias_sigma: float = 0.02  # m/s^2
    gyro_noise_density: float = 1.8665e-4  # rad/s / sqrt(Hz)
    gyro_bias_random_walk: float = 3.8785e-5  # rad/s^2 / sqrt(Hz)
    gyro_bias_correlation_time_s: float = 1000.0
    gyro_turn_on_bias_sigma: float = 1.0e-3  # rad/s


@dataclass
class ImuState:
    """The drifting biases (the IMU's Data): accel (m/s^2) and gyro (rad/s), FRD."""

    accel_bias: np.ndarray
    gyro_bias: np.ndarray

    @classmethod
    def initial(cls, params: ImuParams, rng: np.random.Generator) -> ImuState:
        """Turn-on biases drawn from N(0, turn_on_sigma^2) per axis."""
        return cls(rng.normal(0.0, params.accel_turn_on_bias_sigma, 3),
                   rng.normal(0.0, params.gyro_turn_on_bias_sigma, 3))


@dataclass(frozen=True)
class ImuReading:
    accel_frd: np.ndarray  # specific force, m/s^2
    gyro_frd: np.ndarray  # rad/s


@cache
def _drift_factors(random_walk: float, tau_s: float, dt_s: float) -> tuple[float, float]:
    """(phi, sigma_bd) of the Gauss-Markov bias over dt_s (module docstring); constant for a run's period."""
    phi = np.exp(-dt_s / tau_s)
    sigma_bd = np.sqrt(random_walk**2 * tau_s / 2.0 * (1.0 - np.exp(-2.0 * dt_s / tau_s)))
    return float(phi), float(sigma_bd)


def _drift(bias: np.ndarray, phi: float, sigma_bd: float, w: Sequence[float]) -> list[float]:
    """b <- phi b + sigma_bd w per axis (Python floats: the values numpy's elementwise ops give)."""
    b0, b1, b2 = bias.tolist()
    return [phi * b0 + sigma_bd * w[0], phi * b1 + sigma_bd * w[1], phi * b2 + sigma_bd * w[2]]


def _specific_force(accel_body: Sequence[float], gravity_m_s2: float, rot: Rotation) -> list[float]:
    """f = a - R^T g_ned per axis (Python floats); R^T (0, 0, g) is g times R's last row."""
    r20, r21, r22 = rot[2]
    return [accel_body[0] - gravity_m_s2 * r20, accel_body[1] - gravity_m_s2 * r21, accel_body[2] - gravity_m_s2 * r22]


def specific_force_frd(data: Any, gravity_m_s2: float, rot: Rotation | None = None) -> np.ndarray:
    """Ideal accelerometer reading f = a - R^T g_ned (m/s^2, FRD) from the plant's `accel_body` and attitude
    (`rot`: R of the snapshot if the caller has it)."""
    if rot is None:
        rot = rotation_rows(data.q[3:7])
    return np.array(_specific_force(np.asarray(data.accel_body, dtype=float).tolist(), gravity_m_s2, rot))


def read_imu(data: Any, params: ImuParams, state: ImuState, dt_s: float, rng: np.random.Generator,
             rot: Rotation | None = None, noise: Sequence[float] | None = None) -> ImuReading:
    """One IMU sample of the plant snapshot `data` (PlantData: q, v, accel_body); advances the biases by dt_s.
    `rot`: R of the snapshot if the caller has it. Uses 12 standard normals: accel bias walk, gyro bias walk,
    accel white noise, gyro white noise (3 each, in this order), drawn from `rng` unless `noise` holds them (the
    next 12 of the same stream, drawn ahead in a block). Per-axis arithmetic in Python floats."""
    if noise is None:
        noise = rng.standard_normal(IMU_NOISE_DRAWS).tolist()
    if rot is None:
        rot = rotation_rows(data.q[3:7])
    accel_phi, accel_sigma_bd = _drift_factors(params.accel_bias_random_walk, params.accel_bias_correlation_time_s,
                                               dt_s)
    gyro_phi, gyro_sigma_bd = _drift_factors(params.gyro_bias_random_walk, params.gyro_bias_correlation_time_s, dt_s)
    accel_bias = _drift(state.accel_bias, accel_phi, accel_sigma_bd, noise[0:3])
    gyro_bias = _drift(state.gyro_bias, gyro_phi, gyro_sigma_bd, noise[3:6])
    state.accel_bias, state.gyro_bias = np.array(accel_bias), np.array(gyro_bias)
    white = _white_factor(dt_s)
    accel_sigma, gyro_sigma = params.accel_noise_density * white, params.gyro_noise_density * white
    f0, f1, f2 = _specific_force(data.accel_body.tolist(), params.gravity_m_s2, rot)
    w0, w1, w2 = data.v[3:6].tolist()
    (a0, a1, a2), (g0, g1, g2) = accel_bias, gyro_bias
    return ImuReading(np.array([f0 + a0 + accel_sigma * noise[6], f1 + a1 + accel_sigma * noise[7],
                                f2 + a2 + accel_sigma * noise[8]]),
                      np.array([w0 + g0 + gyro_sigma * noise[9], w1 + g1 + gyro_sigma * noise[10],
                                w2 + g2 + gyro_sigma * noise[11]]))


@cache
def _white_factor(dt_s: float) -> float:
    """1 / sqrt(dt): white noise of density sigma per sqrt(Hz) sampled at dt has sigma / sqrt(dt)."""
    return float(1.0 / np.sqrt(dt_s))

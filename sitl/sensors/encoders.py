"""Joint and bevel encoders: quantised angles plus white noise; joint rates with noise; applied torques."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from autopilot.vehicle.angles import wrap_angle
from mav_bridge.hil import N_UNITS, DriveState, JointState


@dataclass(frozen=True)
class EncoderParams:
    """Resolutions (rad per count), noise sigmas (rad, rad/s, N m) and the joint encoders' zero offsets (rad; the
    plant draws them, docs/parameters.md §5)."""

    joint_resolution_rad: float = 2.0 * np.pi / 2**14  # 14-bit absolute encoder
    joint_noise_sigma_rad: float = 1.0e-4
    joint_rate_noise_sigma_rad_s: float = 5.0e-3
    effort_noise_sigma_n_m: float = 0.0
    bevel_resolution_rad: float = 2.0 * np.pi / 2**12  # 12-bit servo encoder
    bevel_noise_sigma_rad: float = 5.0e-4
    joint_offset_rad: tuple[float, ...] = (0.0,) * 6


def quantise(angle_rad: np.ndarray, resolution_rad: float) -> np.ndarray:
    """Round angles to the nearest encoder count."""
    return (np.asarray(angle_rad) / resolution_rad).round() * resolution_rad


def _quantise(angles_rad: list[float], resolution_rad: float) -> list[float]:
    """`quantise` on Python floats: the same values, zeros keeping their sign (numpy's round of -0.3 is -0.0)."""
    try:
        return [round(a / resolution_rad) * resolution_rad or math.copysign(0.0, a) for a in angles_rad]
    except (ValueError, OverflowError):  # a NaN or an infinity: numpy's values
        return quantise(np.array(angles_rad), resolution_rad).tolist()


JOINT_NOISE_DRAWS = 18  # read_joints: the 3 x 6 noise of angle, rate and effort
DRIVE_NOISE_DRAWS = 6  # read_drives: the bevel noise
_NO_THRUST = np.full(N_UNITS, math.nan)  # thrust not measured
_NO_THRUST.flags.writeable = False


def read_joints(data: Any, params: EncoderParams, rng: np.random.Generator,
                noise: Sequence[float] | None = None) -> JointState:
    """Arm joint encoders of the plant snapshot (q[7:13], v[6:12], joint_effort): the three rows plus their noise
    (JOINT_NOISE_DRAWS standard normals, row by row; drawn from `rng` unless `noise` holds them), the angles with
    their zero offsets, quantised. Per-joint arithmetic in Python floats."""
    if noise is None:
        noise = rng.standard_normal(JOINT_NOISE_DRAWS).tolist()
    s_q, s_v, s_e = params.joint_noise_sigma_rad, params.joint_rate_noise_sigma_rad_s, params.effort_noise_sigma_n_m
    angle = [x + b + s_q * w for x, b, w in zip(data.q[7:13].tolist(), params.joint_offset_rad, noise[0:6])]
    rate = [x + s_v * w for x, w in zip(data.v[6:12].tolist(), noise[6:12])]
    effort = [x + s_e * w for x, w in zip(np.asarray(data.joint_effort, dtype=float).tolist(), noise[12:18])]
    return JointState(np.array(_quantise(angle, params.joint_resolution_rad)), np.array(rate), np.array(effort))


def read_drives(data: Any, params: EncoderParams, rng: np.random.Generator, true_thrust: bool = True,
                noise: Sequence[float] | None = None) -> DriveState:
    """Bevel encoders (wrapped to [-pi, pi)), motor speeds, thrusts and roles of the six drive units; the thrust is
    the plant's true thrust (ground truth) or, with `true_thrust` False, NaN (not measured). Uses DRIVE_NOISE_DRAWS
    standard normals, drawn from `rng` unless `noise` holds them."""
    if noise is None:
        noise = rng.standard_normal(DRIVE_NOISE_DRAWS).tolist()
    sigma = params.bevel_noise_sigma_rad
    beta = _quantise([b + sigma * w for b, w in zip(np.asarray(data.beta, dtype=float).tolist(), noise, strict=True)],
                     params.bevel_resolution_rad)
    thrust = np.asarray(data.thrust, dtype=float) if true_thrust else _NO_THRUST
    return DriveState(np.array([wrap_angle(b) for b in beta]), np.asarray(data.motor_speed, dtype=float), thrust,
                      tuple(map(int, np.asarray(data.role).tolist())))

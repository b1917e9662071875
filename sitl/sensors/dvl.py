"""DVL (Water Linked A50 class): bottom-lock velocity of the transducer and its range to the bottom.

Velocity of the transducer relative to the (fixed) ground in body FRD, v_t = v + w x r (docs/hil.md §4.3, r the
transducer lever arm), times a scale factor, plus white noise. Altitude: the range along body +z from the
transducer to the ground,
the ray p_t + t R e_z cut with the ground's local plane z = g(x_t) + s (x - x_t) below the transducer (the world's
ground is uniform in y), t = (g(x_t) - z_t) / (d_z - s d_x), plus white noise. The DVL needs water: no bottom lock
with the transducer less than `min_depth_m` below the surface, nor with the range outside [min, max]; a seeded
fraction of pings drops out (confidence 0, no velocity, no range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from autopilot.vehicle.hydrodynamics import cross3
from mav_bridge.hil import DvlReading
from sitl.sensors.imu import rotation_body_to_ned

DVL_NOISE_DRAWS = 5  # 3 velocity, 1 range, 1 dropout


@dataclass(frozen=True)
class DvlParams:
    """Transducer lever arm (body FRD, m), water surface (NED z), noise sigmas (m/s, m), range limits (m), the
    depth below the surface needed for bottom lock (m), the dropout probability per ping and the velocity scale
    factor (the plant draws it, docs/parameters.md §5)."""

    transducer_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    water_surface_z: float = 1.0e9
    velocity_sigma_m_s: float = 0.005
    altitude_sigma_m: float = 0.01
    min_range_m: float = 0.05
    max_range_m: float = 50.0
    min_depth_m: float = 0.02
    dropout_probability: float = 0.02
    velocity_scale: float = 1.0


def range_to_ground_m(p_ned: np.ndarray, beam_ned: np.ndarray, ground: Any) -> float:
    """Range (m) from `p_ned` along the unit `beam_ned` to the ground's local plane below p; inf if the beam does
    not reach it (pointing up or along the slope, or p under the ground). `ground`: ground_height_ned, ground_slope."""
    height = float(ground.ground_height_ned(p_ned[0], p_ned[1])) - float(p_ned[2])
    slope = float(ground.ground_slope(p_ned[0]))
    closing = float(beam_ned[2]) - slope * float(beam_ned[0])
    if height <= 0.0 or closing <= 1e-6:
        return math.inf
    return height / closing


def read_dvl(data: Any, params: DvlParams, ground: Any, time_delta_usec: int, rng: np.random.Generator,
             rot: np.ndarray | None = None) -> DvlReading:
    """One DVL ping of the plant snapshot `data` (q: p_ned, quat x, y, z, w; v: body FRD twist; `rot`: R if the
    caller has it) over the world `ground`; `time_delta_usec`: time since the previous ping. Always draws
    DVL_NOISE_DRAWS random numbers."""
    noise = rng.standard_normal(4)
    dropped = rng.random() < params.dropout_probability
    lever = np.asarray(params.transducer_frd_m, dtype=float)
    if rot is None:
        rot = rotation_body_to_ned(data.q[3:7])
    p_t = np.asarray(data.q[0:3], dtype=float) + rot @ lever
    wet = p_t[2] - params.water_surface_z > params.min_depth_m
    distance = range_to_ground_m(p_t, rot[:, 2], ground)
    in_range = params.min_range_m <= distance <= params.max_range_m
    if dropped or not wet or not in_range:
        return DvlReading(int(time_delta_usec), np.full(3, math.nan), math.nan, 0.0)
    v_t = np.asarray(data.v[0:3], dtype=float) + cross3(data.v[3:6], lever)
    return DvlReading(int(time_delta_usec), params.velocity_scale * v_t + params.velocity_sigma_m_s * noise[:3],
                      distance + params.altitude_sigma_m * noise[3], 1.0)

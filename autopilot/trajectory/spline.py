"""Position trajectories: cubic splines through timed waypoints in R^3 (docs/trajectory.md, paper eq. 20).

`SplineTrajectory` is a pure function of time t (s) -> (p, v, a); frame-agnostic (the caller's frame,
e.g. world NED). Before the first and after the last waypoint the end point is held (v = a = 0).
Two shapes:
- "clamped" (default): one `scipy.interpolate.CubicSpline(bc_type="clamped")` through all waypoints:
  zero velocity at the two ends, continuous acceleration, the waypoints passed without stopping.
- "stop": a cubic Hermite segment per interval with zero velocity at every waypoint, so a repeated
  waypoint is an exact hold (the paper's hover windows) and no segment overshoots.
- "rest": one interpolating quintic spline (`scipy.interpolate.make_interp_spline(k=5)`) with zero velocity
  and acceleration at the two ends: C2 into and out of the hold before and after it (docs/trajectory.md (1.2)).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.interpolate import BSpline, CubicHermiteSpline, CubicSpline, PPoly, make_interp_spline

Shape = Literal["clamped", "stop", "rest"]


@dataclass(frozen=True)
class TrajectorySample:
    """Position (m), velocity (m/s) and acceleration (m/s^2) at one time."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class SplineTrajectory:
    """Cubic (or, shape "rest", quintic) spline through (times_s[i], points[i]); immutable after construction."""

    def __init__(self, times_s: np.ndarray, points: np.ndarray, shape: Shape = "clamped") -> None:
        t = np.asarray(times_s, dtype=float)
        y = np.asarray(points, dtype=float)
        if y.ndim == 1:
            y = y[:, None]
        if t.ndim != 1 or t.size < 2 or y.shape[0] != t.size:
            raise ValueError(f"need >= 2 waypoints with one time each, got times {t.shape} and points {y.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise ValueError("waypoint times and points must be finite")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError("waypoint times must be strictly increasing")
        if shape == "clamped":
            pos: PPoly = CubicSpline(t, y, bc_type="clamped", axis=0)
        elif shape == "stop":
            pos = CubicHermiteSpline(t, y, np.zeros_like(y), axis=0)
        elif shape == "rest":
            pos = _quintic_at_rest(t, y)
        else:
            raise ValueError(f"unknown spline shape {shape!r}")
        # per piece, the coefficients of p, v, a side by side (v, a padded with zero high orders) as Python floats,
        # highest order first: one evaluation of all 3 d values in plain floats (see `_cubic_piece`)
        pad = [np.concatenate((np.zeros((k,) + poly.c.shape[1:]), poly.c))
               for k, poly in ((1, pos.derivative(1)), (2, pos.derivative(2)))]
        coef = np.concatenate((pos.c, *pad), axis=-1)  # (order + 1, pieces, 3 d)
        self._piece = _cubic_piece if coef.shape[0] == 4 else _quintic_piece
        self._pieces: list[tuple[list[float], ...]] = [tuple(coef[k, i].tolist() for k in range(coef.shape[0]))
                                                       for i in range(coef.shape[1])]
        self._times: list[float] = t.tolist()
        self.times_s = t
        self.points = y

    @property
    def start_s(self) -> float:
        return float(self.times_s[0])

    @property
    def end_s(self) -> float:
        return float(self.times_s[-1])

    def sample(self, t_s: float) -> TrajectorySample:
        """(p, v, a) at time t_s; held at the end points outside [start_s, end_s]."""
        return TrajectorySample(*self.sample_arrays(t_s))

    def sample_arrays(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`sample` as a tuple (p, v, a), without the `TrajectorySample`."""
        if not math.isfinite(t_s):
            raise ValueError(f"time must be finite, got {t_s}")
        times = self._times
        if t_s < times[0] or t_s > times[-1]:
            end = self.points[0] if t_s < times[0] else self.points[-1]
            zero = np.zeros_like(end)
            return end.copy(), zero, zero.copy()
        i = min(bisect_right(times, t_s) - 1, len(times) - 2)
        pva = np.array(self._piece(self._pieces[i], t_s - times[i]))
        d = self.points.shape[1]
        return pva[:d], pva[d:2 * d], pva[2 * d:]


def _quintic_at_rest(t: np.ndarray, y: np.ndarray) -> PPoly:
    """The interpolating quintic spline through (t, y) with zero first and second derivatives at both ends, as a
    PPoly with one piece per waypoint interval (scipy's B-spline form has zero-length pieces at the end knots)."""
    at_rest = [(1, np.zeros(y.shape[1])), (2, np.zeros(y.shape[1]))]  # zero velocity and acceleration at an end
    spline = make_interp_spline(t, y, k=5, bc_type=(at_rest, at_rest), axis=0)
    cols = [PPoly.from_spline(BSpline(spline.t, spline.c[:, j], spline.k)) for j in range(y.shape[1])]
    x = cols[0].x
    keep = np.flatnonzero(np.diff(x) > 0.0)
    return PPoly(np.stack([p.c[:, keep] for p in cols], axis=-1), np.r_[x[keep], x[keep[-1] + 1]])


def _quintic_piece(c: tuple[list[float], ...], u: float) -> list[float]:
    """Value of one quintic piece at u = t - x_i from its coefficients c[k] (u^(5-k)), by Horner's rule."""
    return [((((c0 * u + c1) * u + c2) * u + c3) * u + c4) * u + c5 for c0, c1, c2, c3, c4, c5 in zip(*c)]


def _cubic_piece(c: tuple[list[float], ...], u: float) -> list[float]:
    """PPoly value of one cubic piece at u = t - x_i from its coefficients c[k] (u^(3-k)), in scipy's order
    (c3 + 0 + c2 u + c1 u^2 + c0 u^3 with u^k by repeated products), so it equals `PPoly.__call__` to the bit
    (zero-padded orders add +0) without its ~15 µs of call overhead."""
    z2 = u * u
    z3 = z2 * u
    return [c3 + 0.0 + c2 * u + c1 * z2 + c0 * z3 for c0, c1, c2, c3 in zip(*c)]

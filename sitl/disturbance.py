"""Wind gusts and current variation of the plant: seeded shaping filters, sampled once per control period.

Wind (docs/models.md §6): the steady wind (`--wind` plus the plant's drawn steady wind, `PlantModel.wind_draw`)
plus Dryden gusts, MIL-F-8785C / MIL-HDBK-1797 low-altitude form at the reference height GUST_HEIGHT_M, with the
wind at 20 ft W20 of the handbook's light or moderate turbulence or (`mean-wind`) the steady wind's own speed:
longitudinal u along the steady wind's horizontal direction, lateral v across it (horizontal), vertical w (NED
down), with σ_w = 0.1 W20, σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4, L_w = h, L_u = L_v = h / (0.177 + 0.000823
h)^1.2 (h in ft) and the frozen-field speed V = max(|steady wind|, GUST_MIN_SPEED_M_S). Current: the steady
current plus a first-order Gauss-Markov process on each horizontal axis (time constant CURRENT_TIME_CONSTANT_S,
σ = `current_variation` x |steady current|). All five are outputs of one linear system dx = A x dt + B dW,
y = C x, discretised exactly at the control period (Van Loan), started from its stationary distribution and
driven by the disturbance's own child of the plant seed: the sampled process has the continuous model's
variance and correlation at every lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FT_M = 0.3048
KNOT_M_S = 0.514444
GUST_W20_M_S = {"none": 0.0, "light": 15.0 * KNOT_M_S, "moderate": 30.0 * KNOT_M_S}  # MIL-HDBK-1797 W20
MEAN_WIND_GUSTS = "mean-wind"  # the gust level whose W20 is the steady wind's speed (σ_w = 0.1 |steady wind|)
GUST_LEVELS = ("none", MEAN_WIND_GUSTS, "light", "moderate")
GUST_HEIGHT_M = 10.0 * FT_M  # the low-altitude model's lowest height (10 ft): the vehicle flies below it
GUST_MIN_SPEED_M_S = 1.0  # frozen-field speed floor: a hovering vehicle in a near calm still sees the gusts change
CURRENT_TIME_CONSTANT_S = 15.0


@dataclass(frozen=True)
class DisturbanceSettings:
    """What the plant's disturbance is drawn with: the gust level (`GUST_LEVELS`), the steady wind's maximum
    speed (m/s; the drawn speed is U[0, max]) and the current variation (σ as a fraction of the steady speed). The
    defaults are off (`avvms sitl`'s); the paper scenario flies with mean-wind gusts, 2 m/s and 0.15
    (avvms/scenarios/specs.py)."""

    wind_gusts: str = "none"
    wind_steady_max_m_s: float = 0.0
    current_variation: float = 0.0

    def __post_init__(self) -> None:
        if self.wind_gusts not in GUST_LEVELS:
            raise ValueError(f"unknown gust level {self.wind_gusts!r}; known: {', '.join(GUST_LEVELS)}")
        if not (self.wind_steady_max_m_s >= 0.0 and self.current_variation >= 0.0):
            raise ValueError("the steady wind's maximum and the current variation must be >= 0")


def dryden_scales(w20_m_s: float, height_m: float = GUST_HEIGHT_M) -> tuple[np.ndarray, np.ndarray]:
    """(σ (3,) m/s, L (3,) m) of the u, v, w gusts: MIL-F-8785C low altitude (docs/models.md (6.1))."""
    h_ft = height_m / FT_M
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * w20_m_s
    sigma_uv, length_uv = sigma_w / base**0.4, height_m / base**1.2
    return np.array([sigma_uv, sigma_uv, sigma_w]), np.array([length_uv, length_uv, height_m])


def first_order(sigma: float, time_constant_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of σ sqrt(2 T) / (1 + T s) on unit white noise: variance σ², correlation e^{-|τ|/T}."""
    return (np.array([[-1.0 / time_constant_s]]), np.array([[1.0]]),
            np.array([[sigma * math.sqrt(2.0 * time_constant_s) / time_constant_s]]))


def dryden_second_order(sigma: float, time_constant_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of σ sqrt(T) (1 + √3 T s) / (1 + T s)² on unit white noise (Dryden lateral/vertical): variance σ²,
    correlation (1 - |τ| / (2 T)) e^{-|τ|/T} (docs/models.md (6.2))."""
    t = time_constant_s
    gain = sigma * math.sqrt(t) / (t * t)
    return (np.array([[0.0, 1.0], [-1.0 / (t * t), -2.0 / t]]), np.array([[0.0], [1.0]]),
            np.array([[gain, gain * math.sqrt(3.0) * t]]))


class ShapingFilter:
    """dx = A x dt + B dW, y = C x (W a vector of unit Wiener processes), discretised exactly at `dt_s`:
    x_{k+1} = Φ x_k + chol(Q) ξ_k, ξ_k ~ N(0, I) (Van Loan), x_0 ~ N(0, P∞)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, dt_s: float, rng: np.random.Generator):
        from scipy.linalg import cholesky, expm, solve_continuous_lyapunov  # here: `avvms sitl --help` needs no scipy

        n = a.shape[0]
        van_loan = expm(np.block([[-a, b @ b.T], [np.zeros((n, n)), a.T]]) * dt_s)
        self.phi = van_loan[n:, n:].T
        q = self.phi @ van_loan[:n, n:]
        self._noise = cholesky(0.5 * (q + q.T), lower=True)
        self.c, self._rng = c, rng
        stationary = solve_continuous_lyapunov(a, -b @ b.T)
        self.state = cholesky(0.5 * (stationary + stationary.T), lower=True) @ rng.standard_normal(n)

    def output(self) -> np.ndarray:
        return self.c @ self.state

    def advance(self) -> None:
        """One period: the next state, from len(state) standard normals of the filter's generator."""
        self.state = self.phi @ self.state + self._noise @ self._rng.standard_normal(len(self.state))


class Disturbance:
    """Steady wind and current plus gusts and current variation (NED, m/s), one sample per control period."""

    def __init__(self, settings: DisturbanceSettings, steady_wind_ned_m_s: np.ndarray,
                 steady_current_ned_m_s: np.ndarray, control_period_s: float, rng: np.random.Generator):
        from scipy.linalg import block_diag

        self.settings = settings
        self.steady_wind = np.asarray(steady_wind_ned_m_s, dtype=float).reshape(3)
        self.steady_current = np.asarray(steady_current_ned_m_s, dtype=float).reshape(3)
        horizontal = float(np.hypot(*self.steady_wind[:2]))
        self.gust_heading_rad = math.atan2(self.steady_wind[1], self.steady_wind[0]) if horizontal > 0.0 else 0.0
        self.gust_speed_m_s = max(horizontal, GUST_MIN_SPEED_M_S)
        self.gust_w20_m_s = horizontal if settings.wind_gusts == MEAN_WIND_GUSTS else GUST_W20_M_S[settings.wind_gusts]
        self.gust_sigma_m_s, self.gust_length_m = dryden_scales(self.gust_w20_m_s)
        self.current_sigma_m_s = settings.current_variation * float(np.hypot(*self.steady_current[:2]))
        t_u, t_v, t_w = self.gust_length_m / self.gust_speed_m_s
        s_u, s_v, s_w = self.gust_sigma_m_s
        blocks = [first_order(s_u, t_u), dryden_second_order(s_v, t_v), dryden_second_order(s_w, t_w),
                  first_order(self.current_sigma_m_s, CURRENT_TIME_CONSTANT_S),
                  first_order(self.current_sigma_m_s, CURRENT_TIME_CONSTANT_S)]
        a, b, c = (block_diag(*(blk[k] for blk in blocks)) for k in range(3))
        self.filter = ShapingFilter(a, b, c, control_period_s, rng)
        ch, sh = math.cos(self.gust_heading_rad), math.sin(self.gust_heading_rad)
        gust_to_ned = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])  # [u, v, w] -> NED
        # filter state -> [wind; current] offsets from the steady fields (NED), one product per period
        self._to_fields = np.vstack([gust_to_ned @ c[:3], c[3:5], np.zeros((1, c.shape[1]))])
        self._steady = np.r_[self.steady_wind, self.steady_current]

    @property
    def varies(self) -> bool:
        """Whether the fields change from period to period (gusts or current variation on)."""
        return bool(self._to_fields.any())

    def fields_ned(self) -> np.ndarray:
        """(6,) this period's [wind; current] (m/s, NED): steady plus gusts, steady plus the horizontal variation."""
        return self._steady + self._to_fields @ self.filter.state

    def apply(self, world) -> None:
        """Set this period's wind and current on `world` (`sitl.world.World`; finite by construction)."""
        fields = self.fields_ned()
        world.wind_velocity_ned, world.current_velocity_ned = fields[:3], fields[3:]

    def advance(self, world) -> None:
        """The next period's sample, applied to `world`."""
        self.filter.advance()
        self.apply(world)

    def record(self) -> dict:
        """The settings and the derived values, for plant_draw.json (m/s, m, s, rad)."""
        s = self.settings
        return {"wind_gusts": s.wind_gusts, "wind_steady_max_m_s": s.wind_steady_max_m_s,
                "current_variation": s.current_variation, "steady_wind_ned_m_s": self.steady_wind.tolist(),
                "gust_w20_m_s": self.gust_w20_m_s, "gust_height_m": GUST_HEIGHT_M,
                "gust_heading_rad": self.gust_heading_rad, "gust_speed_m_s": self.gust_speed_m_s,
                "gust_sigma_uvw_m_s": self.gust_sigma_m_s.tolist(), "gust_length_uvw_m": self.gust_length_m.tolist(),
                "current_sigma_m_s": self.current_sigma_m_s, "current_time_constant_s": CURRENT_TIME_CONSTANT_S}

"""Drive (land) mode: planar (x, y, ψ) errors, the skid-steer wheel realisation and the kinematic law
(docs/control.md §5).

Shared by the land SMC (`land_smc`) and the land PIDs (`land_pid`, `land_pid_fair`):
- `planar_errors`: the Kanayama errors (e_x, e_y, e_ψ) in the current body frame (Kanayama et al. 1990) plus the
  reference's forward speed/acceleration along its heading and its yaw rate;
- `kanayama_velocity`: the tracking law's body forward speed and yaw rate and their analytic time derivatives
  (measured v, r only); the kinematic `LandController` sends it straight to the wheels, the SMC uses it as
  its virtual reference velocity;
- `WheelRealisation`: the plant's wheels are speed-controlled (wheel channel = forward rolling speed set-point
  u·wheel_max_speed, positive = rolling towards body +x), so a dynamic law's desired body acceleration α and
  planar wrench [F_x, M_z] become wheel speeds (see its docstring);
- `ArmHold`: the arm locked at the reference's joint angles (joint PD + nominal gravity feed-forward).
Wheels: unit i at (x_i, y_i) in FRD (units 0-2 at y > 0), rolling speed of its hub v_i = v − r y_i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control import _kernels
from autopilot.control.base import Reference
from autopilot.dynamics.nominal import NominalModel, static_load
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.description import DrivesDescription


@dataclass(frozen=True)
class PlanarErrors:
    """Body-frame pose errors and the reference's planar rates (m, rad, m/s, rad/s, m/s², rad/s²)."""

    e_x: float
    e_y: float
    e_psi: float
    v_ref: float  # reference speed along its heading
    a_ref: float  # its time derivative (tangential acceleration)
    r_ref: float  # reference yaw rate (about world down)
    r_ref_dot: float
    v: float  # measured forward speed
    v_lat: float  # measured lateral speed
    r: float  # measured yaw rate


def planar_errors(reference: Reference, estimate: StateEstimate) -> PlanarErrors:
    """The planar errors and rates of the current step (`_kernels.planar_errors`; e_ψ wrapped to [-π, π))."""
    out = np.empty(10)
    _kernels.planar_errors(estimate.q, estimate.v, reference.q, reference.v, reference.a, out)
    e_x, e_y, d_psi, v_ref, a_ref, r_ref, r_ref_dot, v, v_lat, r = out.tolist()
    return PlanarErrors(e_x, e_y, wrap_angle(d_psi), v_ref, a_ref, r_ref, r_ref_dot, v, v_lat, r)


def kanayama_velocity(e: PlanarErrors, k_x: float, k_y: float, k_psi: float) -> tuple[np.ndarray, np.ndarray]:
    """([v_s, r_s], [v̇_s, ṙ_s]): v_s = v_ref cos e_ψ + k_x e_x, r_s = r_ref + v_ref k_y e_y + k_ψ sin e_ψ.

    Derivatives from the error kinematics ė_x = r e_y − v + v_ref cos e_ψ, ė_y = −r e_x + v_ref sin e_ψ,
    ė_ψ = r_ref − r (measured v, r; Kanayama et al. 1990, eq. 5).
    """
    ce, se = np.cos(e.e_psi), np.sin(e.e_psi)
    de_x = e.r * e.e_y - e.v + e.v_ref * ce
    de_y = -e.r * e.e_x + e.v_ref * se
    de_psi = e.r_ref - e.r
    rates = np.array([e.v_ref * ce + k_x * e.e_x, e.r_ref + e.v_ref * k_y * e.e_y + k_psi * se])
    accel = np.array([e.a_ref * ce - e.v_ref * se * de_psi + k_x * de_x,
                      e.r_ref_dot + k_y * (e.a_ref * e.e_y + e.v_ref * de_y) + k_psi * ce * de_psi])
    return rates, accel


@dataclass(frozen=True)
class TyreParams:
    """Nominal tyre model of the realisation (docs/drives.md §4, docs/parameters.md §4; the slip scales are [assume]
    values)."""

    slip_velocity_m_s: float = 0.05  # longitudinal: F = μ_x N tanh(slip / v_sl)
    lateral_velocity_m_s: float = 0.03  # lateral: F = −μ_l N tanh(v_lat / ε_l)
    max_friction_use: float = 0.9  # |F_i| ≤ this · μ_x N_i in the slip inverse
    model_speed_margin_m_s: float = 0.2  # anti-windup: |v_c − v| ≤ margin (m/s), |r_c − r| ≤ margin / track


class WheelRealisation:
    """Desired body acceleration α = [v̇, ṙ] and planar wrench τ = [F_x, M_z] -> six forward wheel speeds.

    The wheels are a stiff speed loop (tyre slip stiffness μ_x N / v_sl ≈ 550 N/(m/s) against a 4.6 kg body),
    so the body velocity follows the wheels' rolling speed and the wheel set-point is:
    1. the nominal planar model's velocity (v_c, r_c) = ∫ α dt (M_p α = the inertial part of τ), kept within
       `model_speed_margin` of the measured velocity (anti-windup when the plant cannot follow);
    2. plus the slip that transmits τ: τ split over the wheels by the least-norm F_i with Σ F_i = F_x,
       −Σ y_i F_i = M_z, plus the rolling resistance f_r N_i; slip_i = v_sl atanh(F_i / (μ_x N_i)), N_i = m g / 6;
    3. plus a lead T (α_v − α_r y_i) for the motor lag, the tyre lag v_sl / (μ_x g) and half a ZOH period.
    Speeds are scaled together to ±wheel_max_speed (keeps the turn radius); `saturated` reports it.
    """

    def __init__(self, drives: DrivesDescription, mass_kg: float, gravity_m_s2: float, dt_s: float,
                 tyre: TyreParams | None = None):
        self.tyre = tyre or TyreParams()
        pos = drives.unit_positions_m()
        self.wheel_x_m, self.wheel_y_m = pos[:, 0], pos[:, 1]
        self.radius_m = drives.wheel_radius_m
        self.max_speed_rad_s = drives.wheel_max_speed_rad_s
        self.normal_n = mass_kg * gravity_m_s2 / 6.0
        self.mu_x, self.mu_l = drives.longitudinal_friction, drives.lateral_friction
        self.f_r = drives.rolling_resistance
        self.lead_s = drives.motor_time_constant_s + self.tyre.slip_velocity_m_s / (self.mu_x * gravity_m_s2) + dt_s / 2
        b = np.vstack([np.ones(6), -self.wheel_y_m])
        self.split = b.T @ np.linalg.inv(b @ b.T)  # (6, 2): least-norm wheel forces of [F_x, M_z]
        self.track_m = float(np.max(np.abs(self.wheel_y_m)))
        self.model_rates: np.ndarray | None = None  # (v_c, r_c)
        self.saturated = False
        t = self.tyre
        self._scrub = list(zip(self.wheel_x_m.tolist(), (self.wheel_x_m * self.mu_l * self.normal_n).tolist()))
        self._consts = np.array([  # `_kernels.wheel_speeds`
            t.model_speed_margin_m_s, t.model_speed_margin_m_s / self.track_m, self.f_r * self.normal_n,
            t.lateral_velocity_m_s, self.mu_x * self.normal_n, t.max_friction_use, t.slip_velocity_m_s, self.lead_s,
            self.radius_m, self.max_speed_rad_s])

    def reset(self) -> None:
        self.model_rates, self.saturated = None, False

    def scrub_moment(self, r: float) -> float:
        """Yaw moment (N m) the lateral tyres oppose to a pure turn at rate r (rad/s): Σ x_i μ_l N tanh(x_i r/ε)."""
        eps = self.tyre.lateral_velocity_m_s
        return sum(c * math.tanh(x * r / eps) for x, c in self._scrub)

    def wheel_speeds(self, accel: np.ndarray, wrench: np.ndarray, measured: np.ndarray, dt: float) -> np.ndarray:
        """(6,) rolling speeds (rad/s). accel = [v̇, ṙ], wrench = [F_x, M_z], measured = [v, r]; dt = elapsed s."""
        restart = self.model_rates is None or dt <= 0.0
        if restart:
            self.model_rates = np.empty(2)
        speed = np.empty(6)
        self.saturated = _kernels.wheel_speeds(np.asarray(accel, dtype=float), np.asarray(wrench, dtype=float),
                                               np.asarray(measured, dtype=float), float(dt), restart, self.wheel_y_m,
                                               self.split, self._consts, self.model_rates, speed)
        return speed


class ArmHold:
    """Arm locked at the reference's joint angles: nominal gravity + PD with K_P = G ω², K_D = 2 G ω."""

    def __init__(self, nominal: NominalModel, gains: np.ndarray, bandwidth_rad_s: float):
        self.nominal, self.data = nominal, nominal.create_data()
        self.kp, self.kd = gains[6:] * bandwidth_rad_s**2, gains[6:] * 2.0 * bandwidth_rad_s

    def torque(self, reference: Reference, estimate: StateEstimate) -> np.ndarray:
        hold = static_load(self.nominal, self.data, estimate.q)[6:]
        return hold + self.kp * (reference.q[7:] - estimate.q[7:]) + self.kd * (reference.v[6:] - estimate.v[6:])


def elapsed_s(last_t: float | None, t: float, dt_nominal: float) -> float:
    """Control period from the estimate's time stamps; 0 (restart from the measurement) on the first call and
    after a gap or a backward jump (the domain was left and re-entered, or the plant restarted)."""
    if last_t is None:
        return 0.0
    step = t - last_t
    return step if 0.0 < step <= 5.0 * dt_nominal else 0.0

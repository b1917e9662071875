"""Ground contact of the six units: spring–damper normal force, tyre forces in wheel role, feet otherwise.

Contact point of unit i: its centre plus one wheel radius straight down (world +z). On ground penetration
δ > 0 (along the ground normal n, upward) the normal force is N = max(0, k δ + c δ̇). Tangential forces
(MATH.md §4.3, §11.4):
- wheel role: longitudinal F_x = −min(μ_x N, τ_max / r) tanh(s / v_s) with the slip velocity
  s = v_hub·e_roll − ω r (speed-controlled wheel, torque-limited), rolling resistance −f_r N tanh(v_roll / ε),
  lateral −μ_l N tanh(v_lat / ε); longitudinal forces act at the hub (the wheel's reaction torque on the
  body cancels their moment about the axle), lateral and normal forces at the contact point;
- any other role (feet): isotropic smooth Coulomb −μ_x N tanh(|v_t| / ε) v_t / |v_t| at the contact point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.vehicle.description import DrivesDescription
from autopilot.vehicle.hydrodynamics import cross, skew
from sitl.model import ROLE_WHEEL, ContactParameters
from sitl.world import World


@dataclass(frozen=True)
class ContactResult:
    wrench_body: np.ndarray  # (6,) on the base, FRD about the base origin
    normal_force_n: np.ndarray  # (6,)
    wheel_torque_n_m: np.ndarray  # (6,) wheel motor torque in the forward rolling sense (wheel role)
    mask: int  # bit i: unit i touches the ground


NO_CONTACT = ContactResult(np.zeros(6), np.zeros(6), np.zeros(6), 0)


@dataclass(frozen=True)
class GroundContact:
    drives: DrivesDescription
    params: ContactParameters
    positions_m: np.ndarray  # (6, 3) FRD unit centres

    def evaluate(self, rotation: np.ndarray, position_ned: np.ndarray, twist_body: np.ndarray,
                 axes_frd: np.ndarray, roles: np.ndarray, wheel_speed: np.ndarray, world: World) -> ContactResult:
        """Contact wrench on the base for base pose (R, p), base twist [v; w] (FRD) and unit axes (6, 3) FRD.

        Computed in the world frame; the ground is uniform in y (World), so its upward normal is
        n = [s, 0, -1] / sqrt(1 + s²) with s = dz/dx.
        """
        d, k = self.drives, self.params
        r_w = d.wheel_radius_m
        lever = self.positions_m @ rotation.T  # hub positions relative to the base origin, world
        hubs = position_ned + lever
        pen_z = hubs[:, 2] + r_w - world.ground_height_ned(hubs[:, 0], hubs[:, 1])
        touching = pen_z > 0.0
        if not touching.any():
            return NO_CONTACT
        slope = world.ground_slope(hubs[:, 0])
        inv = 1.0 / np.sqrt(1.0 + slope * slope)
        normal = np.zeros((6, 3))
        normal[:, 0] = slope * inv
        normal[:, 2] = -inv
        rot_w = rotation @ skew(twist_body[3:])  # R S(w): body lever -> world velocity
        v_hub = rotation @ twist_body[:3] + self.positions_m @ rot_w.T
        w_ned = rotation @ twist_body[3:]
        v_contact = v_hub + r_w * np.array([w_ned[1], -w_ned[0], 0.0])  # + w x (r_w e_z)
        n_force = touching * np.maximum(k.stiffness_n_m * pen_z * inv - k.damping_n_s_m * _dot(normal, v_contact), 0.0)
        forces = normal * n_force[:, None]  # world; normal and lateral forces act at the contact point
        at_hub = None
        torque = NO_CONTACT.wheel_torque_n_m
        wheel = touching & (roles == ROLE_WHEEL)
        if wheel.any():
            e_roll = _tangent((_E_X - axes_frd[:, :1] * axes_frd) @ rotation.T, normal)  # body x off the axle
            e_lat = cross(normal, e_roll)
            v_roll = _dot(v_hub, e_roll)
            f_long = -np.minimum(d.longitudinal_friction * n_force, d.wheel_max_torque_n_m / r_w) \
                * np.tanh((v_roll - wheel_speed * r_w) / k.slip_velocity_m_s)
            f_roll = d.rolling_resistance * n_force * np.tanh(v_roll / k.lateral_velocity_m_s)
            f_side = d.lateral_friction * n_force * np.tanh(_dot(v_contact, e_lat) / k.lateral_velocity_m_s)
            at_hub = e_roll * (wheel * (f_long - f_roll))[:, None]
            forces = forces - e_lat * (wheel * f_side)[:, None]
            torque = wheel * (r_w * f_long)  # motor torque in the forward rolling sense
        feet = touching & ~wheel
        if feet.any():
            v_t = v_contact - _dot(v_contact, normal)[:, None] * normal
            speed = np.sqrt(_dot(v_t, v_t))
            scale = d.longitudinal_friction * n_force * np.tanh(speed / k.foot_velocity_m_s) / np.maximum(speed, 1e-12)
            forces = forces - v_t * (feet * scale)[:, None]
        total = forces.sum(axis=0)
        # moment about the base origin: contact points sit r_w below the hubs (world +z)
        moment = cross(lever, forces).sum(axis=0) + r_w * np.array([-total[1], total[0], 0.0])
        if at_hub is not None:
            total = total + at_hub.sum(axis=0)
            moment = moment + cross(lever, at_hub).sum(axis=0)
        wrench = np.concatenate([total @ rotation, moment @ rotation])  # world -> FRD
        return ContactResult(wrench, n_force, torque, int(np.dot(n_force > 0.0, _BITS)))


_E_X = np.array([1.0, 0.0, 0.0])
_BITS = 1 << np.arange(6)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (n, 3) arrays."""
    return (a * b).sum(axis=1)


def _tangent(direction: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Unit vectors of `direction` (n, 3) projected onto the planes with unit normals `normal` (n, 3)."""
    t = direction - _dot(direction, normal)[:, None] * normal
    return t / np.maximum(np.sqrt(_dot(t, t)), 1e-12)[:, None]

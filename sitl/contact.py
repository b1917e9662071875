"""Ground contact of the six units: spring–damper normal force, tyre forces in wheel role, feet otherwise.

Contact point of unit i: its centre plus one wheel radius straight down (world +z). On ground penetration
δ > 0 (along the ground normal n, upward) the normal force is N = max(0, k δ + c δ̇). Tangential forces
(docs/drives.md §4, docs/parameters.md §4):
- wheel role: longitudinal F_x = −min(μ_x N, τ_max / r) tanh(s / v_s) with the slip velocity
  s = v_hub·e_roll − ω r (speed-controlled wheel, torque-limited), rolling resistance −f_r N tanh(v_roll / ε),
  lateral −μ_l N tanh(v_lat / ε); longitudinal forces act at the hub (the wheel's reaction torque on the
  body cancels their moment about the axle), lateral and normal forces at the contact point;
- any other role (feet): isotropic smooth Coulomb −μ_x N tanh(|v_t| / ε) v_t / |v_t| at the contact point.

The contact frames [n, e_roll, e_lat] (world) are geometric and change slowly: `frames` computes them once
per physics substep; `evaluate` (every integrator stage) uses them with the stage's pose and velocity.
The ground is uniform in y (World), so n = [s, 0, -1] / sqrt(1 + s²) with the slope s = dz/dx.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.vehicle.description import DrivesDescription
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.hydrodynamics import cross
from sitl.model import ContactParameters
from sitl.world import World

CLEARANCE_M = 0.2  # contact points higher than this above the ground cannot touch it within a substep
_E_X = np.array([1.0, 0.0, 0.0])
_BITS = 1 << np.arange(6)


@dataclass(frozen=True)
class ContactResult:
    wrench_body: np.ndarray  # (6,) on the base, FRD about the base origin
    normal_force_n: np.ndarray  # (6,)
    wheel_torque_n_m: np.ndarray  # (6,) wheel motor torque in the forward rolling sense (wheel role)
    mask: int  # bit i: unit i touches the ground


NO_CONTACT = ContactResult(np.zeros(6), np.zeros(6), np.zeros(6), 0)


@dataclass(frozen=True)
class ContactFrames:
    """Per-substep contact geometry of the six units (world frame)."""

    axes: np.ndarray  # (6, 3, 3) rows n (up), e_roll, e_lat
    cos_slope: np.ndarray  # (6,) 1 / sqrt(1 + s²): vertical penetration -> normal depth
    wheel: np.ndarray  # (6,) bool: wheel role


@dataclass(frozen=True)
class GroundContact:
    drives: DrivesDescription
    params: ContactParameters
    positions_m: np.ndarray  # (6, 3) FRD unit centres

    def frames(self, rotation: np.ndarray, position_ned: np.ndarray, unit_axes_frd: np.ndarray,
               roles: np.ndarray, world: World) -> ContactFrames | None:
        """Contact frames under the units: e_roll = body x without its component along the unit axis (wheel:
        the rolling direction), projected onto the ground plane; e_lat = n x e_roll. None when every contact
        point is more than CLEARANCE_M above the ground (no contact within a substep)."""
        hubs = position_ned + self.positions_m @ rotation.T
        x = hubs[:, 0]
        gap = world.ground_height_ned(x, hubs[:, 1]) - hubs[:, 2] - self.drives.wheel_radius_m
        if np.count_nonzero(gap <= CLEARANCE_M) == 0:
            return None
        slope = world.ground_slope(x)
        inv = 1.0 / np.sqrt(1.0 + slope * slope)
        normal = np.zeros((6, 3))
        normal[:, 0] = slope * inv
        normal[:, 2] = -inv
        wheel = roles == DriveRole.WHEEL
        forward = np.where(wheel[:, None], _E_X - unit_axes_frd[:, :1] * unit_axes_frd, _E_X) @ rotation.T
        forward = forward - (forward * normal).sum(axis=1)[:, None] * normal
        norm = np.sqrt((forward * forward).sum(axis=1))
        forward = np.where((norm > 1e-6)[:, None], forward / np.maximum(norm, 1e-6)[:, None], _E_X)  # nose down
        axes = np.empty((6, 3, 3))
        axes[:, 0], axes[:, 1], axes[:, 2] = normal, forward, cross(normal, forward)
        return ContactFrames(axes, inv, wheel)

    def evaluate(self, frames: ContactFrames | None, rotation: np.ndarray, position_ned: np.ndarray,
                 twist_body: np.ndarray, wheel_speed: np.ndarray, world: World) -> ContactResult:
        """Contact wrench on the base for base pose (R, p) and base twist [v; w] (FRD)."""
        if frames is None:
            return NO_CONTACT
        d, k = self.drives, self.params
        r_w = d.wheel_radius_m
        lever = self.positions_m @ rotation.T  # hubs relative to the base origin, world
        hubs = position_ned + lever
        pen_z = hubs[:, 2] + r_w - world.ground_height_ned(hubs[:, 0], hubs[:, 1])
        touching = pen_z > 0.0
        if np.count_nonzero(touching) == 0:
            return NO_CONTACT
        w_ned = rotation @ twist_body[3:]
        v_hub = rotation @ twist_body[:3] + cross(w_ned, lever)
        v_contact = v_hub + r_w * np.array([w_ned[1], -w_ned[0], 0.0])  # + w x (r_w e_z)
        local = (frames.axes @ v_contact[:, :, None])[:, :, 0]  # [v_n, v_roll, v_lat] at the contact point
        n_force = touching * np.maximum(k.stiffness_n_m * pen_z * frames.cos_slope - k.damping_n_s_m * local[:, 0],
                                        0.0)
        wheel = frames.wheel
        v_roll = (frames.axes[:, 1, :] * v_hub).sum(axis=1)
        speed_t = np.sqrt(local[:, 1] ** 2 + local[:, 2] ** 2)
        foot = d.longitudinal_friction * n_force * np.tanh(speed_t / k.foot_velocity_m_s) / np.maximum(speed_t, 1e-12)
        side = d.lateral_friction * n_force * np.tanh(local[:, 2] / k.lateral_velocity_m_s)
        f_long = -np.minimum(d.longitudinal_friction * n_force, d.wheel_max_torque_n_m / r_w) \
            * np.tanh((v_roll - wheel_speed * r_w) / k.slip_velocity_m_s)
        f_roll = d.rolling_resistance * n_force * np.tanh(v_roll / k.lateral_velocity_m_s)
        # forces in the contact frames: at the contact points [N, roll, lat], at the hubs along e_roll
        at_contact = np.empty((6, 3))
        at_contact[:, 0] = n_force
        at_contact[:, 1] = np.where(wheel, 0.0, -foot * local[:, 1])
        at_contact[:, 2] = np.where(wheel, -side, -foot * local[:, 2])
        hub_roll = np.where(wheel, f_long - f_roll, 0.0)
        forces = (at_contact[:, None, :] @ frames.axes)[:, 0, :]  # world
        total_c = forces.sum(axis=0)
        forces += frames.axes[:, 1, :] * hub_roll[:, None]
        total = forces.sum(axis=0)
        # moment about the base origin; contact points sit r_w below the hubs (world +z)
        moment = cross(lever, forces).sum(axis=0) + r_w * np.array([-total_c[1], total_c[0], 0.0])
        wrench = np.concatenate([total @ rotation, moment @ rotation])  # world -> FRD
        torque = np.where(wheel & touching, r_w * f_long, 0.0)  # motor torque in the forward rolling sense
        return ContactResult(wrench, n_force, torque, int(np.dot(n_force > 0.0, _BITS)))

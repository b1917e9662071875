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

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.vehicle.description import DrivesDescription
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.hydrodynamics import skew
from sitl.drives.unit import wrench_map
from sitl.model import ContactParameters
from sitl.world import World

CLEARANCE_M = 0.2  # contact points higher than this above the ground cannot touch it within a substep
_WHEEL = int(DriveRole.WHEEL)


def _force_map_indices() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where `ContactFrames.force_map` (24, 21) takes the entries of axes (6, 3, 3): flat target indices,
    flat source indices into axes and their signs (see ContactFrames)."""
    target, source, sign = [], [], []
    for i in range(6):
        for k in range(3):
            for m in range(3):  # diag(axes_i): row k of unit i's frame
                target.append((3 * i + k) * 21 + 3 * i + m)
                source.append(9 * i + 3 * k + m)
                sign.append(1.0)
            target += [(3 * i + k) * 21 + 18, (3 * i + k) * 21 + 19]  # e_z x a = [-a_y, a_x, 0]
            source += [9 * i + 3 * k + 1, 9 * i + 3 * k]
            sign += [-1.0, 1.0]
        for m in range(3):  # e_roll of unit i at its hub
            target.append((18 + i) * 21 + 3 * i + m)
            source.append(9 * i + 3 + m)
            sign.append(1.0)
    return np.array(target), np.array(source), np.array(sign)


_MAP_TARGET, _MAP_SOURCE, _MAP_SIGN = _force_map_indices()


@dataclass(frozen=True)
class ContactResult:
    wrench_body: np.ndarray  # (6,) on the base, FRD about the base origin
    normal_force_n: np.ndarray  # (6,)
    wheel_torque_n_m: np.ndarray  # (6,) wheel motor torque in the forward rolling sense (wheel role)
    mask: int  # bit i: unit i touches the ground


NO_CONTACT = ContactResult(np.zeros(6), np.zeros(6), np.zeros(6), 0)


@dataclass(frozen=True)
class ContactFrames:
    """Per-substep contact geometry of the six units (world frame).

    `force_map` M (24, 21), derived once per substep, serves `GroundContact.evaluate` both ways (world frame):
    - velocities: M [v_hub,i (i = 0..5); r_w w] = [v_n, v_roll, v_lat of contact point i (i = 0..5); v_roll of
      hub i], as the contact point moves with v_hub + w x (r_w e_z) and (e_z x a)·(r_w w) = a·(w x r_w e_z);
    - forces: [N, F_roll, F_lat at contact point i; F_roll at hub i (along e_roll)] M = [force of unit i;
      e_z x (sum of the contact-point forces)].
    M = [[diag(axes_i), e_z x axes rows], [diag(e_roll,i), 0]]; `cos_list`, `wheel_list` are the per-unit
    values as floats/bools for the scalar narrow phase."""

    axes: np.ndarray  # (6, 3, 3) rows n (up), e_roll, e_lat
    cos_slope: np.ndarray  # (6,) 1 / sqrt(1 + s²): vertical penetration -> normal depth
    wheel: np.ndarray  # (6,) bool: wheel role
    force_map: np.ndarray = field(init=False, repr=False, compare=False)
    cos_list: list[float] = field(init=False, repr=False, compare=False)
    wheel_list: list[bool] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        fmap = np.zeros((24, 21))
        fmap.ravel()[_MAP_TARGET] = self.axes.ravel()[_MAP_SOURCE] * _MAP_SIGN
        object.__setattr__(self, "force_map", fmap)
        object.__setattr__(self, "cos_list", self.cos_slope.tolist())
        object.__setattr__(self, "wheel_list", self.wheel.tolist())


@dataclass(frozen=True)
class GroundContact:
    drives: DrivesDescription
    params: ContactParameters
    positions_m: np.ndarray  # (6, 3) FRD unit centres
    # constant maps, built once: body twist [v; w] -> [v + w x r_i (i = 0..5); r_w w] (21, 6), and
    # [FRD force of unit i at its hub (i = 0..5); FRD e_z x (total contact-point force)] -> body wrench (6, 21)
    _twist_map: np.ndarray = field(init=False, repr=False, compare=False)
    _wrench_map: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        r_w = self.drives.wheel_radius_m
        twist_map = np.zeros((21, 6))
        twist_map[:18, :3] = np.tile(np.eye(3), (6, 1))
        twist_map[:18, 3:] = np.concatenate([-skew(r) for r in self.positions_m])  # w x r = -S(r) w
        twist_map[18:, 3:] = r_w * np.eye(3)
        object.__setattr__(self, "_twist_map", twist_map)
        object.__setattr__(self, "_wrench_map", wrench_map(self.positions_m, r_w))

    def kernel_constants(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(params (11,), twist map (21, 6), wrench map (6, 21)) of `sitl._kernels.evaluate`, packed as that
        module describes."""
        d, k = self.drives, self.params
        params = np.array([k.stiffness_n_m, k.damping_n_s_m, d.longitudinal_friction, d.lateral_friction,
                           d.rolling_resistance, k.lateral_velocity_m_s, k.slip_velocity_m_s, k.foot_velocity_m_s,
                           d.wheel_max_torque_n_m / d.wheel_radius_m, d.wheel_radius_m, CLEARANCE_M])
        return params, self._twist_map, self._wrench_map

    def frames(self, rotation: np.ndarray, position_ned: np.ndarray, unit_axes_frd: np.ndarray,
               roles: np.ndarray, world: World) -> ContactFrames | None:
        """Contact frames under the units: e_roll = body x without its component along the unit axis (wheel:
        the rolling direction), projected onto the ground plane; e_lat = n x e_roll. None when every contact
        point is more than CLEARANCE_M above the ground (no contact within a substep)."""
        hubs = self.positions_m.dot(rotation.T) + position_ned
        x = hubs[:, 0]
        gap = world.ground_height_ned(x, hubs[:, 1]) - hubs[:, 2] - self.drives.wheel_radius_m
        if not min(gap.tolist()) <= CLEARANCE_M:
            return None
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation.tolist()
        axes, cos_slope, wheel = [], [], []
        for s, (a_x, a_y, a_z), role in zip(world.ground_slope(x).tolist(), unit_axes_frd.tolist(), roles.tolist()):
            inv = 1.0 / math.sqrt(1.0 + s * s)
            n_x, n_z = s * inv, -inv  # n = [s, 0, -1] / sqrt(1 + s²)
            if role == _WHEEL:  # body x without its component along the unit axis
                b_x, b_y, b_z = 1.0 - a_x * a_x, -a_x * a_y, -a_x * a_z
                f_x, f_y, f_z = r00 * b_x + r01 * b_y + r02 * b_z, r10 * b_x + r11 * b_y + r12 * b_z, \
                    r20 * b_x + r21 * b_y + r22 * b_z
            else:
                f_x, f_y, f_z = r00, r10, r20
            along = f_x * n_x + f_z * n_z
            f_x, f_z = f_x - along * n_x, f_z - along * n_z  # onto the ground plane
            norm = math.sqrt(f_x * f_x + f_y * f_y + f_z * f_z)
            if norm > 1e-6:
                f_x, f_y, f_z = f_x / norm, f_y / norm, f_z / norm
            else:  # nose down
                f_x, f_y, f_z = 1.0, 0.0, 0.0
            axes += (n_x, 0.0, n_z, f_x, f_y, f_z, -n_z * f_y, n_z * f_x - n_x * f_z, n_x * f_y)
            cos_slope.append(inv)
            wheel.append(role == _WHEEL)
        return ContactFrames(np.array(axes).reshape(6, 3, 3), np.array(cos_slope), np.array(wheel))

    def evaluate(self, frames: ContactFrames | None, rotation: np.ndarray, position_ned: np.ndarray,
                 twist_body: np.ndarray, wheel_speed: np.ndarray, world: World) -> ContactResult:
        """Contact wrench on the base for base pose (R, p) and base twist [v; w] (FRD).

        Broad phase: NO_CONTACT without frames or penetration. Narrow phase: the forces of the penetrating
        units only, in scalar code, between two matrix products (velocities in, wrench out)."""
        if frames is None:
            return NO_CONTACT
        d, k = self.drives, self.params
        r_w = d.wheel_radius_m
        hubs = self.positions_m.dot(rotation.T) + position_ned
        pen_z = (hubs[:, 2] + r_w - world.ground_height_ned(hubs[:, 0], hubs[:, 1])).tolist()
        if not max(pen_z) > 0.0:
            return NO_CONTACT
        fmap = frames.force_map
        # world [v_hub,i (i = 0..5); r_w w] -> [v_n, v_roll, v_lat at contact point i (i = 0..5); v_roll of hub i]
        # (the contact point moves with v_hub + w x (r_w e_z))
        local = fmap.dot(self._twist_map.dot(twist_body).reshape(7, 3).dot(rotation.T).ravel()).tolist()
        stiffness, damping = k.stiffness_n_m, k.damping_n_s_m
        mu_x, mu_l, f_r = d.longitudinal_friction, d.lateral_friction, d.rolling_resistance
        eps_lat, eps_slip, eps_foot = k.lateral_velocity_m_s, k.slip_velocity_m_s, k.foot_velocity_m_s
        traction = d.wheel_max_torque_n_m / r_w
        forces = [0.0] * 24  # contact frames: [N, roll, lat] at the contact points, then along e_roll at the hubs
        normal, torque, mask = [0.0] * 6, [0.0] * 6, 0
        for i, pen, cos, wheel, speed, v_n, v_r, v_l, v_roll in zip(
                range(6), pen_z, frames.cos_list, frames.wheel_list, wheel_speed.tolist(), local[0:18:3],
                local[1:18:3], local[2:18:3], local[18:]):
            if not pen > 0.0:
                continue
            n_force = stiffness * pen * cos - damping * v_n  # docs/drives.md (4.1)
            if not n_force > 0.0:
                continue
            j = 3 * i
            normal[i], forces[j] = n_force, n_force
            mask |= 1 << i
            if wheel:  # docs/drives.md (4.2)
                forces[j + 2] = -(mu_l * n_force * math.tanh(v_l / eps_lat))
                f_long = -min(mu_x * n_force, traction) * math.tanh((v_roll - speed * r_w) / eps_slip)
                forces[18 + i] = f_long - f_r * n_force * math.tanh(v_roll / eps_lat)
                torque[i] = r_w * f_long  # motor torque in the forward rolling sense
            else:  # foot, docs/drives.md (4.3)
                speed_t = math.sqrt(v_r * v_r + v_l * v_l)
                foot = mu_x * n_force * math.tanh(speed_t / eps_foot) / max(speed_t, 1e-12)
                forces[j + 1], forces[j + 2] = -foot * v_r, -foot * v_l
        # world force of each unit and e_z x (contact-point total) -> FRD -> wrench about the base origin (the
        # contact points sit r_w below the hubs, world +z)
        out = np.array(forces + normal + torque)  # one conversion: [forces (24); normal (6); torque (6)]
        wrench = self._wrench_map.dot(out[:24].dot(fmap).reshape(7, 3).dot(rotation).ravel())
        return ContactResult(wrench, out[24:30], out[30:], mask)

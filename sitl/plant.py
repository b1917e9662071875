"""The SITL plant: one control period = several physics substeps of the fixed recipe

    drives (servos, motors: held over a substep) -> [per integrator stage: media -> contact -> dynamics]
    -> integrate

Cost: each substep's drives (and contact frames) are one compiled call, each force evaluation one compiled call
(kinematics, media, contact, joint torques, generalized forces: `sitl._kernels`) plus pinocchio's aba, or rnea +
crba and a Cholesky solve with added mass; the numpy implementations in media/, drives/, contact.py and dynamics.py
are the reference the kernels are tested against (tests/unit/sitl/test_kernels.py); the media's also serve the
start pose and `kinetic_energy`.

Near the ground every substep is integrated (Heun at the physics rate); clear of it the drives still step
per substep but the body takes one RK4 step over the period (the "adaptive" scheme, docs/models.md §3,
sitl/integrator.py). No force formulas here: media/, drives/, contact.py and dynamics.py own them.
Deterministic: no wall clock, no global randomness (the only randomness is the PlantModel's seeded
perturbation).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.domains import Domain, DriveRole
from autopilot.vehicle.hydrodynamics import cross3
from autopilot.vehicle.rigid_body import EE_FRAME, neutral_configuration
from autopilot.vehicle.worlds import NO_GROUND_Z
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from sitl import _kernels
from sitl.contact import GroundContact
from sitl.drives import DriveUnits, JointMotors, UnitCoefficients
from sitl.drives.unit import THRUSTER_FRACTION, TRANSITION_TOLERANCE_RAD, WHEEL_TOLERANCE_RAD
from sitl.dynamics import RigidBodyDynamics
from sitl.integrator import METHODS
from sitl.media import AirMedium, Media, WaterMedium
from sitl.model import ActuatorCommand, PlantData, PlantModel
from sitl.power import PowerModel
from sitl.world import World

__all__ = ["ActuatorCommand", "PhysicsError", "Plant", "PlantData", "PlantModel"]

log = logging.getLogger(__name__)

class PhysicsError(RuntimeError):
    """The integration produced a non-finite state; the plant keeps the state from before the step."""


class Plant:
    """The vehicle in its world, advanced one control period per `step`."""

    def __init__(self, model: PlantModel, world: World, *, domain: Domain | str = Domain.DRIVE,
                 control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 physics_rate_hz: float = 500.0, integrator: str = "adaptive"):
        substeps = physics_rate_hz * control_period_s
        if control_period_s <= 0 or substeps < 1 - 1e-9 or abs(substeps - round(substeps)) > 1e-6:
            raise ValueError(f"physics rate {physics_rate_hz} Hz must be an integer multiple of the control rate "
                             f"{1.0 / control_period_s:g} Hz")
        if integrator not in METHODS:
            raise ValueError(f"unknown integrator {integrator!r}; known: {', '.join(METHODS)}")
        self.model, self.world = model, world
        self.control_period_s = control_period_s
        self.substeps = int(round(substeps))
        self.dt_s = control_period_s / self.substeps
        self._integrate, self._coarse = METHODS[integrator]
        desc, sw = model.description, model.switches
        env = desc.environment
        self.dynamics = RigidBodyDynamics(model.pin_model)
        self.units = DriveUnits.from_description(desc.drives, model.units)
        q_min, q_max = desc.arm.limits()
        friction = np.array([lk.viscous_friction_n_m_s for lk in desc.arm.links])
        stops = model.contact
        self.joints = JointMotors(desc.arm.torque_limits(), friction, q_min, q_max, stops.limit_stiffness_n_m_rad,
                                  stops.limit_damping_n_m_s_rad, sw.damping, sw.joint_limits)
        self.media = Media(WaterMedium(model.hydro, env.water_density_kg_m3, env.gravity_m_s2, sw.buoyancy,
                                       sw.damping, sw.added_mass), AirMedium(model.hydro, sw.damping))
        self.contact = GroundContact(desc.drives, model.contact, self.units.positions_m)
        self.power = PowerModel.build(desc.drives, env, self.units.coefficients)  # docs/power.md
        self.data = PlantData()
        self._unit_extent_m = 2.0 * desc.drives.wheel_radius_m  # vertical extent of a unit for its submersion
        mid = (np.arange(self.substeps) + 0.5) / self.substeps - 0.5  # substep midpoints from mid-period (periods)
        spread = float(mid @ mid)
        self._slope_weights = mid / spread if spread > 0.0 else mid  # least-squares slope over the period
        self._unit_wrench = np.zeros(6)
        self._joint_applied = np.zeros(6)
        self._capture = False
        self._axes = np.zeros((6, 3))
        self._near = False  # a unit within contact reach of the ground at the last substep: contact frames set
        self._captured: tuple[np.ndarray, np.ndarray, np.ndarray, int] | None = None
        self._init_kernel()
        self.reset(domain)

    def _init_kernel(self) -> None:
        """Constants and buffers of the compiled force evaluation and drive substep (`sitl._kernels`, which
        describes their packing)."""
        if [int(r) for r in DriveRole] != [_kernels.TRANSITION, _kernels.ROTOR, _kernels.WHEEL, _kernels.THRUSTER]:
            raise AssertionError("sitl._kernels role values out of date with DriveRole")
        if tuple(f.name for f in dataclasses.fields(UnitCoefficients)) != _kernels.UNIT_PARAMS:
            raise AssertionError("sitl._kernels.UNIT_PARAMS out of date with UnitCoefficients")
        sw, nb, nv = self.model.switches, len(self.model.hydro.volume_m3), self.model.pin_model.nv
        joints, units = self.joints, self.units
        switches = np.array([sw.buoyancy, sw.damping, sw.added_mass, sw.contact, joints.limits_on,
                             joints.friction_on], dtype=np.int64)
        self._contact_params, twist_map, wrench_map = self.contact.kernel_constants()
        self._frames = (np.zeros((24, 21)), np.zeros(6), np.zeros(6, dtype=bool))  # ContactFrames' arrays
        # rotations, positions, twists, Jacobians, bias accelerations, submerged fractions, body wrenches,
        # contact [wrench; normal forces; wheel torques], τ_total, joint-space added mass
        self._buffers = (np.empty((nb, 3, 3)), np.empty((nb, 3)), np.empty((nb, 6)), np.empty((nb, 6, nv)),
                         np.empty((nb, 6)), np.empty(nb), np.empty((nb, 6)), np.empty(18), np.empty(nv),
                         np.empty((nv, nv)))
        xs, zs, _ = self.world.ground_profile
        stops = np.stack([joints.viscous_friction_n_m_s, joints.q_min_rad, joints.q_max_rad]).astype(float)
        gains = np.array([joints.limit_stiffness_n_m_rad, joints.limit_damping_n_m_s_rad])
        self._evaluate_tail = (*self.dynamics.chain_placements(), *self.media.water.kernel_constants(), switches,
                               units.positions_m, self._contact_params, *self._frames, twist_map, wrench_map, xs, zs,
                               stops, gains, *self._buffers)
        drives = self.model.description.drives
        azimuth = units.bevel_azimuth_rad
        self._drive_constants = (units.positions_m, units.spin, np.stack([np.cos(azimuth), np.sin(azimuth)]),
                                 np.array([float(getattr(drives, name)) for name in _kernels.DRIVE_PARAMS]),
                                 units.coefficients.packed(),
                                 np.array([TRANSITION_TOLERANCE_RAD, WHEEL_TOLERANCE_RAD, THRUSTER_FRACTION]),
                                 self._unit_extent_m)
        self._drive_wrench = np.zeros(6)

    # ----------------------------------------------------------------------------------------- lifecycle
    def reset(self, domain: Domain | str) -> None:
        """Start pose of `domain` (a `Domain` or its flag name): drive/fly at rest on the land plateau, swim
        floating in the basin. Raises ValueError for an unknown domain."""
        domain = Domain.parse(domain)
        desc = self.model.description
        beta = wrap_angle(desc.drives.bevel_for_domain(domain))
        d = PlantData(beta=beta, beta_cmd=beta.copy())
        q_arm = np.array(desc.arm.stow_rad)
        if domain == Domain.SWIM:
            x, y = self.world.water_start_xy
            q = neutral_configuration(self.model.pin_model, np.array([x, y, self._floating_z(x, y, q_arm)]), q_arm)
        else:
            x, y = self.world.land_start_xy
            q = neutral_configuration(self.model.pin_model, np.array([x, y, self._resting_z(x, y)]), q_arm)
        d.q, d.v = q, np.zeros(self.model.pin_model.nv)
        rot = pin.Quaternion(q[3:7]).matrix()
        d.role = self.units.roles(beta, beta, self.media.water.point_submersion(
            q[:3] + self.units.positions_m @ rot.T, self._unit_extent_m, self.world))
        self.data = d
        self._axes = self.units.axes_frd(beta)
        self._unit_wrench = np.zeros(6)
        self._joint_applied = np.zeros(6)
        self._near = self._contact_frames(q, rot, self._axes, d.role)
        self._capture = True  # the start state's loads for the outputs (and the kernels compiled or loaded here)
        self._acceleration(q, d.v)
        self._record(*self._captured, beta_before_rad=beta)

    def _resting_z(self, x: float, y: float) -> float:
        """Base z with the contact points pressed in by their static share m g / (6 k)."""
        ground = float(self.world.ground_height_ned(x, y))
        if ground >= NO_GROUND_Z:
            return 0.0
        desc = self.model.description
        sag = desc.total_mass_kg * desc.environment.gravity_m_s2 / (6.0 * self.model.contact.stiffness_n_m)
        return ground - desc.drives.wheel_radius_m - desc.drives.unit_z_m + sag

    def _floating_z(self, x: float, y: float, q_arm: np.ndarray) -> float:
        """Base z where buoyancy balances weight (bisection); a heavy vehicle starts just fully submerged."""
        desc = self.model.description
        weight = desc.total_mass_kg / desc.environment.water_density_kg_m3  # as displaced volume (m³)
        v0 = np.zeros(self.model.pin_model.nv)

        def submerged(z: float) -> np.ndarray:
            q = neutral_configuration(self.model.pin_model, np.array([x, y, z]), q_arm)
            return self.media.water.submersion(self.dynamics.kinematics(q, v0), self.world)[0]

        def bisect(lo: float, hi: float, below: Callable[[float], bool]) -> float:
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if below(mid) else (lo, mid)
            return hi

        surface = self.world.water_surface_z
        full = bisect(surface - 1.0, surface + 1.0, lambda z: submerged(z).min() < 1.0)
        return bisect(surface - 1.0, full, lambda z: float(np.dot(self.model.hydro.volume_m3, submerged(z))) < weight)

    # ----------------------------------------------------------------------------------------- stepping
    def step(self, cmd: ActuatorCommand) -> None:
        """Integrate exactly one control period with `cmd` held."""
        d = self._apply_command(cmd)
        start = (d.q, d.v, d.beta, d.motor_speed, d.t_s)
        # the drive state and outputs of this step: fresh arrays, updated in place by the drive kernel
        d.beta, d.motor_speed = d.beta.copy(), d.motor_speed.copy()
        d.role, d.unit_submerged_fraction, d.thrust = np.empty(6, dtype=np.int64), np.empty(6), np.empty(6)
        rot = self._coarse_start(d.q) if self._coarse is not None and not self._near else None
        if rot is not None:
            v_dot = self._coarse_period(d)
        else:
            v_dot = self._fine_period(d)
        if not (np.isfinite(d.q).all() and np.isfinite(d.v).all()):
            d.q, d.v, d.beta, d.motor_speed, d.t_s = start
            log.error("physics diverged at t = %.3f s: state restored to the start of the step", d.t_s)
            raise PhysicsError(f"non-finite state after the step at t = {d.t_s:.3f} s")
        d.v_dot = v_dot
        d.step_count += 1
        self._record(*self._captured, beta_before_rad=start[2])

    def _fine_period(self, d: PlantData) -> np.ndarray:
        """`substeps` steps of the fine method, drives and contact frames updated at each; returns the mean
        acceleration over the last physics step."""
        v_before = d.v
        self._unit_wrench = self._drive_wrench
        for _ in range(self.substeps):
            q, v = d.q, d.v
            self._near = self._drive_substep(d, 0.0, True)
            v_before = v
            self._capture = True  # keep the loads of this substep's first stage (its start state)
            d.q, d.v, _ = self._integrate(self.model.pin_model, q, v, self.dt_s, self._acceleration)
            d.t_s += self.dt_s
        return (d.v - v_before) / self.dt_s

    def _coarse_period(self, d: PlantData) -> np.ndarray:
        """Clear of the ground: the drives advance through the same `substeps` steps as in `_fine_period`
        (servo, role and motor-speed sequence), their inputs (unit submersion, base twist, wind in the body)
        predicted to first order from the period start and the last mean acceleration, and the body is
        integrated by one step of the coarse method over the control period under the least-squares line
        through their wrenches (the same impulse; RK4 integrates a linear input exactly). Returns as
        `_fine_period` (the mean acceleration over the last physics-step length of the period, from the
        coarse step's stages)."""
        q, v = d.q, d.v
        wrenches = np.empty((self.substeps, 6))
        for k in range(self.substeps):
            self._drive_substep(d, k * self.dt_s, False)
            wrenches[k] = self._drive_wrench
            d.t_s += self.dt_s
        mean, half_rise = wrenches.sum(axis=0) / self.substeps, 0.5 * (self._slope_weights @ wrenches)
        stages = iter((mean - half_rise, mean, mean, mean + half_rise))  # the RK4 stages at 0, ½, ½, 1

        def acceleration(q: np.ndarray, v: np.ndarray) -> np.ndarray:
            self._unit_wrench = next(stages)
            return self._acceleration(q, v)

        self._capture = True  # keep the loads of the first stage (the period start)
        d.q, d.v, v_dot = self._coarse(self.model.pin_model, q, v, self.control_period_s, acceleration,
                                       1.0 / self.substeps)
        return v_dot

    def _coarse_start(self, q: np.ndarray) -> np.ndarray | None:
        """The base rotation at q when the period may take the coarse step (no unit within contact reach of
        the ground, or contact switched off); None otherwise."""
        rot = pin.Quaternion(q[3:7]).matrix()
        if self.model.switches.contact and self._contact_frames(q, rot, None, self.data.role):
            return None
        return rot

    def _contact_frames(self, q: np.ndarray, rot: np.ndarray, axes: np.ndarray | None, roles: np.ndarray) -> bool:
        """Whether a unit is within contact reach of the ground at q; then the contact frames for the unit axes
        `axes` (6, 3) and roles are in `_frames` (`sitl.contact.GroundContact.frames`; axes None: only the test)."""
        return _kernels.contact_frames(rot, q[:3], axes, roles, self.units.positions_m, self._contact_params,
                                       *self.world.ground_profile, *self._frames)

    def _drive_substep(self, d: PlantData, t_s: float, want_frames: bool) -> bool:
        """Advance servos and motors by one physics step (dt_s) at t_s after the period start (inputs predicted
        from it, `sitl._kernels.drive_substep`): the drive fields of `d` (submersion, bevels, roles, speeds,
        thrust), the unit axes and `_drive_wrench` in place; with `want_frames` also the contact
        frames at d.q, returning whether a unit is within contact reach (False otherwise)."""
        world = self.world
        return _kernels.drive_substep(d.q, d.v, d.v_dot, t_s, self.dt_s, world.wind_velocity_ned, d.beta, d.beta_cmd,
                                      d.motor_cmd, d.motor_speed, d.role, d.unit_submerged_fraction, d.thrust,
                                      self._drive_wrench, self._axes, *self._drive_constants,
                                      float(world.water_surface_z), want_frames, self._contact_params,
                                      *world.ground_profile, *self._frames)

    def _apply_command(self, cmd: ActuatorCommand) -> PlantData:
        """Hold `cmd` for the step: non-finite values keep the previous ones (logged), motors clipped to [-1, 1],
        bevels wrapped, joint torques clamped to the motors' limits (on Python floats: 18 values, no numpy
        per-call cost)."""
        d = self.data
        try:
            commands = np.array((cmd.motor, cmd.bevel_rad, cmd.joint_torque), dtype=float).reshape(3, 6)
        except ValueError:  # fields of different shapes: each must still hold 6 values
            commands = np.array([np.array(x, dtype=float).reshape(6) for x in (cmd.motor, cmd.bevel_rad,
                                                                               cmd.joint_torque)])
        motor, bevel, torque = commands.tolist()
        if not all(map(math.isfinite, motor + bevel + torque)):
            for name, value, keep in (("motor", commands[0], d.motor_cmd), ("bevel", commands[1], d.beta_cmd),
                                      ("joint torque", commands[2], self._joint_applied)):
                bad = ~np.isfinite(value)
                if np.any(bad):
                    log.warning("non-finite %s command %s: keeping the previous values there", name, value)
                    value[bad] = keep[bad]
            motor, bevel, torque = commands.tolist()
        d.motor_cmd = np.array([min(max(x, -1.0), 1.0) for x in motor])  # np.clip's values
        d.beta_cmd = np.array([wrap_angle(x) for x in bevel])
        self._joint_applied = self.joints.clamp(torque)
        d.joint_effort = self._joint_applied.copy()
        return d

    def _acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The per-stage recipe: kinematics -> media -> contact -> dynamics, all but the rigid-body solve in one
        compiled call (the same loads as `_loads`, `JointMotors.joint_torques` and
        `RigidBodyDynamics.acceleration`)."""
        world, buffers = self.world, self._buffers
        flags = _kernels.evaluate(q, v, self._unit_wrench, self._near, self.data.motor_speed, self._joint_applied,
                                  float(world.water_surface_z), world.current_velocity_ned, world.wind_velocity_ned,
                                  *self._evaluate_tail)
        contact = buffers[7]
        if self._capture:
            self._captured = (buffers[5].copy(), contact[6:12].copy(), contact[12:].copy(), (flags >> 2) & 63)
            self._capture = False
        return self.dynamics.acceleration(q, v, buffers[8], buffers[9] if flags & 256 else None)

    def _record(self, submerged: np.ndarray, normal_force_n: np.ndarray, wheel_torque_n_m: np.ndarray,
                contact_mask: int, beta_before_rad: np.ndarray) -> None:
        """Fill the derived outputs of PlantData: body submerged fractions (7,), contact normal forces (6,) and
        wheel torques (6,), contact bits, from the start of the last integration step (at most one step old, no
        extra evaluation: a physics substep near the ground, the control period clear of it); accel_body is the
        mean acceleration of the base origin over that step; motor_power_w the actuators' electrical power
        (`sitl.power.PowerModel`, docs/power.md (1.9)) at the step's end, the servos moving if their angle changed
        from `beta_before_rad` (rad)."""
        d = self.data
        v = d.v
        d.body_submerged_fraction = submerged
        d.submerged_fraction = float(submerged[0])
        d.normal_force = normal_force_n
        d.contact_mask = int(contact_mask)
        d.wheel_torque = wheel_torque_n_m
        d.accel_body = d.v_dot[:3] + cross3(v[3:6], v[:3])
        d.motor_power_w = self.power.electrical_w(d.role.tolist(), d.motor_speed.tolist(),
                                                  d.unit_submerged_fraction.tolist(), wheel_torque_n_m.tolist(),
                                                  d.joint_effort.tolist(), v[6:].tolist(), beta_before_rad.tolist(),
                                                  d.beta.tolist())

    # ----------------------------------------------------------------------------------------- helpers
    def position_ned(self) -> np.ndarray:
        return self.data.q[:3].copy()

    def quaternion_wxyz(self) -> np.ndarray:
        x, y, z, w = self.data.q[3:7]
        return np.array([w, x, y, z])

    def rotation(self) -> np.ndarray:
        """Body (FRD) to world (NED) rotation matrix."""
        return pin.Quaternion(self.data.q[3:7]).matrix()

    def velocity_ned(self) -> np.ndarray:
        return self.rotation() @ self.data.v[:3]

    def ee_pose(self) -> pin.SE3:
        """World (NED) placement of the end-effector frame."""
        return self.dynamics.frame_placement(self.data.q, EE_FRAME)

    def kinetic_energy(self) -> float:
        """½ ζᵀ M_tot ζ (J) with the current added mass."""
        d = self.data
        kin = self.dynamics.kinematics(d.q, d.v)
        fluid = self.media.loads(kin, self.world)
        return 0.5 * float(d.v @ self.dynamics.mass_matrix(d.q, kin, fluid.added_mass) @ d.v)

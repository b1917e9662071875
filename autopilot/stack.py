"""The control stack of one step: reference + estimate -> controller -> allocation -> actuator channels.

Per domain (docs/interfaces.md §3): DRIVE runs the land law (x, y, psi; docs/control.md §5; skid-steer wheel speeds);
FLY runs the vehicle controller with the arm locked (air nominal model, rotors, unidirectional);
SWIM runs the full vehicle + arm controller (water nominal model, bidirectional thrusters).
The effectiveness is always computed from the *measured* bevel angles (PX4 split: effectiveness ->
allocator; the controller only asks for a wrench). During a domain transition the units give no thrust.
Failed units (`failed`, set by the autopilot from the failure detectors, docs/faults.md §3) get zero thrust bounds,
so the allocator shares their load among the others. In FLY five rotors cannot hold the hover at the FLY bevels
(docs/faults.md §5): the healthy rotors then creep upright (`DEGRADED_FLY_BEVEL_RAD`) and the allocator puts roll
and pitch before lift (`DEGRADED_FLY_AXIS_GROUP`, as PX4 keeps attitude authority before thrust when saturated).
In SWIM five thrusters at the SWIM bevels lose roll; with one thruster failed the healthy bevels creep to that
unit's `DEGRADED_SWIM_BEVEL_DEG`, where the wrench direction lost is yaw (given up) instead of roll.
Bevel mode (`CA_BEVEL_OPT`, docs/allocation.md §6): FIXED passes the commander's per-domain bevels through (the
reference); ENERGY lets `BevelOptimizer` choose the FLY/SWIM bevels for least shaft power with a margin of authority,
crept towards (never during a domain transition, never with a failed unit: then the degraded rules above, or a creep
back to the commanded set).
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

from autopilot.allocation.allocator import AllocationWeights
from autopilot.allocation.bevels import BevelOptimizer
from autopilot.allocation.effectiveness import (
    ThrustLimits,
    compute_effectiveness,
    motor_command_from_thrust,
    role_moment_constant,
    thrust_limits,
)
from autopilot.allocation.qp import QpAllocator
from autopilot.control.base import Controller, ControlOutput, Reference
from autopilot.control.gains import CONTROLLER_KINDS, SMC_MODE_OF_MEDIUM, ControllerGains
from autopilot.control.land_pid import LandPidController, LandPidParams
from autopilot.control.land_pid_fair import FairLandPidController, FairLandPidParams
from autopilot.control.land_smc import LandSmcController, LandSmcParams
from autopilot.control.pid import PidController, PidParams
from autopilot.control.smc import SmcController
from autopilot.dynamics.nominal import build_nominal_model
from autopilot.estimation.base import VehicleEstimate
from autopilot.modes.navigation import Domain
from autopilot.modes.transition import TransitionSettings
from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.geometry import unit_axes_frd

log = logging.getLogger(__name__)

CONTROLLERS = CONTROLLER_KINDS
EFFECTIVENESS_CACHE_SIZE = 64  # B(beta) kept for the last measured bevel sets (the encoders are quantised)
DEGRADED_FLY_BEVEL_RAD = 0.0  # FLY with a failed rotor: axes vertical, hover at 62 % of the rotors' top thrust
BEVEL_CREEP_RAD = TransitionSettings().tolerance_rad  # per-step lead of a bevel turned under thrust (stays a rotor)
DEGRADED_FLY_AXIS_GROUP = (1, 1, 1, 0, 0, 1)  # FLY with a failed rotor: roll and pitch first, then the forces, yaw
# SWIM with thruster i+1 off (row i; its own bevel stays at SWIM's): the other five bevels (deg) make Fx, Fy, Fz, Mx,
# My fully actuated and leave yaw as the one wrench direction lost (docs/faults.md §5: smallest singular value of
# those five rows of B 0.34-0.35, against 0.03-0.07 at the SWIM bevels, where the lost direction is mostly roll)
DEGRADED_SWIM_BEVEL_DEG = (
    (90.0, 2.2, -74.0, 4.2, -180.0, 4.5),
    (-3.3, 90.0, -3.5, 73.3, -1.7, -83.1),
    (84.9, -0.6, -90.0, -2.2, 179.9, 0.3),
    (-0.2, 179.8, 2.1, -90.0, 0.5, -84.4),
    (83.2, 1.7, -73.6, 3.5, 90.0, 3.4),
    (-4.4, 180.0, -4.1, 73.8, -2.2, 90.0),
)


class BevelMode(IntEnum):
    """`CA_BEVEL_OPT`: how the FLY/SWIM bevels are chosen."""

    FIXED = 0  # the domain's fixed set (avvms.toml), the reference
    ENERGY = 1  # `BevelOptimizer`: least shaft power with the authority margins


def max_collective_n(desc: VehicleDescription, domain: Domain) -> float:
    """Largest body-up force (N) of all units at full thrust with the domain's bevels (FLY or SWIM).

    It is the force of a normalised collective thrust of 1 (OFFBOARD SET_ATTITUDE_TARGET).
    """
    drives = desc.drives
    axes = unit_axes_frd(drives, np.asarray(drives.bevel_for_domain(domain), float))
    limits = thrust_limits(drives, "rotor" if domain == Domain.FLY else "thruster")
    return float(np.sum(limits.max_n * np.maximum(-axes[:, 2], 0.0)))


@dataclass
class StackOutput:
    """Actuator channels of one step plus what the GCS and logs report about it."""

    motor: np.ndarray  # (6,) normalised motor channels in [-1, 1]
    bevel_rad: np.ndarray  # (6,) bevel commands, wrapped to [-pi, pi)
    joint_torque: np.ndarray  # (6,) N m
    wrench_body: np.ndarray = field(default_factory=lambda: np.zeros(6))  # commanded [F; M] FRD
    thrust_n: np.ndarray = field(default_factory=lambda: np.zeros(6))
    unallocated: np.ndarray = field(default_factory=lambda: np.zeros(6))
    saturated: bool = False


class ControlStack:
    """Owns one controller per domain and the allocator; `step` is the hot path. `rebuild(gains)` swaps the
    controllers (new gains or SMC/PID) reusing the nominal models; the autopilot does it only while disarmed."""

    def __init__(self, desc: VehicleDescription, *, controller: str = "smc", dt_s: float,
                 pid: PidParams | None = None, gains: ControllerGains | None = None):
        if gains is None:
            gains = ControllerGains.defaults(controller, dt_s)
            if pid is not None:
                gains = replace(gains, pid=pid)
        self.desc = desc
        self.dt_s = dt_s
        self.failed = np.zeros(6, dtype=bool)
        self._q0 = np.r_[np.zeros(3), 0.0, 0.0, 0.0, 1.0, np.array(desc.arm.stow_rad)]
        self._nominal = {m: build_nominal_model(desc, m) for m in ("air", "water", "land")}
        self.allocator = QpAllocator()
        self.degraded_fly_allocator = QpAllocator(weights=AllocationWeights(axis_group=DEGRADED_FLY_AXIS_GROUP))
        self._saturated = False
        self._effectiveness: OrderedDict[tuple[str, bytes], np.ndarray] = OrderedDict()
        self._limits: dict[tuple[str, bytes], ThrustLimits] = {}
        self._wrapped_bevel: tuple[np.ndarray | None, np.ndarray] = (None, np.zeros(6))  # (command, wrapped)
        self.bevel_mode = BevelMode.FIXED
        self.bevel_optimizers = {role: BevelOptimizer(desc.drives, role, dt_s) for role in ("rotor", "thruster")}
        self._optimizing: str | None = None  # the role whose optimiser ran at the last step (else None)
        self.rebuild(gains)

    def rebuild(self, gains: ControllerGains) -> None:
        """(Re)build every domain's controller from `gains` (raises ValueError on gains the laws refuse)."""
        if gains.kind not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {gains.kind!r}")
        q0, nm, dt_s = self._q0, self._nominal, self.dt_s
        land: Controller
        if gains.kind == "smc":
            land = LandSmcController(nm["land"], self.desc.drives, q0, LandSmcParams(dt_s=dt_s))
        elif gains.kind == "pid":  # the fair PID, matched to the land SMC (docs/control.md (5.5)-(5.7))
            land = FairLandPidController(nm["land"], self.desc.drives, q0,
                                         FairLandPidParams(LandSmcParams(dt_s=dt_s), gains.pid_fair_integral_ratio))
        else:  # "pid-plain": the paper's planar PID (5.4)
            land = LandPidController(nm["land"], self.desc.drives, q0, LandPidParams(dt_s=dt_s))
        controllers: dict[Domain, Controller] = {Domain.DRIVE: land}
        if gains.kind == "smc":
            controllers[Domain.FLY] = SmcController(nm["air"], q0, gains.smc_air, mode=SMC_MODE_OF_MEDIUM["air"])
            controllers[Domain.SWIM] = SmcController(nm["water"], q0, gains.smc_water, mode=SMC_MODE_OF_MEDIUM["water"])
        else:
            controllers[Domain.FLY] = PidController(nm["air"], q0, gains.pid_for("air"))
            controllers[Domain.SWIM] = PidController(nm["water"], q0, gains.pid_for("water"))
        self.controllers, self.gains, self.kind = controllers, gains, gains.kind
        self._saturated = False

    def reset(self) -> None:
        for c in self.controllers.values():
            c.reset()
        self._saturated = False
        self._optimizing = None

    def configure_bevels(self, mode: BevelMode, margin_force_n: float, margin_moment_nm: float) -> None:
        """The bevel mode and the optimiser's authority margins (N, N m); raises ValueError on a negative margin.
        Safe at any time for the margins (the next outer step's constraints; the bevels still creep at the servo
        rate); the autopilot changes the mode only while disarmed (a switch to FIXED would jump the bevels)."""
        for optimizer in self.bevel_optimizers.values():
            optimizer.configure(replace(optimizer.settings, margin_force_n=margin_force_n,
                                        margin_moment_nm=margin_moment_nm))
        if BevelMode(mode) != self.bevel_mode:
            self.bevel_mode = BevelMode(mode)
            self._optimizing = None  # a new episode when ENERGY starts again

    def step(self, domain: Domain, estimate: VehicleEstimate, reference: Reference,
             bevel_command_rad: np.ndarray, *, in_transition: bool = False) -> StackOutput:
        """One control step in `domain` (a held transition passes `in_transition`; motors off: see `idle`)."""
        ctrl = self.controllers[domain].compute(reference, estimate.state, saturated=self._saturated)
        bevel = self.wrapped_bevel(bevel_command_rad)
        degraded_fly = domain == Domain.FLY and bool(self.failed.any())
        degraded_swim = domain == Domain.SWIM and int(self.failed.sum()) == 1
        if degraded_fly:
            bevel = self._creep_bevels(estimate.bevel_rad, np.full(6, DEGRADED_FLY_BEVEL_RAD))
        elif degraded_swim:
            target = np.radians(DEGRADED_SWIM_BEVEL_DEG[int(np.flatnonzero(self.failed)[0])])
            bevel = self._creep_bevels(estimate.bevel_rad, target)
        if domain == Domain.DRIVE:
            self._optimizing = None
            return self._wheels(ctrl, bevel)
        if reference.force_body_n is not None:  # offboard collective thrust: the force is commanded, not controlled
            ctrl = ControlOutput(np.concatenate((reference.force_body_n, ctrl.wrench_body[3:])), ctrl.joint_torque)
        role = "rotor" if domain == Domain.FLY else "thruster"
        drives = self.desc.drives
        b = self.effectiveness(role, estimate.bevel_rad)
        limits = self.thrust_limits(role)
        if self.bevel_mode == BevelMode.ENERGY and not (degraded_fly or degraded_swim):
            bevel = self._energy_bevels(role, estimate.bevel_rad, ctrl.wrench_body, limits, bevel, in_transition)
        allocator = self.degraded_fly_allocator if degraded_fly else self.allocator
        result = allocator.allocate(b, limits.min_n, limits.max_n, ctrl.wrench_body)
        self._saturated = result.saturated
        motor = motor_command_from_thrust(drives, role, result.thrust_n)
        return StackOutput(motor, bevel, ctrl.joint_torque, ctrl.wrench_body, result.thrust_n,
                           result.unallocated, result.saturated)

    def _energy_bevels(self, role: str, measured_rad: np.ndarray, wrench: np.ndarray, limits: ThrustLimits,
                       command_rad: np.ndarray, in_transition: bool) -> np.ndarray:
        """ENERGY bevel commands (rad): the optimiser's target crept towards; during a transition, or with unreadable
        (non-finite) encoders, the command as given (as FIXED); with failed units (more than the degraded rules
        handle) a creep back to the commanded set."""
        readable = bool(np.isfinite(measured_rad).all())
        if in_transition or not readable or self.failed.any():
            self._optimizing = None
            return command_rad if in_transition or not readable else self._creep_bevels(measured_rad, command_rad)
        optimizer = self.bevel_optimizers[role]
        if self._optimizing != role:  # a new episode of this role: no stale filter, target or countdown
            optimizer.reset()
            self._optimizing = role
        return self._creep_bevels(measured_rad, optimizer.update(measured_rad, wrench, limits.min_n, limits.max_n))

    def _creep_bevels(self, measured_rad: np.ndarray, target_rad: np.ndarray) -> np.ndarray:
        """Bevel commands (rad) that creep: the healthy units towards `target_rad` (6,), each command within
        BEVEL_CREEP_RAD of the measured angle, so that no unit counts as turning (a turning unit gives no thrust,
        docs/drives.md §2); failed units hold where they are (docs/faults.md §3). Used by the degraded rules and by
        the ENERGY bevels."""
        measured = np.asarray(measured_rad, dtype=float)
        step = np.clip(wrap_angle(target_rad - measured), -BEVEL_CREEP_RAD, BEVEL_CREEP_RAD)
        return wrap_angle(np.where(self.failed, measured, measured + step))

    def wrapped_bevel(self, bevel_command_rad: np.ndarray) -> np.ndarray:
        """`wrap_angle` of a bevel command (rad); a read-only command array (the commander's per-domain targets) is
        taken as constant: wrapped once while it is passed again, the result read-only too."""
        command, wrapped = self._wrapped_bevel
        if bevel_command_rad is command:
            return wrapped
        wrapped = wrap_angle(bevel_command_rad)
        if isinstance(bevel_command_rad, np.ndarray) and not bevel_command_rad.flags.writeable:
            wrapped.flags.writeable = False
            self._wrapped_bevel = (bevel_command_rad, wrapped)
        return wrapped

    def effectiveness(self, role: str, bevel_rad: np.ndarray) -> np.ndarray:
        """B (6, 6, read-only) of `role` at the measured bevels (rad), as `compute_effectiveness` gives it; kept for
        the last EFFECTIVENESS_CACHE_SIZE bevel sets (quantised encoders repeat them)."""
        cache = self._effectiveness
        key = (role, np.asarray(bevel_rad, dtype=float).tobytes())
        b = cache.get(key)
        if b is None:
            drives = self.desc.drives
            b = compute_effectiveness(drives, bevel_rad, role_moment_constant(drives, role))
            b.flags.writeable = False
            cache[key] = b
            if len(cache) > EFFECTIVENESS_CACHE_SIZE:
                cache.popitem(last=False)
        else:
            cache.move_to_end(key)
        return b

    def thrust_limits(self, role: str) -> ThrustLimits:
        """`thrust_limits` of `role` with the failed units (read-only arrays), kept per role and failure set."""
        key = (role, self.failed.tobytes())
        limits = self._limits.get(key)
        if limits is None:
            limits = thrust_limits(self.desc.drives, role, self.failed)
            limits.min_n.flags.writeable = limits.max_n.flags.writeable = False
            self._limits[key] = limits
        return limits

    def _wheels(self, ctrl: ControlOutput, bevel: np.ndarray) -> StackOutput:
        drives = self.desc.drives
        speed = np.zeros(6) if ctrl.wheel_speed_rad_s is None else ctrl.wheel_speed_rad_s
        motor = np.clip(speed / drives.wheel_max_speed_rad_s, -1.0, 1.0)
        motor[self.failed] = 0.0
        return StackOutput(motor, bevel, ctrl.joint_torque, ctrl.wrench_body)

    def idle(self, domain: Domain, estimate: VehicleEstimate, reference: Reference,
             bevel_command_rad: np.ndarray) -> StackOutput:
        """Motors off (disarmed or turning bevels); the arm still holds its reference with the domain's law."""
        ctrl = self.controllers[domain].compute(reference, estimate.state)
        self._saturated = False
        return StackOutput(np.zeros(6), wrap_angle(bevel_command_rad), ctrl.joint_torque)

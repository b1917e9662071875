"""The autopilot's nominal ("expected", hatted) model: pinocchio rigid body + arm plus the medium's hydrodynamics.

docs/models.md (3.1), (3.2) and docs/control.md (2.5). Configuration q (13) = [p_ned, quat x,y,z,w, q_arm], velocity v
(12) = [v_body, w_body, qdot] in the LOCAL frames of pinocchio. The per-body constants and formulas (added mass in the
LOCAL joint frame, damping diagonal in each body's hydro frame, buoyancy) are those of
`autopilot.vehicle.hydrodynamics`; water assumes full submersion. Air: quadratic air drag of every body only. Land:
rigid body and joint friction only (the ground is the land controller's business).

`NominalModel` holds constants only; `NominalData` is the scratch one user writes each step. The per-step work after
pinocchio's algorithms (placements, LOCAL Jacobians, the medium's forces, the rigid-body law) runs in the compiled
kernels of `autopilot.dynamics._kernels`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from autopilot.dynamics._kernels import body_kinematics, medium_forces, rigid_law
from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.hydrodynamics import HydroBodies, build_hydro_bodies, joint_space_mass
from autopilot.vehicle.rigid_body import build_model, chain_joint_placements

Medium = Literal["air", "water", "land"]
MEDIA: tuple[str, ...] = ("air", "water", "land")


@dataclass(frozen=True)
class NominalModel:
    """Constants of the nominal model for one medium (never modified after construction).

    `bodies` holds the per-body constants of `autopilot.vehicle.hydrodynamics` (None on land); in air
    only their quadratic air drag is used (no added mass, no buoyancy).
    """

    pin_model: pin.Model
    medium: str
    bodies: HydroBodies | None
    joint_friction: np.ndarray  # (6,) viscous joint friction F_v (N m s)
    buoyancy_n: np.ndarray  # (7,) ρ g V per body, fully submerged (0 outside water)
    linear_damping: np.ndarray  # (7, 6) hydro frame, for the medium
    quadratic_damping: np.ndarray  # (7, 6) hydro frame, for the medium
    placement_rotations: np.ndarray  # (6, 3, 3) arm joint placements in their parent joint's frame (pinocchio)
    placement_positions: np.ndarray  # (6, 3) m, the same placements' origins

    @property
    def has_added_mass(self) -> bool:
        return self.medium == "water"

    def create_data(self) -> NominalData:
        nb = len(self.placement_rotations) + 1
        nv = self.pin_model.nv
        return NominalData(self.pin_model.createData(), np.zeros((nb, 6, nv)), np.zeros((nb, 6, nv)),
                           np.zeros((nb, 3, 3)), np.zeros((nb, 3)))


@dataclass
class NominalData:
    """Per-user scratch space: pinocchio Data and the stacked per-body kinematics of the last evaluation."""

    pin_data: pin.Data
    jacobians: np.ndarray  # (7, 6, nv) LOCAL J_j
    jacobian_rates: np.ndarray  # (7, 6, nv) LOCAL J̇_j (filled with added mass only: water)
    rotations: np.ndarray  # (7, 3, 3) body -> world
    positions: np.ndarray  # (7, 3) joint origins, NED (m)


def build_nominal_model(
    desc: VehicleDescription,
    medium: str,
    *,
    mass_scale: float = 1.0,
    added_mass_scale: float = 1.0,
    damping_scale: float = 1.0,
) -> NominalModel:
    """Nominal model for `medium` ("air", "water", "land"); the scales make a deliberately wrong model (§10).

    mass_scale multiplies every rigid mass, inertia and armature; added_mass_scale the added masses;
    damping_scale every damping term (hydrodynamic, air drag and joint friction).
    """
    if medium not in MEDIA:
        raise ValueError(f"medium must be one of {MEDIA}, got {medium!r}")
    model = build_model(desc)
    if mass_scale != 1.0:
        for j in range(1, model.njoints):
            inertia = model.inertias[j]
            model.inertias[j] = pin.Inertia(inertia.mass * mass_scale, inertia.lever, inertia.inertia * mass_scale)
        model.armature = model.armature * mass_scale
    friction = damping_scale * np.array([lk.viscous_friction_n_m_s for lk in desc.arm.links])
    chain = chain_joint_placements(model)
    if medium == "land":
        empty = np.zeros((0, 6))
        return NominalModel(model, medium, None, friction, np.zeros(0), empty, empty, *chain)
    bodies = build_hydro_bodies(desc)
    n = len(bodies.joint_ids)
    bodies = bodies.scaled(np.full(n, added_mass_scale), np.full(n, damping_scale), np.full(n, damping_scale))
    if medium == "air":
        return NominalModel(model, medium, bodies, friction, np.zeros(n), np.zeros((n, 6)),
                            bodies.air_quadratic_drag, *chain)
    env = desc.environment
    buoyancy = env.water_density_kg_m3 * env.gravity_m_s2 * bodies.volume_m3
    return NominalModel(model, medium, bodies, friction, buoyancy, bodies.linear_damping, bodies.quadratic_damping,
                        *chain)


def _sym_mass(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """M(q) (nv, nv), both triangles (pinocchio's crba fills the upper one)."""
    m = pin.crba(model, data, q)
    return np.triu(m) + np.triu(m, 1).T


def _body_kinematics(nm: NominalModel, nd: NominalData, q: np.ndarray, v: np.ndarray, rates: bool, *,
                     jacobians_computed: bool = False) -> None:
    """Fill nd.rotations, nd.positions, nd.jacobians and, with `rates` (added mass: water), nd.jacobian_rates (LOCAL)
    of every body. `jacobians_computed`: pinocchio's data.J (and data.dJ with `rates`) already hold (q, v)."""
    model, data = nm.pin_model, nd.pin_data
    if not jacobians_computed:
        if rates:
            pin.computeJointJacobiansTimeVariation(model, data, q, v)
        else:
            pin.computeJointJacobians(model, data, q)
    body_kinematics(q, v, nm.placement_rotations, nm.placement_positions, data.J, data.dJ if rates else data.J,
                    rates, nd.rotations, nd.positions, nd.jacobians, nd.jacobian_rates)


def _add_medium_forces(nm: NominalModel, nd: NominalData, v: np.ndarray, v_s: np.ndarray, a_s: np.ndarray | None,
                       current_world: np.ndarray, tau: np.ndarray, *, added: bool) -> None:
    """tau += the medium's joint-space forces (`_kernels.medium_forces`) on the last `_body_kinematics`; a_s = None
    leaves out M_A J_j ζ̇_s (it then belongs in the mass matrix), `added` False every added-mass term."""
    b = nm.bodies
    current = np.asarray(current_world, dtype=float)
    medium_forces(nd.jacobians, nd.jacobian_rates, nd.rotations, v, v_s, v_s if a_s is None else a_s,
                  a_s is not None, added, current, b.to_hydro, b.added_mass, nm.linear_damping,
                  nm.quadratic_damping, nm.buoyancy_n, b.buoyancy_centre_m, tau)


def law_terms(
    nm: NominalModel,
    nd: NominalData,
    q: np.ndarray,
    v: np.ndarray,
    v_s: np.ndarray,
    a_s: np.ndarray,
    current_world: np.ndarray,
) -> np.ndarray:
    """M̂ ζ̇_s + Ĉ(q,ζ) ζ_s + D̂ ζ_s + ĝ (docs/control.md (2.5)), joint space (12,), N / N m.

    v = measured ζ, v_s = reference velocity ζ_s, a_s = ζ̇_s; current_world is the fluid velocity (NED, m/s)
    the model assumes (wind in air). For v_s = v, a_s = ζ̇ this equals `inverse_dynamics`.
    """
    model, data = nm.pin_model, nd.pin_data
    mass = pin.crba(model, data, q)
    coriolis = pin.computeCoriolisMatrix(model, data, q, v)
    tau = np.empty(model.nv)
    rigid_law(mass, coriolis, pin.computeGeneralizedGravity(model, data, q), nm.joint_friction, v_s, a_s, tau)
    if nm.bodies is not None:
        # computeCoriolisMatrix leaves data.J and data.dJ at (q, v) as computeJointJacobians(TimeVariation) computes
        # them (CoriolisMatrixForwardStep; gravity leaves them): no second pass (equal to the bit, tested)
        _body_kinematics(nm, nd, q, v, nm.has_added_mass, jacobians_computed=True)
        _add_medium_forces(nm, nd, v, v_s, a_s, current_world, tau, added=nm.has_added_mass)
    return tau


def static_load(nm: NominalModel, nd: NominalData, q: np.ndarray) -> np.ndarray:
    """ĝ(q) (12,), N / N m: gravity minus the nominal buoyancy, i.e. `law_terms` at rest (ζ = ζ_s = ζ̇_s = 0)."""
    model, data = nm.pin_model, nd.pin_data
    tau = pin.computeGeneralizedGravity(model, data, q).copy()
    if nm.bodies is not None and nm.buoyancy_n.any():
        zero = np.zeros(model.nv)
        _body_kinematics(nm, nd, q, zero, False)
        _add_medium_forces(nm, nd, zero, zero, None, np.zeros(3), tau, added=False)  # at rest: buoyancy only
    return tau


def mass_and_bias(
    nm: NominalModel, nd: NominalData, q: np.ndarray, v: np.ndarray, current_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(M_tot (12x12), h_tot (12,)) of M_tot ζ̇ + h_tot = τ (docs/models.md (3.2))."""
    model, data = nm.pin_model, nd.pin_data
    mass = _sym_mass(model, data, q)
    bias = pin.rnea(model, data, q, v, np.zeros(model.nv))
    bias[6:] += nm.joint_friction * v[6:]
    if nm.bodies is not None:
        _body_kinematics(nm, nd, q, v, nm.has_added_mass)
        if nm.has_added_mass:
            mass += joint_space_mass(nd.jacobians, nm.bodies.added_mass)
        _add_medium_forces(nm, nd, v, v, None, current_world, bias, added=nm.has_added_mass)
    return mass, bias


def inverse_dynamics(
    nm: NominalModel, nd: NominalData, q: np.ndarray, v: np.ndarray, a: np.ndarray, current_world: np.ndarray
) -> np.ndarray:
    """τ = M_tot(q) ζ̇ + h_tot(q, ζ) (12,), N / N m."""
    mass, bias = mass_and_bias(nm, nd, q, v, current_world)
    return mass @ a + bias


def forward_dynamics(
    nm: NominalModel, nd: NominalData, q: np.ndarray, v: np.ndarray, tau: np.ndarray, current_world: np.ndarray
) -> np.ndarray:
    """ζ̇ = M_tot⁻¹ (τ − h_tot) (12,), body/LOCAL accelerations."""
    mass, bias = mass_and_bias(nm, nd, q, v, current_world)
    return np.linalg.solve(mass, tau - bias)


def inertia_diagonal(nm: NominalModel, q: np.ndarray) -> np.ndarray:
    """G = diag(M̂_tot(q)) (12,), the gain scale of docs/control.md §3 tuning lesson 1 (kg, kg m^2)."""
    nd = nm.create_data()
    mass, _ = mass_and_bias(nm, nd, q, np.zeros(nm.pin_model.nv), np.zeros(3))
    return np.diag(mass).copy()

"""Floating base + 6R arm dynamics on pinocchio with added mass (docs/models.md (3.2)); knows no medium.

    M_tot = crba(q) + Σ_j J_jᵀ M_A,j J_j          (crba includes the armature)
    ζ̇     = M_tot⁻¹ (τ + Σ_j J_jᵀ w_j − rnea(q, ζ, 0))

where w_j are the applied body wrenches (LOCAL frame of joint j) that already contain the velocity
terms of the added mass (−M_A,j a_j − C_A ν_r...), see `autopilot.vehicle.hydrodynamics`. Without added
mass the same equation is solved by pinocchio's ABA (faster); with it, M_tot (symmetric positive definite)
is factorised by Cholesky (`sitl._kernels.solve_spd`, reads the upper triangle crba fills).

`kinematics` (the reference, used out of the hot path): one pinocchio pass (computeJointJacobiansTimeVariation:
placements, joint Jacobians and their time derivatives) and the seven LOCAL joint Jacobians; the body poses and
twists are derived from those arrays. The plant's force evaluations compute the same quantities in compiled code
from `chain_placements` (`sitl._kernels`) and call only `acceleration` here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from autopilot.vehicle.hydrodynamics import joint_space_mass
from sitl import _kernels

LOCAL = pin.ReferenceFrame.LOCAL
_SKEW_ROWS, _SKEW_COLS = np.array([2, 0, 1]), np.array([1, 2, 0])  # p = (S[2, 1], S[0, 2], S[1, 0]) of S = S(p)


@dataclass
class BodyKinematics:
    """Kinematic snapshot of the 7 bodies (joints 1..7) at (q, v): every array indexed by body k = joint - 1."""

    rotations: np.ndarray  # (7, 3, 3) joint frame -> world
    positions_ned: np.ndarray  # (7, 3) joint origins, world NED (m)
    twists: np.ndarray  # (7, 6) LOCAL [v; w]
    jacobians: np.ndarray  # (7, 6, nv) LOCAL joint Jacobians
    _dynamics: RigidBodyDynamics = field(repr=False)
    _v: np.ndarray = field(repr=False)
    _bias: np.ndarray | None = field(default=None, repr=False)

    @property
    def bias_accelerations(self) -> np.ndarray:
        """(7, 6) LOCAL J̇_j ζ (the spatial acceleration with zero ζ̇), computed on first use: only the water
        needs it.

        Valid until the next pinocchio algorithm runs on the same Data at another state (the plant reads it
        in the media stage, before the dynamics stage)."""
        if self._bias is None:
            self._bias = self._dynamics.bias_accelerations(self._v)
        return self._bias

    def bias_accelerations_of(self, bodies: np.ndarray) -> np.ndarray:
        """(7, 6) as `bias_accelerations`, computed only for the body indices `bodies`, zero for the others
        (for loads that vanish on the others); same validity."""
        if self._bias is not None or len(bodies) == len(self.twists):
            return self.bias_accelerations
        return self._dynamics.bias_accelerations(self._v, bodies)

    @property
    def base_rotation(self) -> np.ndarray:
        return self.rotations[0]

    @property
    def base_position_ned(self) -> np.ndarray:
        return self.positions_ned[0]

    @property
    def base_twist(self) -> np.ndarray:
        return self.twists[0]


class RigidBodyDynamics:
    """Forward dynamics of the pinocchio model; owns one pinocchio Data (reused every call)."""

    def __init__(self, model: pin.Model):
        self.model = model
        self.data = model.createData()
        self.joint_ids = tuple(range(1, model.njoints))
        self._zero_v = np.zeros(model.nv)
        self._lower = np.tril_indices(model.nv, -1)

    def kinematics(self, q: np.ndarray, v: np.ndarray) -> BodyKinematics:
        """Positions, rotations, LOCAL twists, Jacobians and (lazily) bias accelerations of every body.

        The LOCAL Jacobian of body j maps the base twist by the motion transform from the base to body j,
        [[Rᵀ, −Rᵀ S(p)], [0, Rᵀ]] (R, p: body j in the base frame): its base columns give the body's pose
        relative to the base, composed with the base pose (q) to the world pose."""
        model, data = self.model, self.data
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        jacobians = np.array([pin.getJointJacobian(model, data, j, LOCAL) for j in self.joint_ids])
        rel = np.swapaxes(jacobians[:, 3:6, 3:6], 1, 2)  # R of body j in the base frame
        base = pin.Quaternion(q[3:7]).matrix()
        skew = rel @ jacobians[:, :3, 3:6]  # −S(p)
        positions = q[:3] - np.matvec(base, skew[:, _SKEW_ROWS, _SKEW_COLS])
        return BodyKinematics(base @ rel, positions, np.matvec(jacobians, v), jacobians, self, v)

    def bias_accelerations(self, v: np.ndarray, bodies: np.ndarray | None = None) -> np.ndarray:
        """(7, 6) LOCAL J̇_j ζ at the (q, v) of the last `kinematics` call; only for the body indices
        `bodies` (zero rows for the others) when given."""
        model, data, ids = self.model, self.data, self.joint_ids
        if bodies is None:
            return np.matvec(np.array([pin.getJointJacobianTimeVariation(model, data, j, LOCAL) for j in ids]), v)
        out = np.zeros((len(ids), 6))
        for k in bodies:
            out[k] = pin.getJointJacobianTimeVariation(model, data, ids[k], LOCAL) @ v
        return out

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau_total: np.ndarray,
                     added_joint_mass: np.ndarray | None) -> np.ndarray:
        """ζ̇ (nv,) for the total generalized force τ + Σ_j J_jᵀ w_j (nv,) and the joint-space added mass
        Σ_j J_jᵀ M_A,j J_j (nv, nv; its upper triangle is read), None without added mass."""
        if added_joint_mass is None:
            return pin.aba(self.model, self.data, q, v, tau_total).copy()
        bias = pin.rnea(self.model, self.data, q, v, self._zero_v)
        mass = pin.crba(self.model, self.data, q)  # upper triangle only
        accel = np.empty(len(v))
        if _kernels.solve_spd(mass, added_joint_mass, tau_total, bias, accel):
            return accel
        full = mass + added_joint_mass  # not positive definite (a degenerate or non-finite state): the general
        full[self._lower] = full.T[self._lower]  # solver decides
        return np.linalg.solve(full, tau_total - bias)

    def chain_placements(self) -> tuple[np.ndarray, np.ndarray]:
        """(rotations (n, 3, 3), translations (n, 3)) of the placements of joints 2.. in their parents, for the
        compiled kinematics (`sitl._kernels`), which require the plant's structure: a free flyer (joint 1)
        carrying a serial chain of revolute-z joints. Raises ValueError for another model."""
        m = self.model
        kinds = [m.joints[j].shortname() for j in self.joint_ids]
        if kinds[:1] != ["JointModelFreeFlyer"] or any(k != "JointModelRZ" for k in kinds[1:]) \
                or list(m.parents)[2:] != list(self.joint_ids[:-1]):
            raise ValueError(f"the compiled kinematics need a free flyer + serial RZ chain, got {kinds}")
        placements = [m.jointPlacements[j] for j in self.joint_ids[1:]]
        return np.array([p.rotation for p in placements]), np.array([p.translation for p in placements])

    def mass_matrix(self, q: np.ndarray, kin: BodyKinematics, added_mass: np.ndarray | None) -> np.ndarray:
        """M_tot(q) (nv, nv), symmetric, including armature and added mass."""
        mass = pin.crba(self.model, self.data, q).copy()  # upper triangle only
        mass[self._lower] = mass.T[self._lower]
        return mass if added_mass is None else mass + joint_space_mass(kin.jacobians, added_mass)

    def frame_placement(self, q: np.ndarray, frame_name: str) -> pin.SE3:
        """World placement of a named frame at configuration q."""
        fid = self.model.getFrameId(frame_name)
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[fid])

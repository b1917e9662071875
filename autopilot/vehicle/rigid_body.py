"""Pinocchio model of the vehicle (floating base, FRD body) plus the 6R arm, built from a description.

World frame NED (gravity +z). The free-flyer velocity is [v_body, w_body] in the body (LOCAL) frame,
as docs/models.md §1 notes; configuration q = [p_ned, quat(x, y, z, w), q1..q6]. Joint i turns about z_{i-1}
of the standard D-H convention (docs/models.md §3, written for NED).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from autopilot.vehicle.description import VehicleDescription

BASE_JOINT = "base"
EE_FRAME = "ee"
JOINT_NAMES = tuple(f"q{i + 1}" for i in range(6))


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    return pin.rpy.rpyToMatrix(np.asarray(rpy, dtype=float))


def link_transform(a: float, d: float, alpha: float) -> pin.SE3:
    """Tz(d) Tx(a) Rx(alpha): from the rotated joint frame (after Rz(q)) to D-H frame i."""
    return pin.SE3(np.eye(3), np.array([0.0, 0.0, d])) * pin.SE3(pin.utils.rotate("x", alpha), np.array([a, 0, 0]))


def build_model(desc: VehicleDescription, *, with_arm_inertia: bool = True) -> pin.Model:
    """Build the floating-base + 6R pinocchio model (constants only; create Data per user)."""
    model = pin.Model()
    model.name = desc.name
    model.gravity = pin.Motion(np.array([0.0, 0.0, desc.environment.gravity_m_s2, 0.0, 0.0, 0.0]))
    base = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), BASE_JOINT)
    body = desc.body
    model.appendBodyToJoint(base, pin.Inertia(body.mass_kg, np.zeros(3), np.diag(body.inertia_kg_m2)),
                            pin.SE3.Identity())
    parent = base
    place = pin.SE3(rpy_matrix(desc.arm.mount_rpy_rad), np.asarray(desc.arm.mount_xyz_m, dtype=float))
    armature = []
    for name, link in zip(JOINT_NAMES, desc.arm.links):
        j = model.addJoint(
            parent, pin.JointModelRZ(), place, name,
            max_effort=np.array([link.torque_limit_n_m]), max_velocity=np.array([link.velocity_limit_rad_s]),
            min_config=np.array([link.q_min_rad]), max_config=np.array([link.q_max_rad]),
        )
        t_link = link_transform(link.a_m, link.d_m, link.alpha_rad)
        if with_arm_inertia:
            inertia = pin.Inertia(link.mass_kg, np.asarray(link.com_m, dtype=float), np.diag(link.inertia_kg_m2))
            model.appendBodyToJoint(j, t_link.act(inertia), pin.SE3.Identity())
        armature.append(link.armature_kg_m2)
        parent, place = j, t_link
    model.addFrame(pin.Frame(EE_FRAME, parent, 0, place, pin.FrameType.OP_FRAME))
    model.armature = np.r_[np.zeros(6), armature]
    # bounded base position so that pin.randomConfiguration stays finite
    model.lowerPositionLimit[:3] = -1.0
    model.upperPositionLimit[:3] = 1.0
    return model


def neutral_configuration(model: pin.Model, p_ned: np.ndarray, q_arm: np.ndarray) -> np.ndarray:
    """q = [p_ned, identity quaternion, q_arm]."""
    q = pin.neutral(model)
    q[:3] = p_ned
    q[7:] = q_arm
    return q


def end_effector_pose(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """[p_ned (3), quat x, y, z, w (4)] of the end-effector frame at configuration q (updates the joint placements
    and that frame's placement in `data`)."""
    frame = model.getFrameId(EE_FRAME)
    pin.forwardKinematics(model, data, q)
    placement = pin.updateFramePlacement(model, data, frame)
    return np.concatenate((placement.translation, pin.Quaternion(placement.rotation).coeffs()))


def chain_joint_placements(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """(rotations (n, 3, 3), origins (n, 3)) of the arm joints' placements; checks the chain layout the kernels assume
    (joint 1 a free flyer, then revolute-z joints each the child of the previous one)."""
    shapes = [model.joints[j].shortname() for j in range(1, model.njoints)]
    if shapes[0] != "JointModelFreeFlyer" or any(s != "JointModelRZ" for s in shapes[1:]) or any(
            model.parents[j] != j - 1 for j in range(2, model.njoints)):
        raise ValueError(f"the compiled kinematics need a free flyer, then a chain of revolute-z joints: {shapes}")
    placements = [model.jointPlacements[j] for j in range(2, model.njoints)]
    return np.array([m.rotation for m in placements]), np.array([m.translation for m in placements])

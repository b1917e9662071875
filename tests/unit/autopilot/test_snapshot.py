"""Snapshot: the end-effector twist (world NED) equals a finite difference of the EE pose along a known motion; the
compiled EE kinematics of the loop are pinocchio's values."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from autopilot.modes.navigation import Domain
from autopilot.snapshot import EndEffectorKinematics, battery_of, build_snapshot, ee_state_of, end_effector_state
from autopilot.vehicle.rigid_body import build_model, end_effector_pose
from tests.unit.autopilot.navigation.harness import DESC, PointVehicle, make_estimate

MODEL = build_model(DESC)


def pose(data: pin.Data, q: np.ndarray) -> pin.SE3:
    s = end_effector_state(MODEL, data, q, np.zeros(MODEL.nv))
    w, x, y, z = s.q_wxyz
    return pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), np.array(s.position_ned_m))


def test_ee_twist_is_the_derivative_of_the_ee_pose():
    rng = np.random.default_rng(4)
    q0 = pin.neutral(MODEL)
    q0[:3] = [1.0, -2.0, 0.5]
    q0[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.1, -0.2, 0.7)).coeffs()
    q0[7:] = [0.1, 1.2, -0.4, 0.3, -1.0, 0.2]
    v = rng.normal(0.0, 0.5, MODEL.nv)  # body twist of the base (FRD) and joint rates, held constant
    data = MODEL.createData()
    t, h = 0.7, 1e-5
    q_at = lambda s: pin.integrate(MODEL, q0, v * s)  # noqa: E731
    state = end_effector_state(MODEL, data, q_at(t), v)
    before, after = pose(data, q_at(t - h)), pose(data, q_at(t + h))
    linear = (after.translation - before.translation) / (2 * h)
    angular = pin.log3(after.rotation @ before.rotation.T) / (2 * h)
    np.testing.assert_allclose(state.velocity_ned_m_s, linear, atol=1e-6)
    np.testing.assert_allclose(state.angular_velocity_ned_rad_s, angular, atol=1e-6)
    assert np.linalg.norm(linear) > 0.1 and np.linalg.norm(angular) > 0.1


def test_the_snapshot_carries_the_ee_twist_of_the_estimate():
    vehicle = PointVehicle(Domain.SWIM, submerged=0.9, ground_z=5.0)
    vehicle.step()
    v = np.r_[0.3, 0.0, 0.1, 0.0, 0.0, 0.2, 0.1, -0.1, 0.0, 0.2, 0.0, 0.0]
    est = make_estimate(vehicle.q, 1.0, Domain.SWIM, contact=False, submerged=0.9, v=v)
    snap = build_snapshot(est, vehicle.navigator, None, battery_of(None), MODEL, MODEL.createData())
    expected = end_effector_state(MODEL, MODEL.createData(), vehicle.q, v)
    assert snap.ee == expected and np.linalg.norm(snap.ee.velocity_ned_m_s) > 0.1
    assert snap.landed  # SWIM: the hull carries it (the one landed rule)


def test_the_compiled_ee_kinematics_are_pinocchios_values_to_the_bit():
    """Random states over the joint ranges and every attitude (all branches of the quaternion extraction): pose and
    twist at (q, v), pose at a second configuration and the base rotation equal pinocchio's bit for bit (the GCS
    bytes and the recorder's CSV depend on them)."""
    rng = np.random.default_rng(11)
    kinematics = EndEffectorKinematics(MODEL)
    data = MODEL.createData()
    for _ in range(300):
        q, q_ref = pin.randomConfiguration(MODEL), pin.randomConfiguration(MODEL)
        q[:3] = rng.normal(0.0, 20.0, 3)
        v = rng.normal(0.0, 1.0, MODEL.nv)
        values = kinematics.evaluate(q, v, q_ref)
        state = end_effector_state(MODEL, data, q, v)
        assert ee_state_of(values) == state
        assert values[EndEffectorKinematics.REF_POSE] == end_effector_pose(MODEL, data, q_ref).tolist()
        assert values[EndEffectorKinematics.POSE] == end_effector_pose(MODEL, data, q).tolist()
        rotation = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        assert np.array_equal(kinematics.base_rotation, rotation)
        assert np.array_equal(kinematics.base_rotation @ v[:3], rotation @ v[:3])

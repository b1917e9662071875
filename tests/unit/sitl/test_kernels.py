"""The plant's compiled kernels (sitl._kernels) against the numpy reference implementations they replace in the hot
path: body kinematics (pinocchio), media, contact, joint torques and the rigid-body solve per force evaluation; the
drive units and contact frames per substep. Equal to floating-point rounding in every regime (dry on the ramp with
mixed wheels and feet, partly and fully submerged in a current, joints beyond their end stops)."""

import numpy as np
import pinocchio as pin
import pytest

from autopilot.vehicle.hydrodynamics import generalized_forces, joint_space_mass
from autopilot.vehicle.loader import load_description
from sitl.contact import NO_CONTACT
from sitl.model import PlantModel
from sitl.plant import Plant
from sitl.world import make_world


@pytest.fixture(scope="module")
def plant():
    world = make_world("amphibious")  # ramp at x in [0, 4] m, surface at z = 0.5 m
    world.set_current(np.array([0.3, -0.2, 0.05]))
    world.set_wind(np.array([2.0, 1.0, -0.3]))
    return Plant(PlantModel.from_description(load_description(), np.random.default_rng(3)), world, domain="drive")


def _state(plant: Plant, rng: np.random.Generator, p_ned, rpy) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) at p_ned, attitude rpy, random joints and rates; p_ned[2] None: the units pressed 3 mm into the
    ground on average."""
    q = pin.neutral(plant.model.pin_model)
    rot = pin.rpy.rpyToMatrix(*rpy)
    q[:3] = p_ned[0], p_ned[1], 0.0
    if p_ned[2] is None:
        hubs = q[:3] + plant.units.positions_m @ rot.T
        q[2] = np.mean(plant.world.ground_height_ned(hubs[:, 0]) - hubs[:, 2]) - plant.contact.drives.wheel_radius_m \
            + 0.003
    else:
        q[2] = p_ned[2]
    q[3:7] = pin.Quaternion(rot).coeffs()
    q[7:] = rng.uniform(-2.5, 2.5, 6)  # some beyond the end stops
    return q, rng.normal(0.0, 0.8, plant.model.pin_model.nv)


def _reference(plant: Plant, q: np.ndarray, v: np.ndarray, frames):
    """ζ̇ and the loads by the numpy implementations (the plant's recipe before the kernels)."""
    kin = plant.dynamics.kinematics(q, v)
    fluid = plant.media.loads(kin, plant.world)
    contact = NO_CONTACT if frames is None else plant.contact.evaluate(
        frames, kin.base_rotation, kin.base_position_ned, v[:6], plant.data.motor_speed, plant.world)
    tau = np.empty(len(v))
    tau[:6] = plant._unit_wrench + contact.wrench_body
    tau[6:] = plant.joints.joint_torques(q[7:], v[6:], plant._joint_applied)
    added = None if fluid.added_mass is None else joint_space_mass(kin.jacobians, fluid.added_mass)
    accel = plant.dynamics.acceleration(q, v, tau + generalized_forces(kin.jacobians, fluid.wrenches), added)
    return accel, fluid, contact


@pytest.mark.parametrize("p_ned, rpy, wet", [
    ((0.3, 0.4, None), (0.05, -0.45, 0.3), "dry"),  # on the ramp above the water line, some units touching
    ((6.0, 0.0, 0.45), (0.3, 0.2, -1.0), "partly"),  # at the surface
    ((6.0, 0.0, 1.9), (0.8, -0.6, 2.0), "fully"),  # deep
])
def test_force_evaluation_equals_the_numpy_reference(plant, p_ned, rpy, wet):
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, v = _state(plant, rng, p_ned, rpy)
        roles = rng.integers(0, 4, 6)
        axes = plant.units.axes_frd(rng.uniform(-np.pi, np.pi, 6))
        rot = pin.Quaternion(q[3:7]).matrix()
        frames = plant.contact.frames(rot, q[:3], axes, roles, plant.world)
        assert plant._contact_frames(q, rot, axes, roles) == (frames is not None)
        if frames is not None:
            np.testing.assert_allclose(plant._frames[0], frames.force_map, rtol=0, atol=1e-15)
            np.testing.assert_allclose(plant._frames[1], frames.cos_slope, rtol=1e-15)
            assert list(plant._frames[2]) == list(frames.wheel)
        plant._near = frames is not None
        plant.data.motor_speed = rng.normal(0.0, 50.0, 6)
        plant._unit_wrench = rng.normal(0.0, 5.0, 6)
        plant._joint_applied = rng.normal(0.0, 1.0, 6)
        plant._capture = True
        got = plant._acceleration(q, v)
        want, fluid, contact = _reference(plant, q, v, frames)
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
        submerged, normal, torque, mask = plant._captured
        np.testing.assert_allclose(submerged, fluid.submerged, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(normal, contact.normal_force_n, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(torque, contact.wheel_torque_n_m, rtol=1e-12, atol=1e-9)
        assert mask == contact.mask
        assert {"dry": fluid.submerged.max() == 0.0, "partly": 0.0 < fluid.submerged.max() < 1.0 or
                fluid.submerged.min() < 1.0, "fully": fluid.submerged.min() == 1.0}[wet]
    if wet == "dry":
        assert plant._near


def test_kinematics_equal_pinocchio(plant):
    from sitl import _kernels

    rng = np.random.default_rng(5)
    q, v = _state(plant, rng, (1.0, -2.0, 0.3), (0.4, -1.2, 2.5))
    ref = plant.dynamics.kinematics(q, v)
    nb, nv = 7, len(v)
    rot, pos, twist, jac, bias = np.empty((nb, 3, 3)), np.empty((nb, 3)), np.empty((nb, 6)), np.empty((nb, 6, nv)), \
        np.empty((nb, 6))
    _kernels._kinematics(q, v, *plant.dynamics.chain_placements(), rot, pos, twist, jac, bias)
    for got, want in ((rot, ref.rotations), (pos, ref.positions_ned), (twist, ref.twists), (jac, ref.jacobians),
                      (bias, ref.bias_accelerations)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * max(1.0, np.abs(want).max()))


@pytest.mark.parametrize("t_s", [0.0, 0.006])
def test_drive_substep_equals_the_numpy_reference(plant, t_s):
    """Servos, roles, setpoints, limits, motor lag, axes and unit loads (units in every role, half of them wet,
    rotor drag in the wind), the inputs predicted t_s after the period start."""
    units, d = plant.units, plant.data
    rng = np.random.default_rng(2)
    q, v = _state(plant, rng, (6.0, 0.0, 0.45), (0.3, 0.2, -1.0))
    d.q, d.v, d.v_dot = q, v, rng.normal(0.0, 2.0, len(v))
    d.beta = np.array([np.pi, 0.3, -np.pi + 0.01, 0.0, 1.0, 2.0])
    d.beta_cmd = np.array([np.pi, 0.3, np.pi, 1.5, 1.0, -2.0])
    d.motor_cmd = np.array([0.5, 0.8, -0.4, 0.3, -0.9, 0.2])
    d.motor_speed = rng.normal(0.0, 100.0, 6)
    start = (d.beta.copy(), d.motor_speed.copy())
    d.role, d.unit_submerged_fraction, d.thrust = np.empty(6, dtype=np.int64), np.empty(6), np.empty(6)
    plant._drive_substep(d, t_s, False)
    # the reference, with the plant's first-order prediction of the inputs at t_s
    rot = pin.Quaternion(q[3:7]).matrix()
    w = v[3:6]
    hubs = q[:3] + units.positions_m @ rot.T + t_s * (v[:3] + np.cross(w, units.positions_m)) @ rot.T
    sub = plant.media.water.point_submersion(hubs, plant._unit_extent_m, plant.world)
    beta = units.servo.step(start[0], d.beta_cmd, plant.dt_s)
    roles, setpoints, limits = units.targets(beta, d.beta_cmd, d.motor_cmd, sub)
    speed = units.motor.step(start[1], setpoints, limits, plant.dt_s)
    wind_body = rot.T @ plant.world.wind_ned()
    loads = units.loads(units.axes_frd(beta), speed, roles, sub, v[:6] + t_s * d.v_dot[:6],
                        wind_body - t_s * np.cross(w, wind_body))
    assert sub.min() < 0.5 < sub.max() and len(set(roles.tolist())) == 4
    assert list(d.role) == list(roles)
    for got, want in ((d.unit_submerged_fraction, sub), (d.beta, beta), (d.motor_speed, speed),
                      (plant._axes, units.axes_frd(beta)), (d.thrust, loads.thrust_n),
                      (plant._drive_wrench, loads.wrench_body)):
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)


def test_cholesky_solve_equals_lapack_and_refuses_an_indefinite_matrix():
    from scipy.linalg import lapack

    from sitl import _kernels

    rng = np.random.default_rng(9)
    a = rng.normal(size=(12, 12))
    mass, added = np.triu(a @ a.T + 12.0 * np.eye(12)), np.diag(rng.uniform(0.0, 2.0, 12))  # upper triangles
    tau, bias, out = rng.normal(size=12), rng.normal(size=12), np.empty(12)
    assert _kernels.solve_spd(np.asfortranarray(mass), added, tau, bias, out)  # crba's Data.M is column-major
    np.testing.assert_allclose(out, lapack.dposv(mass + added, tau - bias)[1], rtol=1e-12, atol=1e-14)
    mass[5, 5] = -1.0
    assert not _kernels.solve_spd(mass, added, tau, bias, out)

"""PlantModel perturbation, Plant set-up, start poses, determinism and command handling."""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin
import pytest

from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import EE_FRAME, build_model
from sitl.model import ActuatorCommand, PlantModel
from sitl.plant import PhysicsError, Plant
from sitl.world import make_world

G = 9.81


@pytest.fixture(scope="module")
def desc():
    return load_description()


def test_perturbation_is_reproducible_per_seed(desc):
    a = PlantModel.from_description(desc, np.random.default_rng(42))
    b = PlantModel.from_description(desc, np.random.default_rng(42))
    c = PlantModel.from_description(desc, np.random.default_rng(43))
    assert a.description == b.description
    np.testing.assert_array_equal(a.hydro.added_mass, b.hydro.added_mass)
    assert a.description != c.description
    assert a.nominal == desc


def test_perturbation_stays_within_the_math_section_10_bounds(desc):
    for seed in range(20):
        m = PlantModel.from_description(desc, np.random.default_rng(seed))
        f = m.perturbation
        for key in ("body_mass", "body_inertia", "link_mass", "link_inertia"):
            assert np.all(np.abs(f[key] - 1.0) <= 0.2), key
        for key in ("hull_added_mass", "hull_linear_damping", "hull_quadratic_damping", "link_added_mass",
                    "link_damping"):
            assert np.all(np.abs(f[key] - 1.0) <= 0.3), key
        offset = np.subtract(m.description.body.centre_of_buoyancy_m, desc.body.centre_of_buoyancy_m)
        assert np.all(np.abs(offset) <= 0.005)
        assert m.description.body.mass_kg == pytest.approx(desc.body.mass_kg * f["body_mass"][0])
        ratio = np.array(m.description.body.added_mass) / np.array(desc.body.added_mass)
        np.testing.assert_allclose(ratio, f["hull_added_mass"])
        # the pinocchio model is built from the true parameters
        assert pin.computeTotalMass(m.pin_model) == pytest.approx(m.description.total_mass_kg, rel=1e-12)


def test_unperturbed_model_equals_the_description(desc):
    m = PlantModel.from_description(desc, perturb=False)
    assert m.description == desc and m.perturbation == {}
    assert pin.computeTotalMass(m.pin_model) == pytest.approx(pin.computeTotalMass(build_model(desc)))
    with pytest.raises(ValueError, match="Generator"):
        PlantModel.from_description(desc)


def test_physics_rate_must_be_an_integer_multiple_of_the_control_rate(desc):
    m = PlantModel.from_description(desc, perturb=False)
    with pytest.raises(ValueError, match="integer multiple"):
        Plant(m, make_world(), physics_rate_hz=300.0)
    with pytest.raises(ValueError, match="domain"):
        Plant(m, make_world(), domain="dig")
    plant = Plant(m, make_world("flat"), control_period_s=0.01, physics_rate_hz=1000.0)
    assert plant.substeps == 10
    plant.step(ActuatorCommand(np.zeros(6), plant.data.beta.copy(), np.zeros(6)))
    assert plant.data.t_s == pytest.approx(0.01, abs=1e-15)


def test_drive_start_rests_on_the_plateau_with_every_wheel_loaded(desc):
    plant = Plant(PlantModel.from_description(desc, np.random.default_rng(1)), make_world(), domain="drive")
    d = plant.data
    assert plant.position_ned()[0] == -6.0
    assert d.contact_mask == 0b111111 and np.all(d.role == DriveRole.WHEEL)
    np.testing.assert_allclose(d.q[7:], desc.arm.stow_rad)
    model = plant.model.pin_model
    data = model.createData()
    for _ in range(150):  # hold the arm at its stow pose: gravity torques + PD (the autopilot's job)
        q, qd = plant.data.q, plant.data.v[6:]
        torque = pin.computeGeneralizedGravity(model, data, q)[6:] + 5.0 * (desc.arm.stow_rad - q[7:]) - 0.5 * qd
        plant.step(ActuatorCommand(np.zeros(6), d.beta.copy(), torque))
    weight = plant.model.description.total_mass_kg * G
    assert plant.data.normal_force.sum() == pytest.approx(weight, rel=1e-3)
    assert np.linalg.norm(plant.data.v) < 1e-3  # settled, at rest
    assert plant.data.normal_force.min() > 0.5 * weight / 6


def test_swim_start_floats_at_the_basin_surface(desc):
    plant = Plant(PlantModel.from_description(desc, perturb=False), make_world(), domain="swim")
    d = plant.data
    assert plant.position_ned()[0] > 4.0
    assert 0.0 < d.body_submerged_fraction.min() < 1.0  # nominal vehicle is ~1 % buoyant: floats, something out
    assert np.all(d.role == DriveRole.THRUSTER)
    np.testing.assert_allclose(d.beta, desc.drives.bevel_for_domain("swim"))
    rho = desc.environment.water_density_kg_m3
    buoyancy = rho * np.dot(plant.model.hydro.volume_m3, d.body_submerged_fraction)
    assert buoyancy == pytest.approx(desc.total_mass_kg, rel=1e-6)


def run_idle(plant: Plant, seconds: float) -> None:
    cmd = ActuatorCommand(np.zeros(6), plant.data.beta.copy(), np.zeros(6))
    for _ in range(int(round(seconds / plant.control_period_s))):
        plant.step(cmd)


def test_same_inputs_give_bit_identical_runs(desc):
    def trajectory(seed):
        plant = Plant(PlantModel.from_description(desc, np.random.default_rng(seed)), make_world(), domain="drive")
        cmds = np.random.default_rng(99).uniform(-1, 1, (60, 18))
        out = []
        for row in cmds:
            plant.step(ActuatorCommand(row[:6], np.pi + 0.2 * row[6:12], row[12:]))
            out.append(np.r_[plant.data.q, plant.data.v, plant.data.accel_body, plant.data.normal_force])
        return np.array(out)
    a, b = trajectory(7), trajectory(7)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, trajectory(8))


def test_non_finite_commands_keep_the_previous_values_and_torques_are_clamped(desc, caplog):
    plant = Plant(PlantModel.from_description(desc, perturb=False), make_world("flat"), domain="drive")
    beta = plant.data.beta.copy()
    plant.step(ActuatorCommand(np.full(6, 0.2), beta, np.full(6, 100.0)))
    np.testing.assert_allclose(plant.data.joint_effort, desc.arm.torque_limits())
    motor = np.full(6, 0.2)
    motor[3] = np.nan
    torque = np.full(6, -100.0)
    torque[0] = np.inf
    with caplog.at_level(logging.WARNING, logger="sitl.plant"):
        plant.step(ActuatorCommand(motor, beta, torque))
    assert "non-finite" in caplog.text
    assert np.isnan(motor[3])  # the caller's array is not modified
    np.testing.assert_allclose(plant.data.motor_cmd, 0.2)
    assert plant.data.joint_effort[0] == desc.arm.torque_limits()[0]
    np.testing.assert_allclose(plant.data.joint_effort[1:], -desc.arm.torque_limits()[1:])
    assert np.all(np.isfinite(plant.data.q)) and np.all(np.isfinite(plant.data.v))


def test_end_effector_pose_follows_the_pinocchio_frame(desc):
    plant = Plant(PlantModel.from_description(desc, perturb=False), make_world(), domain="fly")
    model = plant.model.pin_model
    data = model.createData()
    pin.framesForwardKinematics(model, data, plant.data.q)
    expected = data.oMf[model.getFrameId(EE_FRAME)]
    assert plant.ee_pose().isApprox(expected, 1e-12)
    np.testing.assert_allclose(plant.quaternion_wxyz(), [1.0, 0.0, 0.0, 0.0])


def test_a_diverging_step_raises_and_keeps_the_previous_state(desc, caplog):
    world = make_world("pool")
    plant = Plant(PlantModel.from_description(desc, perturb=False), world, domain="swim")
    run_idle(plant, 0.1)
    q, v, t = plant.data.q.copy(), plant.data.v.copy(), plant.data.t_s
    world.current_velocity_ned = np.array([np.nan, 0.0, 0.0])  # bypasses set_current's validation
    with caplog.at_level(logging.ERROR, logger="sitl.plant"), pytest.raises(PhysicsError, match="non-finite"):
        plant.step(ActuatorCommand(np.zeros(6), plant.data.beta.copy(), np.zeros(6)))
    assert "diverged" in caplog.text
    np.testing.assert_array_equal(plant.data.q, q)
    np.testing.assert_array_equal(plant.data.v, v)
    assert plant.data.t_s == t

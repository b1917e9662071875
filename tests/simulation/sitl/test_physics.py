"""Plant physics against theory: energy, free fall, buoyancy, hover, drag, current, wheels (issue 2 item 7)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.geometry import unit_axes_frd
from autopilot.vehicle.loader import load_description
from sitl.model import ActuatorCommand, PhysicsSwitches, PlantModel
from sitl.plant import Plant
from sitl.world import make_world

G = 9.81


@pytest.fixture(scope="module")
def desc() -> VehicleDescription:
    return load_description()


def hull_only(desc: VehicleDescription) -> VehicleDescription:
    """The hull with a vanishing arm (massless, thin, dragless links): for analytic single-body checks."""
    links = tuple(dataclasses.replace(lk, mass_kg=0.0, inertia_kg_m2=(0.0, 0.0, 0.0), radius_m=1e-4)
                  for lk in desc.arm.links)
    arm = dataclasses.replace(desc.arm, links=links, drag_coefficient=0.0, skin_friction=0.0)
    return dataclasses.replace(desc, arm=arm)


def neutral(desc: VehicleDescription) -> VehicleDescription:
    """Every body as heavy as the water it displaces (links: centre of buoyancy = COM by construction)."""
    rho = desc.environment.water_density_kg_m3
    links = tuple(dataclasses.replace(lk, mass_kg=rho * lk.volume_m3) for lk in desc.arm.links)
    body = dataclasses.replace(desc.body, mass_kg=rho * desc.body.volume_m3)
    return dataclasses.replace(desc, body=body, arm=dataclasses.replace(desc.arm, links=links))


def hold(plant: Plant, motor=None, torque=None) -> ActuatorCommand:
    """A command that keeps the current bevels."""
    return ActuatorCommand(np.zeros(6) if motor is None else motor, plant.data.beta.copy(),
                           np.zeros(6) if torque is None else torque)


def run(plant: Plant, cmd: ActuatorCommand, seconds: float) -> None:
    for _ in range(int(round(seconds / plant.control_period_s))):
        plant.step(cmd)


def world_momentum(plant: Plant) -> np.ndarray:
    """Total spatial momentum (world frame, about the world origin) of the bodies plus their fluid impulse
    (Kirchhoff: the added mass of a fully submerged body times its twist)."""
    kin = plant.dynamics.kinematics(plant.data.q, plant.data.v)
    total = np.zeros(6)
    for k in range(7):
        nu = kin.twists[k]
        h = (plant.model.pin_model.inertias[k + 1] * pin.Motion(nu)).vector + plant.model.hydro.added_mass[k] @ nu
        linear = kin.rotations[k] @ h[:3]
        total += np.r_[linear, kin.rotations[k] @ h[3:] + np.cross(kin.positions_ned[k], linear)]
    return total


@pytest.mark.parametrize("integrator", ["heun", "rk4", "adaptive"])
def test_kinetic_energy_is_conserved_without_gravity_buoyancy_and_damping(desc, integrator):
    """Torque-free tumbling vehicle + arm, fully submerged (added mass on): ½ζᵀM_totζ constant (docs/models.md (3.3));
    the momentum of bodies + fluid is conserved too, which checks the added-mass Coriolis term C_A."""
    off = PhysicsSwitches(gravity=False, buoyancy=False, damping=False, contact=False, joint_limits=False)
    plant = Plant(PlantModel.from_description(desc, perturb=False, switches=off), make_world("pool"), domain="swim",
                  integrator=integrator)
    plant.data.q[2] = 5.0
    plant.data.v = np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.3, 0.3, -0.2, 0.4, 0.5, -0.6, 0.7])
    plant.data.motor_speed[:] = 0.0
    e0, h0 = plant.kinetic_energy(), world_momentum(plant)
    cmd = hold(plant)
    energies, momenta = [], []
    for _ in range(10):
        run(plant, cmd, 1.0)
        assert plant.data.body_submerged_fraction.min() == 1.0
        energies.append(plant.kinetic_energy())
        momenta.append(world_momentum(plant))
    assert np.max(np.abs(np.array(energies) / e0 - 1.0)) < 1e-6
    assert np.max(np.linalg.norm(np.array(momenta) - h0, axis=1)) < 1e-5 * np.linalg.norm(h0)
    assert np.linalg.norm(plant.data.q[7:] - desc.arm.stow_rad) > 1.0  # the arm really moved


def test_free_fall_accelerates_at_g(desc):
    plant = Plant(PlantModel.from_description(desc, np.random.default_rng(5), switches=PhysicsSwitches(damping=False)),
                  make_world("sky"), domain="fly")
    run(plant, hold(plant), 1.0)
    assert plant.velocity_ned() == pytest.approx([0.0, 0.0, G * 1.0], abs=1e-9)
    assert plant.position_ned()[2] == pytest.approx(0.5 * G, rel=1e-9)
    gravity_body = plant.rotation().T @ np.array([0.0, 0.0, G])
    np.testing.assert_allclose(plant.data.accel_body, gravity_body, atol=1e-9)  # specific force 0


def test_neutrally_buoyant_vehicle_holds_its_depth(desc):
    plant = Plant(PlantModel.from_description(neutral(desc), perturb=False), make_world("pool"), domain="swim")
    plant.data.q[2] = 3.0
    p0 = plant.position_ned()
    run(plant, hold(plant), 5.0)
    assert plant.data.submerged_fraction == 1.0
    np.testing.assert_allclose(plant.position_ned(), p0, atol=1e-6)
    np.testing.assert_allclose(plant.data.v, 0.0, atol=1e-6)


def test_hover_thrust_equal_to_weight_keeps_vertical_acceleration_zero(desc):
    """Open loop, rotor configuration (β = 0), true (perturbed) model: thrusts for the static wrench."""
    model = PlantModel.from_description(desc, np.random.default_rng(11))
    plant = Plant(model, make_world("sky"), domain="fly")
    true = model.description
    drives = true.drives
    plant.data.beta[:] = 0.0
    q = plant.data.q
    static = pin.computeGeneralizedGravity(model.pin_model, model.pin_model.createData(), q)
    axes = unit_axes_frd(drives, np.zeros(6))
    spin = np.array([u.spin for u in drives.units])
    units = model.units  # the true per-unit constants
    moments = np.cross(drives.unit_positions_m(), axes) + (spin * units.rotor_moment_constant_m)[:, None] * axes
    effectiveness = np.vstack([axes.T, moments.T])  # wrench per newton of thrust
    thrust = np.linalg.lstsq(effectiveness[2:], static[2:6], rcond=None)[0]
    assert np.all(thrust > 0) and thrust.sum() == pytest.approx(true.total_mass_kg * G, rel=1e-9)
    speed = np.sqrt(thrust / units.rotor_thrust_coefficient)
    plant.data.motor_speed[:] = speed
    cmd = ActuatorCommand(speed / drives.rotor_max_speed_rad_s, np.zeros(6), static[6:])
    run(plant, cmd, 1.0)
    assert np.all(plant.data.role == DriveRole.ROTOR)
    np.testing.assert_allclose(plant.data.thrust, thrust, rtol=1e-9)
    assert abs(plant.data.accel_body[2]) < 1e-6
    assert np.linalg.norm(plant.data.v) < 1e-6
    specific_force = plant.data.accel_body - plant.rotation().T @ np.array([0.0, 0.0, G])
    assert specific_force[2] == pytest.approx(-G, abs=1e-6)


def test_terminal_velocity_under_quadratic_drag_matches_the_analytic_value(desc):
    """m v̇ = m g − c v²: v(t) = v_t tanh(g t / v_t), v_t = sqrt(m g / c) (hull air drag, wind off)."""
    body = hull_only(desc)
    plant = Plant(PlantModel.from_description(body, perturb=False), make_world("sky"), domain="fly")
    mass = pin.computeTotalMass(plant.model.pin_model)
    v_t = np.sqrt(mass * G / body.body.air_drag[2])
    for t in (1.0, 2.0, 3.0):
        run(plant, hold(plant), 1.0)
        assert plant.velocity_ned()[2] == pytest.approx(v_t * np.tanh(G * t / v_t), rel=1e-6)
    plant.data.v[:] = 0.0
    plant.data.v[2] = v_t
    run(plant, hold(plant), 0.5)
    assert plant.velocity_ned()[2] == pytest.approx(v_t, rel=1e-9)


def test_unpowered_body_in_a_current_drifts_to_the_current_velocity(desc):
    body = hull_only(desc)
    hull = dataclasses.replace(body.body, mass_kg=body.environment.water_density_kg_m3 * body.body.volume_m3)
    body = dataclasses.replace(body, body=hull)  # neutral: the links are massless
    world = make_world("pool")
    world.set_current(np.array([0.35, 0.1, 0.0]))
    plant = Plant(PlantModel.from_description(body, perturb=False), world, domain="swim")
    plant.data.q[2] = 5.0
    run(plant, hold(plant), 2.0)
    assert np.linalg.norm(plant.velocity_ned() - world.current_ned()) > 0.01  # still accelerating
    run(plant, hold(plant), 8.0)
    np.testing.assert_allclose(plant.velocity_ned(), world.current_ned(), atol=1e-3)
    assert plant.position_ned()[2] == pytest.approx(5.0, abs=1e-3)


def test_equal_wheel_speeds_drive_straight_at_wheel_speed_times_radius(desc):
    plant = Plant(PlantModel.from_description(desc, np.random.default_rng(2)), make_world("flat"), domain="drive")
    drives = plant.model.description.drives
    u = 0.4
    wheel_speed = u * drives.wheel_max_speed_rad_s * drives.wheel_radius_m
    run(plant, hold(plant, motor=np.full(6, u)), 1.5)
    assert np.all(plant.data.role == DriveRole.WHEEL)
    assert plant.data.contact_mask == 0b111111
    x0 = plant.position_ned()
    run(plant, hold(plant, motor=np.full(6, u)), 1.0)
    forward = plant.position_ned()[0] - x0[0]
    speed = plant.data.v[0]
    assert 0.98 * wheel_speed < speed < wheel_speed  # speed = w r minus a small slip
    assert forward == pytest.approx(wheel_speed, rel=0.02)
    assert abs(plant.position_ned()[1]) < 0.01
    yaw = pin.rpy.matrixToRpy(plant.rotation())[2]
    assert abs(yaw) < np.deg2rad(0.5)
    assert plant.data.normal_force.sum() == pytest.approx(plant.model.description.total_mass_kg * G, rel=0.01)


def test_faster_right_wheels_turn_the_vehicle_left(desc):
    plant = Plant(PlantModel.from_description(desc, perturb=False), make_world("flat"), domain="drive")
    right = plant.units.positions_m[:, 1] > 0.0
    run(plant, hold(plant, motor=np.where(right, 0.5, 0.2)), 2.0)
    assert plant.data.v[0] > 0.3  # forward
    assert plant.data.v[5] < -0.1  # yaw rate (FRD z down): negative = turning left


def test_hull_floats_at_its_analytic_draft(desc):
    """Box hull, massless arm: submerged fraction f = m / (ρ V), centre of buoyancy (f − ½) H below the surface."""
    body = hull_only(desc)
    plant = Plant(PlantModel.from_description(body, perturb=False), make_world("pool"), domain="swim")
    f = body.body.mass_kg / (body.environment.water_density_kg_m3 * body.body.volume_m3)
    assert 0.0 < f < 1.0
    run(plant, hold(plant), 3.0)
    cb_depth = plant.position_ned()[2] + body.body.centre_of_buoyancy_m[2] - plant.world.water_surface_z
    assert plant.data.submerged_fraction == pytest.approx(f, abs=1e-4)
    assert cb_depth == pytest.approx((f - 0.5) * body.body.height_m, abs=1e-4)
    assert np.linalg.norm(plant.data.v) < 1e-3


def test_driving_down_the_shore_ends_afloat_with_the_units_as_thrusters(desc):
    """Land -> water through the partial-submersion range: finite, rolls down the ramp, floats."""
    plant = Plant(PlantModel.from_description(desc, np.random.default_rng(4)), make_world(), domain="drive")
    plant.data.q[0] = -0.5
    run(plant, hold(plant, motor=np.full(6, 0.3)), 3.5)
    assert np.all(np.isfinite(plant.data.q)) and np.all(np.isfinite(plant.data.v))
    assert plant.position_ned()[0] > 0.667  # past the waterline on the ramp
    assert plant.data.submerged_fraction > 0.5
    assert np.any(plant.data.role == DriveRole.THRUSTER)

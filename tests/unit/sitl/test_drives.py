"""Drive units: bevel servo (rate, shortest way), motor lag, roles, medium-scaled thrust and torque."""

import numpy as np
import pytest

from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.domains import DriveRole as R
from autopilot.vehicle.loader import load_description
from sitl.drives import BevelServo, DriveUnits, JointMotors, MotorLag


@pytest.fixture(scope="module")
def units():
    return DriveUnits.from_description(load_description().drives)


def test_servo_turns_the_shortest_way_at_its_rate_limit():
    servo = BevelServo(rate_rad_s=2.0)
    beta = np.deg2rad(np.array([170.0, 0.0, 10.0]))
    cmd = np.deg2rad(np.array([-170.0, 90.0, 10.5]))
    nxt = servo.step(beta, cmd, 0.01)
    np.testing.assert_allclose(wrap_angle(nxt - beta), [0.02, 0.02, np.deg2rad(0.5)], atol=1e-12)
    for _ in range(100):
        beta = servo.step(beta, cmd, 0.01)
    np.testing.assert_allclose(wrap_angle(beta - cmd), 0.0, atol=1e-12)
    assert np.all(beta >= -np.pi) and np.all(beta < np.pi)


def test_motor_lag_reaches_63_percent_after_one_time_constant():
    motor = MotorLag(time_constant_s=0.02)
    speed = np.zeros(2)
    for _ in range(10):
        speed = motor.step(speed, np.array([500.0, 2000.0]), np.array([1000.0, 1000.0]), 0.002)
    np.testing.assert_allclose(speed, [500.0 * (1 - np.exp(-1)), 1000.0 * (1 - np.exp(-1))], rtol=1e-12)


def test_roles_follow_servo_state_bevel_and_submersion(units):
    beta = np.array([0.0, np.pi, np.pi, 1.0, 1.0, -np.pi])
    cmd = beta.copy()
    cmd[3] = 2.0
    submerged = np.array([0.0, 0.0, 0.9, 0.0, 0.6, 0.1])
    roles = units.roles(beta, cmd, submerged)
    assert list(roles) == [R.ROTOR, R.WHEEL, R.THRUSTER, R.TRANSITION, R.THRUSTER, R.WHEEL]


def test_speed_setpoints_by_role(units):
    d = units.drives
    roles = np.array([R.ROTOR, R.ROTOR, R.THRUSTER, R.WHEEL, R.TRANSITION, R.THRUSTER])
    u = np.array([0.5, -0.5, -0.5, -0.5, 0.9, 1.0])
    np.testing.assert_allclose(units.speed_setpoints(u, roles), [
        0.5 * d.rotor_max_speed_rad_s, 0.0, -0.5 * d.water_max_speed_rad_s, -0.5 * d.wheel_max_speed_rad_s, 0.0,
        d.water_max_speed_rad_s])


def test_thrust_and_drag_torque_scale_with_the_medium(units):
    d = units.drives
    beta = np.zeros(6)
    roles = np.full(6, R.ROTOR)
    speed = np.full(6, 300.0)
    still = np.zeros(6)
    air = units.loads(units.axes_frd(beta), speed, roles, np.zeros(6), still, np.zeros(3))
    water = units.loads(units.axes_frd(beta), speed, roles, np.ones(6), still, np.zeros(3))
    half = units.loads(units.axes_frd(beta), speed, roles, np.full(6, 0.5), still, np.zeros(3))
    np.testing.assert_allclose(air.thrust_n, d.rotor_thrust_coefficient * 300.0**2)
    np.testing.assert_allclose(water.thrust_n, d.water_thrust_coefficient * 300.0**2)
    np.testing.assert_allclose(half.thrust_n, 0.5 * (air.thrust_n + water.thrust_n))
    # all axes up (-z FRD): total force -6 T e_z, reaction torques cancel by alternating spin
    np.testing.assert_allclose(air.wrench_body, [0, 0, -6 * air.thrust_n[0], 0, 0, 0], atol=1e-12)
    one = np.zeros(6)
    one[0] = 300.0
    single = units.loads(units.axes_frd(beta), one, roles, np.zeros(6), still, np.zeros(3))
    torque_z = -d.rotor_moment_constant_m * air.thrust_n[0] * units.spin[0]
    assert single.wrench_body[5] == pytest.approx(torque_z)
    single_water = units.loads(units.axes_frd(beta), one, roles, np.ones(6), still, np.zeros(3))
    water_torque_z = -d.water_moment_constant_m * water.thrust_n[0] * units.spin[0]
    assert single_water.wrench_body[5] == pytest.approx(water_torque_z)


def test_rotor_drag_opposes_the_airspeed_across_the_axis(units):
    d = units.drives
    loads = units.loads(units.axes_frd(np.zeros(6)), np.full(6, 500.0), np.full(6, R.ROTOR), np.zeros(6),
                        np.array([2.0, 0, 0, 0, 0, 0]), np.zeros(3))
    assert loads.wrench_body[0] == pytest.approx(-6 * 500.0 * d.rotor_drag_coefficient * 2.0)
    windy = units.loads(units.axes_frd(np.zeros(6)), np.full(6, 500.0), np.full(6, R.ROTOR), np.zeros(6),
                        np.array([2.0, 0, 0, 0, 0, 0]), np.array([2.0, 0, 0]))
    assert windy.wrench_body[0] == pytest.approx(0.0, abs=1e-12)


def test_wheel_role_makes_no_thrust(units):
    axes = units.axes_frd(np.full(6, np.pi))
    loads = units.loads(axes, np.full(6, 20.0), np.full(6, R.WHEEL), np.zeros(6), np.zeros(6), np.zeros(3))
    np.testing.assert_array_equal(loads.thrust_n, 0.0)


def test_joint_motors_clamp_add_friction_and_stop_at_the_limits():
    joints = JointMotors(np.full(2, 2.0), np.array([0.1, 0.2]), np.array([-1.0, -1.0]), np.array([1.0, 1.0]),
                         20.0, 0.5)
    np.testing.assert_allclose(joints.clamp(np.array([5.0, -5.0])), [2.0, -2.0])
    np.testing.assert_allclose(joints.joint_torques(np.zeros(2), np.array([1.0, -1.0]), np.zeros(2)), [-0.1, 0.2])
    tau = joints.joint_torques(np.array([1.1, -1.2]), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(tau, [-2.0, 4.0])


def _contact_reference(contact, frames, rot, pos, twist, wheel_speed, world):
    """Wrench, normal forces, wheel torques and mask unit by unit from the formulas of sitl/contact.py's docstring."""
    d, k = contact.drives, contact.params
    r_w, e_z = d.wheel_radius_m, np.array([0.0, 0.0, 1.0])
    w = rot @ twist[3:]
    force, moment, normal, torque, mask = np.zeros(3), np.zeros(3), np.zeros(6), np.zeros(6), 0
    for i in range(6):
        lever = rot @ contact.positions_m[i]
        hub = pos + lever
        pen = hub[2] + r_w - world.ground_height_ned(hub[0])
        if pen <= 0.0:
            continue
        v_hub = rot @ twist[:3] + np.cross(w, lever)
        v_c = v_hub + np.cross(w, r_w * e_z)
        n, e_roll, e_lat = frames.axes[i]
        big_n = max(k.stiffness_n_m * pen * frames.cos_slope[i] - k.damping_n_s_m * (n @ v_c), 0.0)
        if frames.wheel[i]:
            f_long = -min(d.longitudinal_friction * big_n, d.wheel_max_torque_n_m / r_w) * np.tanh(
                (e_roll @ v_hub - wheel_speed[i] * r_w) / k.slip_velocity_m_s)
            f_roll = d.rolling_resistance * big_n * np.tanh((e_roll @ v_hub) / k.lateral_velocity_m_s)
            f_c = big_n * n - d.lateral_friction * big_n * np.tanh((e_lat @ v_c) / k.lateral_velocity_m_s) * e_lat
            f_hub = (f_long - f_roll) * e_roll
            torque[i] = r_w * f_long
        else:
            v_t = (e_roll @ v_c) * e_roll + (e_lat @ v_c) * e_lat
            speed = np.linalg.norm(v_t)
            f_c = big_n * n - d.longitudinal_friction * big_n * np.tanh(speed / k.foot_velocity_m_s) * v_t / speed
            f_hub = np.zeros(3)
        force += f_c + f_hub
        moment += np.cross(lever + r_w * e_z, f_c) + np.cross(lever, f_hub)
        normal[i] = big_n
        mask |= int(big_n > 0.0) << i
    return np.concatenate([rot.T @ force, rot.T @ moment]), normal, torque, mask


def test_contact_of_mixed_wheels_and_feet_on_the_ramp_matches_the_per_unit_formulas(units):
    """Partial contact on the slope, tilted and moving: the batched narrow phase equals the unit-by-unit formulas."""
    import pinocchio as pin

    from sitl.contact import GroundContact
    from sitl.model import ContactParameters
    from sitl.world import make_world

    world = make_world("amphibious")  # ramp at x in [0, 4] m
    contact = GroundContact(units.drives, ContactParameters(), units.positions_m)
    beta = np.array([np.pi, 0.3, np.pi, 0.0, np.pi, 1.0])
    roles = np.array([R.WHEEL, R.ROTOR, R.WHEEL, R.TRANSITION, R.WHEEL, R.ROTOR])
    rot = pin.rpy.rpyToMatrix(0.05, -0.5, 0.3)
    pos = np.array([2.0, 0.4, 0.0])
    hubs = pos + units.positions_m @ rot.T
    pos[2] = np.mean(world.ground_height_ned(hubs[:, 0]) - hubs[:, 2]) - units.drives.wheel_radius_m + 0.003
    frames = contact.frames(rot, pos, units.axes_frd(beta), roles, world)
    np.testing.assert_allclose(np.einsum("ijk,ilk->ijl", frames.axes, frames.axes), np.tile(np.eye(3), (6, 1, 1)),
                               atol=1e-12)  # orthonormal contact frames
    twist = np.array([0.4, -0.1, 0.02, 0.1, -0.2, 0.3])
    wheel_speed = np.array([3.0, 100.0, -2.0, 0.0, 5.0, 50.0])
    got = contact.evaluate(frames, rot, pos, twist, wheel_speed, world)
    wrench, normal, torque, mask = _contact_reference(contact, frames, rot, pos, twist, wheel_speed, world)
    assert 0 < mask < 63 and got.mask == mask
    np.testing.assert_allclose(got.normal_force_n, normal, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(got.wheel_torque_n_m, torque, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(got.wrench_body, wrench, rtol=1e-12, atol=1e-9)

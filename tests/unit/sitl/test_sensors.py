"""Sensor models against theory: specific force, field rotation, ISA / hydrostatic pressure, flat-earth GPS,
encoder quantisation, noise statistics and seeded determinism (real PlantData snapshots, no plant)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S, DEFAULT_HOME
from mav_bridge.hil import GeodeticOrigin
from sitl.model import PlantData
from sitl.sensors import NoiseBlock, SensorParams, SensorSuite
from sitl.sensors.baro import BaroParams, isa_altitude_m, isa_pressure_pa, read_baro, true_pressure_pa
from sitl.sensors.encoders import EncoderParams, _quantise, quantise, read_drives, read_joints
from sitl.sensors.gps import GpsParams, read_gps
from sitl.sensors.imu import ImuParams, ImuState, read_imu, rotation_body_to_ned
from sitl.sensors.mag import MagParams, read_mag
from sitl.world import make_world

G = 9.81
DT = DEFAULT_CONTROL_PERIOD_S
HOME = GeodeticOrigin(*DEFAULT_HOME)


def snapshot(p_ned=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), v_body=(0.0, 0.0, 0.0), w_body=(0.0, 0.0, 0.0),
             accel_body=(0.0, 0.0, 0.0)) -> PlantData:
    roll, pitch, yaw = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2),
                              math.cos(yaw / 2), math.sin(yaw / 2))
    quat_xyzw = [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
                 cr * cp * cy + sr * sp * sy]
    data = PlantData()
    data.q[:3], data.q[3:7] = p_ned, quat_xyzw
    data.v[:3], data.v[3:6] = v_body, w_body
    data.accel_body = np.array(accel_body, dtype=float)
    return data


def noiseless_imu() -> ImuParams:
    return ImuParams(gravity_m_s2=G, accel_noise_density=0.0, accel_bias_random_walk=0.0, accel_turn_on_bias_sigma=0.0,
                     gyro_noise_density=0.0, gyro_bias_random_walk=0.0, gyro_turn_on_bias_sigma=0.0)


def test_rotation_matches_roll_pitch_yaw():
    rot = rotation_body_to_ned(snapshot(rpy=(0.0, 0.0, math.pi / 2)).q[3:7])
    np.testing.assert_allclose(rot @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)  # nose points east
    rot = rotation_body_to_ned(snapshot(rpy=(0.3, -0.2, 1.0)).q[3:7])
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("rpy, accel, expected", [
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, -G)),  # at rest, level: -g on z
    ((math.pi / 2, 0.0, 0.3), (0.0, 0.0, 0.0), (0.0, -G, 0.0)),  # rolled right 90 deg: -g on y
    ((0.0, math.pi / 2, 0.0), (0.0, 0.0, 0.0), (G, 0.0, 0.0)),  # nose up 90 deg: +g on x
    ((0.0, 0.0, 0.0), (1.5, 0.0, -G), (1.5, 0.0, -2 * G)),  # accelerating forward and up
])
def test_imu_specific_force(rpy, accel, expected):
    params = noiseless_imu()
    rng = np.random.default_rng(0)
    reading = read_imu(snapshot(rpy=rpy, accel_body=accel, w_body=(0.1, -0.2, 0.3)), params,
                       ImuState.initial(params, rng), DT, rng)
    np.testing.assert_allclose(reading.accel_frd, expected, atol=1e-9)
    np.testing.assert_allclose(reading.gyro_frd, [0.1, -0.2, 0.3], atol=1e-12)


def test_imu_white_noise_matches_density():
    params = ImuParams(gravity_m_s2=G, accel_bias_random_walk=0.0, gyro_bias_random_walk=0.0)
    rng = np.random.default_rng(1)
    state = ImuState.initial(params, rng)
    data = snapshot()
    samples = np.array([np.r_[r.accel_frd, r.gyro_frd] for r in (read_imu(data, params, state, DT, rng)
                                                                  for _ in range(4000))])
    std = samples.std(axis=0)
    np.testing.assert_allclose(std[:3], params.accel_noise_density / math.sqrt(DT), rtol=0.06)
    np.testing.assert_allclose(std[3:], params.gyro_noise_density / math.sqrt(DT), rtol=0.06)
    np.testing.assert_allclose(samples[:, :3].mean(axis=0), [0.0, 0.0, -G] + state.accel_bias, atol=3e-3)


def test_imu_bias_drift_grows_like_a_random_walk():
    """Gauss-Markov bias from zero: std after t << tau is sigma_b sqrt(t) (sigma_b^2 tau/2 (1 - e^-2t/tau))."""
    params = ImuParams(gravity_m_s2=G, accel_noise_density=0.0, gyro_noise_density=0.0, accel_turn_on_bias_sigma=0.0,
                       gyro_turn_on_bias_sigma=0.0)
    rng = np.random.default_rng(2)
    n_runs, n_steps = 120, 500
    t = n_steps * DT
    final = []
    data = snapshot()
    for _ in range(n_runs):
        state = ImuState.initial(params, rng)
        for _ in range(n_steps):
            read_imu(data, params, state, DT, rng)
        final.append(np.r_[state.accel_bias, state.gyro_bias])
    final = np.array(final)
    tau_a, tau_g = params.accel_bias_correlation_time_s, params.gyro_bias_correlation_time_s
    expect_a = params.accel_bias_random_walk * math.sqrt(tau_a / 2 * (1 - math.exp(-2 * t / tau_a)))
    expect_g = params.gyro_bias_random_walk * math.sqrt(tau_g / 2 * (1 - math.exp(-2 * t / tau_g)))
    assert final[:, :3].std() == pytest.approx(expect_a, rel=0.15)
    assert final[:, 3:].std() == pytest.approx(expect_g, rel=0.15)


def test_mag_rotates_the_earth_field_into_the_body():
    params = MagParams(noise_sigma_gauss=0.0)
    field = np.array(params.field_ned_gauss)
    level_east = read_mag(snapshot(rpy=(0.0, 0.0, math.pi / 2)), params, np.random.default_rng(0))
    np.testing.assert_allclose(level_east, [field[1], -field[0], field[2]], atol=1e-12)  # facing east
    tilted = read_mag(snapshot(rpy=(0.4, -0.3, 2.0)), params, np.random.default_rng(0))
    assert np.linalg.norm(tilted) == pytest.approx(np.linalg.norm(field), rel=1e-12)


def test_baro_isa_in_air_and_hydrostatic_in_water():
    params = BaroParams(home_alt_m=488.0, water_surface_z=0.5, water_density_kg_m3=1000.0, gravity_m_s2=G,
                        pressure_noise_sigma_pa=0.0, temperature_noise_sigma_c=0.0)
    rng = np.random.default_rng(0)
    assert isa_pressure_pa(0.0) == pytest.approx(101325.0)
    assert isa_pressure_pa(488.0) == pytest.approx(95_500.0, abs=100.0)  # ISA table: 95.46 kPa at 488 m
    air = read_baro(snapshot(p_ned=(0, 0, -10.0)), params, rng)
    assert air.pressure_alt_m == pytest.approx(498.0, abs=1e-6)
    assert air.temperature_c == pytest.approx(15.0 - 0.0065 * 498.0)
    surface = true_pressure_pa(0.5, params)
    deep = read_baro(snapshot(p_ned=(6, 0, 2.5)), params, rng)
    assert deep.abs_pressure_pa - surface == pytest.approx(1000.0 * G * 2.0, rel=1e-12)
    assert deep.pressure_alt_m < 488.0 - 0.5 - 100.0  # 2 m of water = ~170 m of air
    assert isa_altitude_m(isa_pressure_pa(1234.0)) == pytest.approx(1234.0, abs=1e-6)
    # continuous across the surface
    assert true_pressure_pa(0.5 - 1e-9, params) == pytest.approx(true_pressure_pa(0.5 + 1e-9, params), abs=1e-3)


def test_gps_position_velocity_and_loss_under_water():
    params = GpsParams(origin=HOME, water_surface_z=0.5, horizontal_sigma_m=0.0, vertical_sigma_m=0.0,
                       velocity_sigma_m_s=0.0)
    data = snapshot(p_ned=(120.0, -45.0, -30.0), rpy=(0.0, 0.0, math.pi / 2), v_body=(2.0, 0.0, 0.5))
    fix = read_gps(data, params, np.random.default_rng(0))
    assert fix.has_fix and fix.fix_type == 6  # RTK fixed
    np.testing.assert_allclose(HOME.to_ned(fix.lat_deg, fix.lon_deg, fix.alt_m), [120.0, -45.0, -30.0], atol=1e-6)
    assert fix.lat_deg > HOME.lat_deg and fix.lon_deg < HOME.lon_deg and fix.alt_m == pytest.approx(518.0)
    np.testing.assert_allclose(fix.vel_ned_m_s, [0.0, 2.0, 0.5], atol=1e-12)  # facing east
    lost = read_gps(snapshot(p_ned=(6.0, 0.0, 0.6)), params, np.random.default_rng(0))
    assert lost.fix_type == 0 and not lost.has_fix and lost.satellites == 0


def test_gps_noise_has_the_configured_sigma():
    params = GpsParams(origin=HOME, horizontal_sigma_m=0.2, vertical_sigma_m=0.3, velocity_sigma_m_s=0.05)
    rng = np.random.default_rng(3)
    data = snapshot()
    fixes = [read_gps(data, params, rng) for _ in range(3000)]
    ned = np.array([HOME.to_ned(f.lat_deg, f.lon_deg, f.alt_m) for f in fixes])
    np.testing.assert_allclose(ned.std(axis=0), [0.2, 0.2, 0.3], rtol=0.07)
    np.testing.assert_allclose(np.array([f.vel_ned_m_s for f in fixes]).std(axis=0), 0.05, rtol=0.07)


def test_encoders_quantise_and_wrap():
    params = EncoderParams(joint_noise_sigma_rad=0.0, joint_rate_noise_sigma_rad_s=0.0, bevel_noise_sigma_rad=0.0)
    data = snapshot()
    data.q[7:13] = [0.1, -0.2, 0.3, 1.0, -1.5, 3.0]
    data.v[6:12] = [0.5, 0, 0, 0, 0, -0.5]
    data.beta = np.array([np.pi, -np.pi, 0.0, 1.0471975511965976, -1.0, 3 * np.pi / 2])
    joints = read_joints(data, params, np.random.default_rng(0))
    counts = joints.position_rad / params.joint_resolution_rad
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    np.testing.assert_allclose(joints.position_rad, data.q[7:13], atol=params.joint_resolution_rad / 2 + 1e-12)
    np.testing.assert_allclose(joints.velocity_rad_s, data.v[6:12])
    drives = read_drives(data, params, np.random.default_rng(0))
    assert np.all(drives.bevel_rad >= -np.pi) and np.all(drives.bevel_rad < np.pi)
    err = (drives.bevel_rad - data.beta + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(err)) <= params.bevel_resolution_rad / 2 + 1e-12


def _frames(seed: int, n: int, truth_link: bool = True):
    world = make_world("amphibious")
    params = SensorParams.for_world(HOME, world.water_surface_z, G, 1000.0, truth_link=truth_link)
    suite = SensorSuite(params, world, np.random.default_rng(seed))
    data = snapshot(p_ned=(-6.0, 0.0, -0.1))
    return [suite.read(data, k, k * 8000, DT) for k in range(n)]


def test_suite_is_seeded_and_sends_gps_every_twelfth_step():
    a, b, c = _frames(7, 25), _frames(7, 25), _frames(8, 25)
    assert [f.gps is not None for f in a] == [k % 12 == 0 for k in range(25)]  # 10.4 Hz at 125 Hz
    for fa, fb in zip(a, b):
        np.testing.assert_array_equal(fa.imu.accel_frd, fb.imu.accel_frd)
        np.testing.assert_array_equal(fa.joints.position_rad, fb.joints.position_rad)
        assert fa.imu.abs_pressure_pa == fb.imu.abs_pressure_pa
    assert not np.array_equal(a[3].imu.accel_frd, c[3].imu.accel_frd)
    truth = a[0].truth
    np.testing.assert_allclose(truth.quat_wxyz, [1, 0, 0, 0])
    np.testing.assert_allclose(truth.specific_force_frd, [0, 0, -G])


def test_default_suite_sends_no_ground_truth():
    frame = _frames(7, 1, truth_link=False)[0]
    assert frame.truth is None and frame.odometry is None and frame.contact is None
    assert np.all(np.isnan(frame.drives.thrust_n))  # thrust is not measured
    with_truth = _frames(7, 1)[0]
    assert with_truth.odometry is not None and with_truth.contact is not None
    assert np.all(np.isfinite(with_truth.drives.thrust_n))


def test_noise_block_is_the_per_step_stream():
    """The every-step sensors' noise drawn ahead in blocks is the stream per-step draws give (across blocks)."""
    block, plain = NoiseBlock(np.random.default_rng(9), 12, rows=5), np.random.default_rng(9)
    for _ in range(12):
        assert block.next() == plain.standard_normal(12).tolist()


def test_encoder_float_quantisation_is_numpys_including_signed_zeros_and_nan():
    res = EncoderParams().joint_resolution_rad
    x = np.r_[np.random.default_rng(0).normal(0.0, 2e-3, 4000),
              np.array([-0.3, 0.3, -0.5, 0.5, 1.5, -1.5, 2.5, -0.0, 0.0]) * res]
    got, want = np.array(_quantise(x.tolist(), res)), quantise(x, res)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
    with_nan = _quantise([math.nan, 0.7 * res], res)
    assert math.isnan(with_nan[0]) and with_nan[1] == res


def test_readers_take_pre_drawn_noise_as_their_own_draws():
    data = snapshot(rpy=(0.3, -0.2, 1.0), accel_body=(0.5, -0.1, 0.2), w_body=(0.1, 0.2, -0.3))
    data.q[7:13], data.beta = [0.1, -0.2, 0.3, 1.0, -1.5, 3.0], np.linspace(-3.0, 3.0, 6)
    params = SensorParams()
    for read, n in ((lambda rng, noise=None: read_mag(data, params.mag, rng, noise=noise), 3),
                    (lambda rng, noise=None: read_joints(data, params.encoders, rng, noise=noise).position_rad, 18),
                    (lambda rng, noise=None: read_drives(data, params.encoders, rng, noise=noise).bevel_rad, 6),
                    (lambda rng, noise=None: read_imu(data, params.imu, ImuState(np.full(3, 0.01), np.full(3, 1e-3)),
                                                      DT, rng, noise=noise).accel_frd, 12)):
        drawn = read(np.random.default_rng(4))
        np.testing.assert_array_equal(read(None, np.random.default_rng(4).standard_normal(n).tolist()), drawn)

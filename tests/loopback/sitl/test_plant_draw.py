"""Issue 11 item 7: the plant's drawn factors and disturbance reach the plant process and its plant_draw.json.

`avvms sitl --log-dir` writes the draw; the same seed built in process gives the same draw, and that draw is what
the plant integrates with (per-unit drive constants, the body's centre of mass in the pinocchio model, the tyre and
ground, the sensor biases) and the wind the plant process applies each step (read back over the truth link's
airspeed)."""

from __future__ import annotations

import json

import numpy as np

from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S, DEFAULT_HOME
from sitl.model import DRAW_LOG_NAME, UNIT_SPREADS, ContactParameters
from sitl.stepper import PlantConfig, build_stepper
from tests.loopback.sitl.test_hil_domains import DRIVES, hold_arm
from tests.support.processes import LockstepClient

SEED = 4
CURRENT = (0.35, 0.1, 0.0)
DISTURBANCE = ("--uncertainty", "full", "--wind-gusts", "light", "--wind-steady-max", "2",
               "--current-variation", "0.15")


def test_the_new_drawn_factors_reach_the_plant_and_its_draw_record(sitl, tmp_path):
    log_dir = tmp_path / "plant"
    proc = sitl("--truth-link", "--seed", str(SEED), "--current", ",".join(map(str, CURRENT)), *DISTURBANCE,
                "--log-dir", str(log_dir))
    client = LockstepClient(proc.port)
    drive = DRIVES.bevel_for_domain("drive")
    client.run(250, lambda f: (np.zeros(6), drive, hold_arm(f)))  # 2 s at rest on the plateau
    client.close()
    record = json.loads((log_dir / DRAW_LOG_NAME).read_text())

    stepper, nominal = build_stepper(PlantConfig(home=DEFAULT_HOME, seed=SEED, current_ned_m_s=CURRENT,
                                                 uncertainty="full", wind_gusts="light", wind_steady_max_m_s=2.0,
                                                 current_variation=0.15))
    model, plant = stepper.plant.model, stepper.plant
    factors = record["factors"]
    assert factors == {name: list(values) for name, values in model.perturbation.items()}
    for name, spread in UNIT_SPREADS.items():  # the per-unit constants the drive kernel integrates with
        want = getattr(nominal.drives, name) * np.array(factors["unit_" + name])
        assert np.all(np.abs(np.array(factors["unit_" + name]) - 1.0) <= spread) and np.ptp(want) > 0.0
        np.testing.assert_array_equal(getattr(plant.units.coefficients, name), want)
    np.testing.assert_array_equal(plant._drive_constants[4], plant.units.coefficients.packed())
    body = model.pin_model.inertias[1]  # the true body: drawn mass, drawn centre of mass off the frame origin
    np.testing.assert_array_equal(body.lever, factors["body_com_offset_m"])
    assert body.mass == model.description.body.mass_kg and 0.0 < np.abs(body.lever).max() <= 0.005
    contact, _, _ = plant.contact.kernel_constants()  # stiffness, damping, μ_x, μ_l, f_r, ...
    nominal_contact, drives = ContactParameters(), nominal.drives
    np.testing.assert_allclose(contact[:5], [
        nominal_contact.stiffness_n_m * factors["contact_stiffness"][0],
        nominal_contact.damping_n_s_m * factors["contact_damping"][0],
        drives.longitudinal_friction * factors["tyre_longitudinal_friction"][0],
        drives.lateral_friction * factors["tyre_lateral_friction"][0],
        drives.rolling_resistance * factors["tyre_rolling_resistance"][0]], rtol=1e-15)
    sensors = stepper.suite.params
    assert sensors.mag.hard_iron_gauss == tuple(factors["mag_hard_iron_gauss"])
    assert sensors.dvl.velocity_scale == factors["dvl_velocity_scale"][0]
    assert sensors.encoders.joint_offset_rad == tuple(factors["joint_encoder_offset_rad"])

    disturbance = record["disturbance"]
    assert disturbance == json.loads(json.dumps(stepper.disturbance.record()))
    assert disturbance["wind_gusts"] == "light" and disturbance["wind_steady_max_m_s"] == 2.0
    direction, fraction = factors["wind_steady_direction_rad"][0], factors["wind_steady_speed_fraction"][0]
    np.testing.assert_allclose(disturbance["steady_wind_ned_m_s"],
                               2.0 * fraction * np.array([np.cos(direction), np.sin(direction), 0.0]), atol=1e-15)
    assert record["wind_ned_m_s"] == [0.0, 0.0, 0.0] and record["current_ned_m_s"] == list(CURRENT)

    # the wind of every step in the plant process: airspeed = |v_ned - wind| (both sent in cm/s)
    world, winds = plant.world, []
    for _ in range(len(client.steps) + 1):
        winds.append(world.wind_velocity_ned.copy())
        stepper.disturbance.advance(world)
    period_us = round(DEFAULT_CONTROL_PERIOD_S * 1e6)
    airspeed = np.array([f.truth.airspeed_m_s for f in client.steps])
    expected = np.array([np.linalg.norm(f.truth.vel_ned_m_s - winds[f.time_usec // period_us])
                         for f in client.steps])
    assert np.abs(airspeed - expected).max() < 0.01  # measured 0.005 (cm/s quantisation)
    assert np.ptp(airspeed) > 0.4  # the gusts change it within the 2 s: measured 0.8 m/s


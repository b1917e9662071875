"""The plant's disturbance (sitl.disturbance) against the continuous models it discretises (docs/models.md §6), and
the seeded draw (sitl.model, docs/parameters.md §5): deterministic per seed, today's factors unchanged by the new
draws."""

import numpy as np
import pytest

from autopilot.vehicle.loader import load_description
from mav_bridge.defaults import DEFAULT_HOME
from sitl.disturbance import (
    CURRENT_TIME_CONSTANT_S,
    GUST_W20_M_S,
    Disturbance,
    DisturbanceSettings,
    ShapingFilter,
    dryden_scales,
    dryden_second_order,
    first_order,
)
from sitl.model import PlantModel, _perturb
from sitl.stepper import PlantConfig, build_stepper
from sitl.world import make_world

DT_S = 0.008


def _first_order_correlation(tau_s: np.ndarray, t_s: float) -> np.ndarray:
    return np.exp(-np.abs(tau_s) / t_s)


def _dryden_correlation(tau_s: np.ndarray, t_s: float) -> np.ndarray:
    """Dryden lateral / vertical autocorrelation over σ²: (1 - |τ| / (2 T)) e^{-|τ|/T} (docs/models.md (6.2))."""
    return (1.0 - np.abs(tau_s) / (2.0 * t_s)) * np.exp(-np.abs(tau_s) / t_s)


@pytest.mark.parametrize("shape, correlation", [(first_order, _first_order_correlation),
                                                (dryden_second_order, _dryden_correlation)])
def test_the_discrete_filter_has_the_continuous_models_covariance_at_every_lag(shape, correlation):
    """Exact discretisation: C Φ^k P∞ Cᵀ of the sampled filter = σ² ρ(k dt) of the continuous model."""
    sigma, t_s = 1.3, 0.7
    a, b, c = shape(sigma, t_s)
    filt = ShapingFilter(a, b, c, DT_S, np.random.default_rng(0))
    from scipy.linalg import solve_continuous_lyapunov

    p = solve_continuous_lyapunov(a, -b @ b.T)
    lags = np.arange(0, 600, 7)
    got = np.array([(c @ np.linalg.matrix_power(filt.phi, k) @ p @ c.T).item() for k in lags])
    np.testing.assert_allclose(got, sigma**2 * correlation(lags * DT_S, t_s), rtol=1e-9, atol=1e-12)


def _sample_correlation(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(x[:-lag] @ x[lag:] / (x @ x))


def test_sampled_dryden_gusts_and_current_variation_match_theory_over_a_long_seeded_run():
    """Light gusts in a 5 m/s steady north wind and a 0.3 m/s current with 20 % variation, 2^18 periods (35 min):
    the sampled variances and the correlations at one correlation time T = L / V (u: e^{-1}; v, w: e^{-1} / 2;
    current: e^{-1} at its time constant) are the continuous model's within their sampling error."""
    settings = DisturbanceSettings("light", 0.0, 0.2)
    dist = Disturbance(settings, np.array([5.0, 0.0, 0.0]), np.array([0.3, 0.0, 0.0]), DT_S,
                       np.random.default_rng(11))
    n = 2**18
    samples = np.empty((n, 5))
    for k in range(n):
        samples[k] = dist.filter.output().ravel()
        dist.filter.advance()
    sigma, length = dryden_scales(GUST_W20_M_S["light"])
    np.testing.assert_allclose(dist.gust_sigma_m_s, sigma)
    assert 1.4 < sigma[0] < 1.6 and 0.75 < sigma[2] < 0.8  # MIL-HDBK-1797 light at 10 ft: σ_u 1.51, σ_w 0.77 m/s
    times = length / 5.0
    std = samples.std(axis=0)
    np.testing.assert_allclose(std[:3], sigma, rtol=0.05)  # measured within 2 %
    np.testing.assert_allclose(std[3:], 0.2 * 0.3, rtol=0.12)  # measured within 7 %
    for axis, (t_s, want) in enumerate(zip(times, (np.exp(-1.0), 0.5 * np.exp(-1.0), 0.5 * np.exp(-1.0)))):
        assert abs(_sample_correlation(samples[:, axis], round(t_s / DT_S)) - want) < 0.05  # measured <= 0.03
    for axis in (3, 4):
        got = _sample_correlation(samples[:, axis], round(CURRENT_TIME_CONSTANT_S / DT_S))
        assert abs(got - np.exp(-1.0)) < 0.07  # measured <= 0.04


def test_no_gusts_and_no_variation_leave_the_steady_wind_and_current():
    dist = Disturbance(DisturbanceSettings("none", 0.0, 0.0), np.array([1.0, 2.0, 0.0]), np.array([0.3, 0.1, 0.0]),
                       DT_S, np.random.default_rng(1))
    world = make_world("amphibious")
    for _ in range(50):
        dist.advance(world)
    np.testing.assert_array_equal(world.wind_velocity_ned, [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(world.current_velocity_ned, [0.3, 0.1, 0.0])


def test_one_seed_draws_the_same_plant_and_disturbance_and_keeps_todays_factors():
    """Two draws with one seed are equal (factors, per-unit constants, sensor biases, the wind and current sequence);
    the factors drawn before this issue's come first and are `_perturb`'s values for the seed."""
    desc = load_description()
    a, b = (PlantModel.from_description(desc, np.random.default_rng(5).spawn(1)[0]) for _ in range(2))
    assert a.perturbation.keys() == b.perturbation.keys()
    for name, values in a.perturbation.items():
        np.testing.assert_array_equal(values, b.perturbation[name])
    assert a.sensor_biases == b.sensor_biases and a.wind_draw == b.wind_draw
    np.testing.assert_array_equal(a.units.packed(), b.units.packed())
    _, _, today = _perturb(desc, np.random.default_rng(5).spawn(1)[0])
    assert list(a.perturbation)[:len(today)] == list(today)
    for name, values in today.items():
        np.testing.assert_array_equal(a.perturbation[name], np.atleast_1d(values))

    config = PlantConfig(home=DEFAULT_HOME, seed=5, current_ned_m_s=(0.35, 0.1, 0.0), uncertainty="full",
                         wind_gusts="light", wind_steady_max_m_s=2.0, current_variation=0.15)
    runs = []
    for _ in range(2):
        stepper, _ = build_stepper(config)
        world, winds = stepper.plant.world, []
        for _ in range(100):
            stepper.disturbance.advance(world)
            winds.append(np.r_[world.wind_velocity_ned, world.current_velocity_ned])
        runs.append(np.array(winds))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0][:, :3].std(axis=0).min() > 0.0 and runs[0][:, 3:5].std(axis=0).min() > 0.0


def test_the_paper_level_draws_the_papers_parameters_only():
    """`--uncertainty paper` (avvms sitl's default, the paper scenario): the parametric draws of the paper's claim,
    the same values as the full level's first draws for the seed; nominal drive units, centre of mass, ground and
    sensors; no disturbance even when its flags are set."""
    stepper, desc = build_stepper(PlantConfig(home=DEFAULT_HOME, seed=5, current_ned_m_s=(0.35, 0.1, 0.0),
                                              wind_gusts="light", wind_steady_max_m_s=2.0, current_variation=0.15))
    model = stepper.plant.model
    _, _, today = _perturb(desc, np.random.default_rng(5).spawn(3)[0])
    assert model.uncertainty == "paper" and list(model.perturbation) == list(today)
    for name, values in today.items():
        np.testing.assert_array_equal(model.perturbation[name], np.atleast_1d(values))
    assert stepper.disturbance is None and model.wind_draw is None
    np.testing.assert_array_equal(model.units.packed(), PlantModel.from_description(desc, perturb=False).units.packed())
    np.testing.assert_array_equal(model.pin_model.inertias[1].lever, np.zeros(3))
    assert stepper.suite.params.mag.hard_iron_gauss == (0.0, 0.0, 0.0)
    np.testing.assert_array_equal(stepper.plant.world.current_velocity_ned, [0.35, 0.1, 0.0])
    with pytest.raises(ValueError, match="uncertainty"):
        PlantModel.from_description(desc, np.random.default_rng(5), uncertainty="some")


def test_no_perturb_draws_nothing():
    stepper, desc = build_stepper(PlantConfig(home=DEFAULT_HOME, seed=5, perturb=False,
                                              current_ned_m_s=(0.35, 0.1, 0.0)))
    model = stepper.plant.model
    assert stepper.disturbance is None and model.perturbation == {} and model.wind_draw is None
    assert stepper.suite.params.mag.hard_iron_gauss == (0.0, 0.0, 0.0)
    np.testing.assert_array_equal(model.units.rotor_thrust_coefficient, desc.drives.rotor_thrust_coefficient)
    np.testing.assert_array_equal(model.pin_model.inertias[1].lever, np.zeros(3))
    np.testing.assert_array_equal(stepper.plant.world.current_velocity_ned, [0.35, 0.1, 0.0])


def test_mean_wind_gusts_take_the_steady_winds_intensity():
    """`mean-wind`: W20 = |steady wind| (2.5 m/s here), so σ_w = 0.25 m/s and σ_u = σ_v = σ_w / 0.185^0.4."""
    dist = Disturbance(DisturbanceSettings("mean-wind", 0.0, 0.0), np.array([1.5, 2.0, 0.0]), np.zeros(3), DT_S,
                       np.random.default_rng(1))
    np.testing.assert_allclose(dist.gust_sigma_m_s, [0.25 / 0.18523**0.4, 0.25 / 0.18523**0.4, 0.25], rtol=1e-4)
    assert dist.gust_speed_m_s == 2.5 and np.isclose(dist.gust_heading_rad, np.arctan2(2.0, 1.5))

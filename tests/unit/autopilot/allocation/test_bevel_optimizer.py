"""Bevel optimiser (docs/allocation.md §6), socket-free: power and wrench error against the fixed bevels, the authority
margin after every outer step, the role's range and the servo rate, singular and non-finite input."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from autopilot.allocation.bevels import (
    BevelOptimizer,
    BevelOptimizerSettings,
    authority,
    effectiveness_derivative,
    role_bevel_range,
    shaft_power_w,
)
from autopilot.allocation.effectiveness import compute_effectiveness, role_moment_constant, thrust_limits
from autopilot.allocation.qp import QpAllocator
from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.loader import load_description

DRIVES = load_description().drives
DT_S = 0.008
WEIGHT_N = 45.48  # 4.636 kg * 9.81
HOVER = np.array([0.0, 0.0, -WEIGHT_N, 0.0, 0.0, 0.0])
SWIM_CURRENT_HOLD = np.array([-7.5, -2.1, -1.4, 0.4, 0.06, -0.1])  # the paper mission's mean SWIM wrench (0.35 m/s)
CASES = {  # role, demanded wrench [N; N m]
    "hover": ("rotor", HOVER),
    "hover + 3 N right": ("rotor", HOVER + [0.0, 3.0, 0.0, 0.0, 0.0, 0.0]),  # the fixed bevels reach +1.48 N
    "hover + 3 N m yaw": ("rotor", HOVER + [0.0, 0.0, 0.0, 0.0, 0.0, 3.0]),  # ... and +2.8 N m
    "swim current holding": ("thruster", SWIM_CURRENT_HOLD),
}
FIXED = {"rotor": DRIVES.bevel_for_domain("fly"), "thruster": DRIVES.bevel_for_domain("swim")}


def optimise(role: str, wrench: np.ndarray, steps: int = 300, settings: BevelOptimizerSettings | None = None,
             on_step=None) -> tuple[BevelOptimizer, np.ndarray]:
    """Outer steps at every call from the fixed bevels, the servo reaching each target (it is within one step's
    slew); returns the optimiser and the final bevels."""
    opt = BevelOptimizer(DRIVES, role, DT_S, settings or BevelOptimizerSettings(period_steps=1))
    limits = thrust_limits(DRIVES, role)
    beta = FIXED[role].copy()
    for _ in range(steps):
        target = opt.update(beta, wrench, limits.min_n, limits.max_n)
        if on_step is not None:
            on_step(beta, target, opt)
        beta = target
    return opt, beta


def allocate(role: str, beta: np.ndarray, wrench: np.ndarray) -> tuple[np.ndarray, float]:
    """(thrusts N, |unallocated wrench|) of the production allocator at `beta`."""
    limits = thrust_limits(DRIVES, role)
    b = compute_effectiveness(DRIVES, beta, role_moment_constant(DRIVES, role))
    result = QpAllocator().allocate(b, limits.min_n, limits.max_n, wrench)
    return result.thrust_n, float(np.linalg.norm(result.unallocated))


def test_the_derivative_of_the_effectiveness_is_exact():
    beta = np.radians([10.0, -40.0, 75.0, -120.0, 140.0, 3.0])
    kappa = role_moment_constant(DRIVES, "rotor")
    h = 1e-6
    b_plus, b_minus = (compute_effectiveness(DRIVES, beta + s * h, kappa) for s in (1.0, -1.0))
    numeric = (b_plus - b_minus) / (2 * h)
    np.testing.assert_allclose(effectiveness_derivative(DRIVES, beta, kappa), numeric, atol=1e-8)  # 9e-11 measured


@pytest.mark.parametrize("case", CASES)
def test_wrench_error_and_power_below_the_fixed_bevels(case):
    role, wrench = CASES[case]
    _, beta = optimise(role, wrench)
    thrust_fixed, error_fixed = allocate(role, FIXED[role], wrench)
    thrust, error = allocate(role, beta, wrench)
    assert error <= error_fixed + 1e-9
    if case in ("hover + 3 N right", "hover + 3 N m yaw"):  # beyond the fixed bevels' authority: now produced
        assert error_fixed > 0.15 and error < 0.01  # measured 1.52 / 0.20 against 0.0 / 0.0
    # shaft power (6.2), measured: hover 1096 -> 641 W, 3 N right 1204 -> 660 W, yaw 1312 -> 674 W, swim 17.3 -> 9.6 W
    ratio = shaft_power_w(DRIVES, role, thrust) / shaft_power_w(DRIVES, role, thrust_fixed)
    assert ratio < {"hover": 0.62, "hover + 3 N right": 0.58, "hover + 3 N m yaw": 0.55,
                    "swim current holding": 0.6}[case]  # measured 0.585, 0.548, 0.514, 0.557


@pytest.mark.parametrize("case", ["hover", "swim current holding"])
def test_the_authority_margin_is_kept_after_every_outer_step(case):
    role, wrench = CASES[case]
    settings = BevelOptimizerSettings(period_steps=1, margin_force_n=2.0, margin_moment_nm=0.5)
    limits = thrust_limits(DRIVES, role)
    kappa = role_moment_constant(DRIVES, role)
    worst = []

    def check(beta, target, opt):
        b = compute_effectiveness(DRIVES, target, kappa)
        reach = authority(b, np.linalg.solve(b, wrench), limits.min_n, limits.max_n).min(axis=0)
        worst.append(float(np.min(reach / settings.margins())))

    optimise(role, wrench, 200, settings, check)
    # the fixed FLY bevels start 0.74 of the way (1.48 N of 2 N along +Fy), 0.983 after the first step; once reached,
    # the margin stays within the linearisation's error (measured: >= 0.9995 from step 1 at hover; >= 4.1 in water)
    first = next(i for i, w in enumerate(worst) if w >= 0.99)
    assert first < 5
    assert min(worst[first:]) > 0.995


def test_bevels_stay_in_the_role_range_and_within_the_servo_rate():
    rng = np.random.default_rng(3)
    settings = BevelOptimizerSettings(period_steps=3)
    step_max = DRIVES.servo_rate_rad_s * 3 * DT_S
    for role, base in (("rotor", HOVER), ("thruster", SWIM_CURRENT_HOLD)):
        rng_range = role_bevel_range(role)
        opt = BevelOptimizer(DRIVES, role, DT_S, settings)
        limits = thrust_limits(DRIVES, role)
        beta = FIXED[role].copy()
        for _ in range(600):  # a wrench that wanders far (hard lateral forces push the rotors towards the wheel band)
            wrench = base + rng.normal(0.0, [6.0, 6.0, 4.0, 0.5, 0.5, 0.8])
            target = opt.update(beta, wrench, limits.min_n, limits.max_n)
            assert np.all(np.abs(wrap_angle(target - beta)) <= step_max + 1e-9)
            assert rng_range.contains(target)
            beta = target


def test_a_rotor_never_enters_the_wheel_band():
    rotor = role_bevel_range("rotor")
    assert rotor.upper_rad < math.pi - math.radians(10.0) and rotor.lower_rad > -math.pi + math.radians(10.0)
    assert role_bevel_range("thruster").contains(np.array([-math.pi, math.pi, 0.0, 1.0, 2.0, 3.0]))


def test_a_singular_effectiveness_keeps_the_bevels(caplog):
    limits = thrust_limits(DRIVES, "rotor")
    opt = BevelOptimizer(DRIVES, "rotor", DT_S, BevelOptimizerSettings(period_steps=1))
    upright = np.zeros(6)  # all axes vertical: rank 4
    with caplog.at_level(logging.WARNING):
        for _ in range(3):
            np.testing.assert_array_equal(opt.update(upright, HOVER, limits.min_n, limits.max_n), upright)
    assert opt.last_status == "singular"
    assert sum("singular" in r.message for r in caplog.records) == 1  # logged once


def test_non_finite_input_keeps_the_last_target(caplog):
    limits = thrust_limits(DRIVES, "rotor")
    opt = BevelOptimizer(DRIVES, "rotor", DT_S, BevelOptimizerSettings(period_steps=1))
    beta = FIXED["rotor"]
    target = opt.update(beta, HOVER, limits.min_n, limits.max_n).copy()
    with caplog.at_level(logging.WARNING):
        for bad in (HOVER * np.nan, np.r_[HOVER[:5], np.inf]):
            np.testing.assert_array_equal(opt.update(target, bad, limits.min_n, limits.max_n), target)
        np.testing.assert_array_equal(opt.update(np.full(6, np.nan), HOVER, limits.min_n, limits.max_n), target)
        np.testing.assert_array_equal(opt.update(np.zeros(5), HOVER, limits.min_n, limits.max_n), target)
    assert sum("non-finite" in r.message for r in caplog.records) == 1
    assert np.all(np.isfinite(opt.update(target, HOVER, limits.min_n, limits.max_n)))  # and it goes on


def test_a_fresh_optimiser_given_nothing_valid_stays_put():
    limits = thrust_limits(DRIVES, "rotor")
    opt = BevelOptimizer(DRIVES, "rotor", DT_S)
    np.testing.assert_array_equal(opt.update(FIXED["rotor"], HOVER * np.nan, limits.min_n, limits.max_n),
                                  wrap_angle(FIXED["rotor"]))


def test_settings_out_of_range_are_refused():
    for bad in (dict(period_steps=0), dict(step_weight=0.0), dict(margin_force_n=-1.0), dict(spread_sigmas=-1.0),
                dict(margin_moment_nm=math.nan), dict(step_weight=math.inf)):
        with pytest.raises(ValueError):
            BevelOptimizer(DRIVES, "rotor", DT_S, BevelOptimizerSettings(**bad))

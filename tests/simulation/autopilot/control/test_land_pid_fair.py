"""The fair land PID (docs/control.md (5.5)-(5.7)) in closed loop on the planar skid-steer plant of
`test_land_dynamic` (tyre model, speed-controlled wheels), the cases the land SMC and the plain land PID fly there."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.base import Reference
from autopilot.control.land_pid import LandPidController
from autopilot.control.land_pid_fair import FairLandPidController
from autopilot.dynamics.nominal import build_nominal_model, law_terms
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration
from tests.simulation.autopilot.control.test_land_dynamic import (
    DT,
    START,
    T_SCORE,
    _plant,
    mismatched,
    paper_leg,
    run,
    s_curve,
)


@pytest.fixture(scope="module")
def setup():
    desc = load_description()
    nm = build_nominal_model(desc, "land")
    q0 = neutral_configuration(nm.pin_model, np.array([-6.0, 0.0, 1.0]), np.array(desc.arm.stow_rad))
    return desc, nm, q0


def test_tracks_the_paper_land_leg_from_an_offset(setup):
    desc, nm, q0 = setup
    pos, head = run(FairLandPidController(nm, desc.drives, q0), _plant(desc, nm, q0, START),
                    lambda t: paper_leg(t, q0[7:]), q0, 14.0, T_SCORE)
    assert pos < 0.0035 and head < 0.6, (pos, head)  # measured 3.04 mm / 0.42 deg (smc 2.97 mm, plain pid 6.5 mm)


def test_beats_the_plain_pid_under_model_mismatch_and_disturbance(setup):
    desc, nm, q0 = setup
    ref = lambda t: paper_leg(t, q0[7:])  # noqa: E731
    fair = run(FairLandPidController(nm, desc.drives, q0), mismatched(desc, nm, q0), ref, q0, 14.0, T_SCORE)
    plain = run(LandPidController(nm, desc.drives, q0), mismatched(desc, nm, q0), ref, q0, 14.0, T_SCORE)
    # measured: fair 3.98 mm / 0.54 deg (smc 3.88 mm / 0.61 deg), plain 7.0 mm / 0.37 deg
    assert fair[0] < 0.6 * plain[0] and fair[0] < 0.0045 and fair[1] < 0.7, (fair, plain)


def test_tracks_a_curve_under_mismatch(setup):
    desc, nm, q0 = setup
    plant = mismatched(desc, nm, q0)
    plant.state = np.array([-6.0, 0.0, np.radians(26.6), 0.0, 0.0, 0.0])  # on the path, heading along it
    pos, head = run(FairLandPidController(nm, desc.drives, q0), plant, lambda t: s_curve(t, q0[7:]), q0, 20.0)
    assert pos < 0.0035 and head < 0.4, (pos, head)  # measured 2.77 mm / 0.29 deg (smc 2.92 mm, plain 10.8 mm)


def test_quantised_position_true_error_stays_below_the_quantum(setup):
    desc, nm, q0 = setup
    plant = _plant(desc, nm, q0, (-6.0, 0.0, 0.0, 0.0, 0.0, 0.0), quantum_m=0.01113)
    pos, head = run(FairLandPidController(nm, desc.drives, q0), plant, lambda t: paper_leg(t, q0[7:]), q0, 13.0, 0.0)
    assert pos < 0.003 and head < 0.5, (pos, head)  # measured 2.28 mm (smc 2.28 mm, plain 7.1 mm)


def test_nan_input_holds_the_last_output(setup):
    desc, nm, q0 = setup
    ctrl = FairLandPidController(nm, desc.drives, q0)
    plant = _plant(desc, nm, q0, START)
    first = ctrl.compute(paper_leg(3.0, q0[7:]), plant.estimate(q0, 0.0))
    bad = plant.estimate(q0, DT)
    bad.q[0] = np.nan
    held = ctrl.compute(paper_leg(3.0, q0[7:]), bad)
    assert held is first and np.all(np.isfinite(held.wheel_speed_rad_s))
    assert np.any(held.wheel_speed_rad_s != 0.0)


def test_hold_at_rest_arm_gravity_and_zero_wheels(setup):
    desc, nm, q0 = setup
    out = FairLandPidController(nm, desc.drives, q0).compute(Reference.hold(q0), StateEstimate(q0, np.zeros(12)))
    zero = np.zeros(12)
    g = law_terms(nm, nm.create_data(), q0, zero, zero, zero, np.zeros(3))
    np.testing.assert_allclose(out.joint_torque, g[6:], atol=1e-12)
    np.testing.assert_allclose(out.wheel_speed_rad_s, 0.0, atol=1e-9)


def test_model_velocity_and_integral_restart_after_a_gap(setup):
    """Leaving DRIVE and coming back (a time jump): the model velocity restarts at the measured one, ∫e is not fed."""
    desc, nm, q0 = setup
    ctrl = FairLandPidController(nm, desc.drives, q0)
    plant = _plant(desc, nm, q0, (-6.0, 0.0, 0.0, 0.3, 0.0, 0.0))
    for k in range(20):
        ctrl.compute(paper_leg(6.0 + k * DT, q0[7:]), plant.estimate(q0, k * DT))
    assert ctrl.wheels.model_rates[0] > 0.2
    integral = ctrl.integral.copy()
    plant.state[3] = 0.0
    ctrl.compute(Reference.hold(plant.estimate(q0, 0.0).q), plant.estimate(q0, 60.0))
    np.testing.assert_allclose(ctrl.wheels.model_rates, 0.0, atol=1e-12)
    np.testing.assert_array_equal(ctrl.integral, integral)

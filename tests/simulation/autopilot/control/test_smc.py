"""SMC (docs/control.md §2) closed-loop tracking on the exact and a wrong model, over seconds of vehicle time."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.pid import PidController
from autopilot.control.smc import SmcController, smc_params_for
from autopilot.dynamics.nominal import build_nominal_model
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.support.closed_loop import ARM_WORK, P0, offset_state, run, smooth_reference

DT = DEFAULT_CONTROL_PERIOD_S


@pytest.fixture(scope="module")
def desc():
    return load_description()


@pytest.fixture(scope="module")
def water(desc):
    return build_nominal_model(desc, "water")


def test_exact_water_model_tracks_to_near_zero(water):
    """Full 12-DOF SMC on the same model (RK4, dt 8 ms ZOH), smooth vehicle + arm reference."""
    q0 = neutral_configuration(water.pin_model, P0, ARM_WORK)
    smc = SmcController(water, q0, smc_params_for("water", dt_s=DT), mode="full")
    pos, att, joint = run(smc, water, lambda t: smooth_reference(t, P0, ARM_WORK), offset_state(q0), np.zeros(12),
                          t_end=10.0, t_settle=6.0)
    # m, deg, deg; measured 7e-6 m, 0.0012 deg, 0.0016 deg: the ZOH residual, vanishing with dt
    assert pos < 1e-4 and att < 0.01 and joint < 0.01, (pos, att, joint)


def test_exact_air_model_with_locked_arm_tracks_to_near_zero(desc):
    air = build_nominal_model(desc, "air")
    stow = np.array(desc.arm.stow_rad)
    q0 = neutral_configuration(air.pin_model, np.array([0.0, 0.0, -5.0]), stow)
    smc = SmcController(air, q0, smc_params_for("air", dt_s=DT), mode="vehicle")
    reference = lambda t: smooth_reference(t, q0[:3], stow, joint_amp=0.0)  # noqa: E731
    pos, att, joint = run(smc, air, reference, offset_state(q0), np.zeros(12), t_end=10.0, t_settle=6.0)
    assert pos < 1e-4 and att < 0.01 and joint < 0.01, (pos, att, joint)  # measured 4e-6 m, 3e-4 deg, 5e-4 deg


def test_smc_beats_pid_with_a_wrong_model_and_unknown_current(desc, water):
    """docs/control.md §3 set-up: masses and added masses x0.8, damping x0.7, current [0.35, 0.1, 0] unknown to
    the controllers; equal bandwidth (Λ = ω = 4 1/s); max errors over t in [10, 20] s."""
    wrong = build_nominal_model(desc, "water", mass_scale=0.8, added_mass_scale=0.8, damping_scale=0.7)
    q0 = neutral_configuration(wrong.pin_model, P0, ARM_WORK)
    reference = lambda t: smooth_reference(t, P0, ARM_WORK)  # noqa: E731
    kwargs = dict(t_end=20.0, t_settle=10.0, current=(0.35, 0.1, 0.0))
    forces = []
    smc = run(SmcController(wrong, q0, smc_params_for("water", dt_s=DT)), water, reference, q0, np.zeros(12),
              on_output=lambda out: forces.append(out.wrench_body[:3]), **kwargs)
    pid = run(PidController(wrong, q0), water, reference, q0, np.zeros(12), **kwargs)
    chatter = float(np.mean(np.abs(np.diff(np.array(forces)[len(forces) // 2:], axis=0))))
    print(f"\nSMC pos {smc[0]:.4f} m att {smc[1]:.3f} deg joints {smc[2]:.3f} deg, force chatter {chatter:.4f} N/step;"
          f" PID pos {pid[0]:.4f} m att {pid[1]:.3f} deg joints {pid[2]:.3f} deg")
    assert all(s < p for s, p in zip(smc, pid)), (smc, pid)
    assert smc[0] < 0.05 and smc[1] < 2.0 and smc[2] < 2.0  # the paper's land/air and joint bounds
    # reference set-up (docs/control.md §3): 0.029 N with sat(); a per-row layer dt·K_s/(Φ M_ii) = 0.8 on this coupled
    # arm gave 1.2 N
    assert chatter < 0.1, chatter

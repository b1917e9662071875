"""Closed loop in FLY with the whole control stack (SMC, allocation, CA_BEVEL_OPT) on the nominal air model: the
energy-optimal bevels fly a short trajectory for less shaft power than the fixed ones, tracking as well
(docs/allocation.md §6). The plant side models what the stack does not know: the bevel servos turn at their rate and
a unit more than 2 deg from its command gives no thrust (docs/drives.md §2), each unit's true thrust is off its
nominal by up to 10 %; the body wrench is B(true bevels) T."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.allocation.bevels import shaft_power_w
from autopilot.allocation.effectiveness import compute_effectiveness, role_moment_constant
from autopilot.control.base import Reference
from autopilot.estimation.base import StateEstimate, VehicleEstimate
from autopilot.modes.navigation import Domain
from autopilot.stack import BevelMode, ControlStack
from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.loader import load_description
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S as DT_S
from tests.support.closed_loop import air_model_at_stow, errors, rk4_step, smooth_reference

DESC = load_description()
TURNING_RAD = math.radians(2.0)  # a unit further than this from its command is in TRANSITION (no thrust)
T_END_S, T_SETTLE_S = 6.0, 0.5
THRUST_ERROR = np.array([1.1, 0.9, 1.05, 0.95, 0.9, 1.1])  # true / nominal thrust per unit (issue 11: +-10 %)


def fly(mode: BevelMode) -> tuple[float, float, float]:
    """(shaft energy J, max position error m, max attitude error deg after T_SETTLE_S) of one run."""
    plant, q0 = air_model_at_stow()
    data = plant.create_data()
    stack = ControlStack(DESC, dt_s=DT_S)
    stack.configure_bevels(mode, 1.5, 0.5)
    drives = DESC.drives
    kappa = role_moment_constant(drives, "rotor")
    fixed = drives.bevel_for_domain(Domain.FLY)
    fixed.flags.writeable = False  # the commander's read-only per-domain command
    servo_step = drives.servo_rate_rad_s * DT_S  # the servo's travel in one control step (rad)
    stow = np.array(DESC.arm.stow_rad)

    def reference_at(t: float) -> Reference:
        return smooth_reference(t, q0[:3], stow, pos_amp=0.5, yaw_amp=0.5, tilt_amp=0.0, joint_amp=0.0)

    start = reference_at(0.0)
    q, v = start.q.copy(), start.v.copy()  # on the trajectory: no start transient (it saturates either way)
    bevel = wrap_angle(fixed)
    energy, worst = 0.0, np.zeros(2)
    for k in range(int(round(T_END_S / DT_S))):
        t = k * DT_S
        reference = reference_at(t)
        if t >= T_SETTLE_S:
            worst = np.maximum(worst, errors(reference, q)[:2])
        est = VehicleEstimate(StateEstimate(q, v, t), bevel.copy(), np.zeros(6), (0,) * 6, False, 0.0, np.zeros(6),
                              True, np.zeros(3))
        out = stack.step(Domain.FLY, est, reference, fixed)
        turning = np.abs(wrap_angle(out.bevel_rad - bevel)) > TURNING_RAD
        thrust = np.where(turning, 0.0, out.thrust_n * THRUST_ERROR)
        wrench = compute_effectiveness(drives, bevel, kappa) @ thrust
        energy += shaft_power_w(drives, "rotor", thrust) * DT_S
        q, v = rk4_step(plant, data, q, v, np.r_[wrench, out.joint_torque], np.zeros(3), DT_S)
        bevel = wrap_angle(bevel + np.clip(wrap_angle(out.bevel_rad - bevel), -servo_step, servo_step))
    return energy, float(worst[0]), float(worst[1])


@pytest.fixture(scope="module")
def runs() -> dict[BevelMode, tuple[float, float, float]]:
    return {mode: fly(mode) for mode in BevelMode}


def test_energy_bevels_use_less_shaft_energy(runs):
    fixed, energy = runs[BevelMode.FIXED][0], runs[BevelMode.ENERGY][0]
    assert energy < 0.7 * fixed  # measured: 4277 J against 6673 J (0.64)


def test_energy_bevels_track_within_ten_percent_of_fixed(runs):
    (_, pos_fixed, att_fixed), (_, pos, att) = runs[BevelMode.FIXED], runs[BevelMode.ENERGY]
    assert pos <= 1.1 * pos_fixed  # measured: 0.62 mm against 1.30 mm
    assert att <= 1.1 * att_fixed  # measured: 0.746 deg against 0.758 deg

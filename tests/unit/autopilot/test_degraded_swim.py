"""ControlStack with a failed thruster in SWIM (docs/faults.md §5): the motor-out bevel sets make Fx, Fy, Fz, Mx, My
fully actuated on five thrusters (yaw is the direction lost, not roll), and the healthy bevels creep to them."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.allocation.effectiveness import compute_effectiveness, role_moment_constant
from autopilot.control.base import Reference
from autopilot.modes.navigation import Domain
from autopilot.stack import BEVEL_CREEP_RAD, DEGRADED_SWIM_BEVEL_DEG, ControlStack
from autopilot.vehicle.angles import wrap_angle
from tests.unit.autopilot.navigation.harness import DESC, level_q, make_estimate

DT = 0.008
SWIM = np.asarray(DESC.drives.bevel_for_domain(Domain.SWIM), float)
FX_TO_MY = slice(0, 5)  # wrench rows Fx, Fy, Fz, Mx, My


def five_unit_rows(bevel_rad: np.ndarray, failed: int) -> np.ndarray:
    """Rows Fx..My of the thruster effectiveness at `bevel_rad` without unit `failed` (index)."""
    drives = DESC.drives
    b = compute_effectiveness(drives, bevel_rad, role_moment_constant(drives, "thruster"))
    return np.delete(b, failed, axis=1)[FX_TO_MY]


@pytest.mark.parametrize("failed", range(6))
def test_motor_out_set_makes_all_but_yaw_fully_actuated(failed):
    target = np.radians(DEGRADED_SWIM_BEVEL_DEG[failed])
    assert target[failed] == pytest.approx(SWIM[failed])  # the failed unit's own bevel is not moved
    at_swim = np.linalg.svd(five_unit_rows(SWIM, failed), compute_uv=False).min()
    motor_out = np.linalg.svd(five_unit_rows(target, failed), compute_uv=False).min()
    assert at_swim < 0.075 and motor_out > 0.335  # measured 0.026-0.071 at SWIM, 0.340-0.350 at the motor-out set


def test_failed_thruster_no_thrust_healthy_bevels_creep_to_the_motor_out_set():
    stack = ControlStack(DESC, dt_s=DT)
    est = make_estimate(level_q((0.0, 0.0, 1.0)), 1.0, Domain.SWIM, contact=False, submerged=1.0)
    ref = Reference(level_q((0.0, 0.0, 1.0)), np.zeros(12), np.zeros(12))
    np.testing.assert_allclose(stack.step(Domain.SWIM, est, ref, SWIM).bevel_rad, wrap_angle(SWIM))
    stack.failed[4] = True
    out = stack.step(Domain.SWIM, est, ref, SWIM)
    assert out.thrust_n[4] == 0.0 and out.motor[4] == 0.0
    assert abs(wrap_angle(out.bevel_rad[4] - SWIM[4])) < 1e-12  # held
    remaining = wrap_angle(np.radians(DEGRADED_SWIM_BEVEL_DEG[4]) - SWIM)
    step = wrap_angle(out.bevel_rad - SWIM)
    moving = np.abs(remaining) > BEVEL_CREEP_RAD
    np.testing.assert_allclose(step[moving], np.sign(remaining[moving]) * BEVEL_CREEP_RAD)

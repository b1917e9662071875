"""ControlStack with a failed rotor in FLY (docs/faults.md §3, §5): the failed unit gets no thrust and holds its
bevel, the healthy bevels creep upright within BEVEL_CREEP_RAD of their encoders (never "turning"), and the
degraded allocator is the one used."""

from __future__ import annotations

import numpy as np

from autopilot.control.base import Reference
from autopilot.modes.navigation import Domain
from autopilot.stack import BEVEL_CREEP_RAD, DEGRADED_FLY_BEVEL_RAD, ControlStack
from tests.unit.autopilot.navigation.harness import DESC, level_q, make_estimate

DT = 0.008


def test_failed_rotor_no_thrust_healthy_bevels_creep_upright():
    stack = ControlStack(DESC, dt_s=DT)
    fly = DESC.drives.bevel_for_domain(Domain.FLY)
    est = make_estimate(level_q((0.0, 0.0, -2.0)), 1.0, Domain.FLY, contact=False)
    ref = Reference(level_q((0.0, 0.0, -2.0)), np.zeros(12), np.zeros(12))
    healthy = stack.step(Domain.FLY, est, ref, fly)
    np.testing.assert_allclose(healthy.bevel_rad, fly)
    stack.failed[0] = True
    out = stack.step(Domain.FLY, est, ref, fly)
    assert out.thrust_n[0] == 0.0 and out.motor[0] == 0.0
    assert abs(out.bevel_rad[0] - est.bevel_rad[0]) < 1e-12  # held (wrapped)
    step = out.bevel_rad[1:] - est.bevel_rad[1:]
    np.testing.assert_allclose(np.abs(step), BEVEL_CREEP_RAD)
    assert np.all(np.abs(out.bevel_rad[1:] - DEGRADED_FLY_BEVEL_RAD) < np.abs(fly[1:] - DEGRADED_FLY_BEVEL_RAD))
    assert stack.degraded_fly_allocator._last is not None and stack.allocator._last is not None

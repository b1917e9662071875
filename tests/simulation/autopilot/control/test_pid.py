"""PID baseline (docs/control.md §4): the closed loop on the exact model over 25 s of vehicle time."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.base import Reference
from autopilot.control.pid import PidController
from autopilot.dynamics.nominal import build_nominal_model
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.support.closed_loop import run

DT = DEFAULT_CONTROL_PERIOD_S


@pytest.fixture(scope="module")
def setup():
    desc = load_description()
    nm = build_nominal_model(desc, "air")
    q0 = neutral_configuration(nm.pin_model, np.array([0.0, 0.0, -3.0]), np.array(desc.arm.stow_rad))
    return nm, q0


def test_pid_holds_a_set_point_on_the_exact_model(setup):
    """Plain PID (no feed-forward): the integral takes up the weight; the error settles to zero."""
    nm, q0 = setup
    start = q0.copy()
    start[:3] += [0.1, -0.1, 0.1]
    pos, att, joint = run(PidController(nm, q0), nm, lambda t: Reference.hold(q0), start, np.zeros(12),
                          t_end=25.0, t_settle=22.0)
    assert pos < 2e-3 and att < 0.1 and joint < 0.1, (pos, att, joint)

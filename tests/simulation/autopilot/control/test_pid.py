"""PID baseline (docs/control.md §4): the closed loop on the exact model over 25 s of vehicle time."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.base import Reference
from autopilot.control.pid import PidController
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.support.closed_loop import air_model_at_stow, run

DT = DEFAULT_CONTROL_PERIOD_S


@pytest.fixture(scope="module")
def setup():
    return air_model_at_stow()


def test_pid_holds_a_set_point_on_the_exact_model(setup):
    """Plain PID (no feed-forward): the integral takes up the weight; the error settles to zero."""
    nm, q0 = setup
    start = q0.copy()
    start[:3] += [0.1, -0.1, 0.1]
    pos, att, joint = run(PidController(nm, q0), nm, lambda t: Reference.hold(q0), start, np.zeros(12),
                          t_end=25.0, t_settle=22.0)
    assert pos < 2e-3 and att < 0.1 and joint < 0.1, (pos, att, joint)

"""Controller gains as parameters: defaults equal the controllers' defaults; a set changes the rebuilt controller."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.gains import GAIN_PARAMETER_DEFAULTS, ControllerGains, gains_from_params
from autopilot.control.pid import MatchedPidParams, PidParams
from autopilot.control.smc import smc_params_for
from autopilot.modes.navigation import Domain
from autopilot.params.store import ParamStore, default_specs
from autopilot.stack import ControlStack
from autopilot.vehicle.loader import load_description
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S

DT = DEFAULT_CONTROL_PERIOD_S


@pytest.mark.parametrize("kind", ["smc", "pid", "pid-plain"])
def test_parameter_defaults_are_the_controller_defaults(kind):
    gains = gains_from_params(ParamStore(default_specs()), DT, kind)
    assert gains == ControllerGains.defaults(kind, DT)
    assert gains.smc_air == smc_params_for("air", dt_s=DT)
    assert gains.smc_water == smc_params_for("water", dt_s=DT)
    assert gains.pid == PidParams()


def test_every_gain_parameter_takes_its_default_from_the_controllers():
    gain_names = {s.name for s in default_specs() if s.name.startswith(("SMC_", "PID_", "CTRL_"))}
    assert gain_names == set(GAIN_PARAMETER_DEFAULTS)
    assert all(ParamStore(default_specs()).get(n) == v for n, v in GAIN_PARAMETER_DEFAULTS.items())


def test_ctrl_type_picks_the_kind():
    store = ParamStore(default_specs())
    assert store.set("CTRL_TYPE", 1).ok
    assert gains_from_params(store, DT).kind == "pid"


def test_ctrl_type_2_is_the_plain_pid_and_pid_fair_ki_reaches_the_fair_pid():
    store = ParamStore(default_specs())
    assert store.set("CTRL_TYPE", 2).ok and store.set("PID_FAIR_KI", 0.25).ok
    assert gains_from_params(store, DT).kind == "pid-plain"
    fair = gains_from_params(store, DT, "pid").pid_for("water")
    assert fair == MatchedPidParams(smc_params_for("water", dt_s=DT), "full", 0.25)
    assert gains_from_params(store, DT, "pid").summary() == "PID fair (SMC-matched) ki0.25"


def test_rebuild_applies_a_gain_and_the_kind():
    stack = ControlStack(load_description(), dt_s=DT)
    before = stack.controllers[Domain.FLY]
    store = ParamStore(default_specs())
    assert store.set("SMC_AIR_KS_F", 20.0).ok and store.set("SMC_KS_JSCALE", 2.0).ok
    stack.rebuild(gains_from_params(store, DT, "smc"))
    fly, swim = stack.controllers[Domain.FLY], stack.controllers[Domain.SWIM]
    assert fly is not before
    np.testing.assert_allclose(fly.k_s[:3], 20.0)
    np.testing.assert_allclose(swim.k_s[:3], 30.0)  # water K_s untouched
    np.testing.assert_allclose(swim.k_s[6:], 2.0 * np.array(smc_params_for("water", dt_s=DT).k_s[6:]))
    assert "KsA20/1" in stack.gains.summary() and len("Ctrl rebuilt: " + stack.gains.summary()) <= 50
    stack.rebuild(gains_from_params(store, DT, "pid"))
    assert stack.kind == "pid" and type(stack.controllers[Domain.FLY]).__name__ == "PidController"


def test_rebuild_refuses_gains_the_boundary_layer_cannot_hold():
    stack = ControlStack(load_description(), dt_s=DT)
    store = ParamStore(default_specs())
    assert store.set("SMC_KD", 50.0).ok and store.set("SMC_LAYER_RAT", 0.05).ok
    with pytest.raises(ValueError):
        stack.rebuild(gains_from_params(store, DT, "smc"))
    assert stack.kind == "smc" and stack.gains == ControllerGains.defaults("smc", DT)  # kept

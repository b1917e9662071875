"""`--param NAME=VALUE` (avvms/param_overrides.py): checked against the autopilot's parameter specs, named values of
enumerated integer parameters, the flags handed to the autopilot, and the campaign carrying the values."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from avvms.campaign.runner import CampaignConfig, _reusable
from avvms.param_overrides import (
    add_param_flag,
    autopilot_param_args,
    check_run_params,
    enumerated_values,
    params_of,
    parse_param,
)


def test_numbers_and_named_values_within_the_specs():
    assert parse_param("MPC_XY_CRUISE=3.5") == ("MPC_XY_CRUISE", 3.5)
    assert parse_param(" NAV_DLL_ACT = Hold ") == ("NAV_DLL_ACT", 1.0)  # "GCS loss action: 0 warn, 1 hold, ..."
    assert parse_param("PID_GRAV_FF=off") == ("PID_GRAV_FF", 0.0)
    from autopilot.params.store import ParamStore, default_specs

    store = ParamStore(default_specs())
    assert enumerated_values(store.spec("COM_ACT_FAIL_ACT")) == {"warn": 0, "hold": 1, "return": 2, "land": 3}
    assert enumerated_values(store.spec("MPC_XY_CRUISE")) == {}  # a REAL32 parameter has no named values


@pytest.mark.parametrize("text, why", [("NOPE=1", "unknown parameter 'NOPE'"), ("MPC_XY_CRUISE", "NAME=VALUE"),
                                       ("MPC_XY_CRUISE=", "NAME=VALUE"), ("MPC_XY_CRUISE=fast", "not a number"),
                                       ("MPC_XY_CRUISE=99", "outside"), ("NAV_DLL_ACT=1.5", "not an integer"),
                                       ("NAV_DLL_ACT=jump", "one of warn, hold, return, land"),
                                       ("MPC_XY_CRUISE=nan", "not finite")])
def test_a_bad_assignment_says_what_is_wrong(text, why):
    with pytest.raises(ValueError, match=why):
        parse_param(text)


def test_parsed_flags_reach_the_autopilot_typed_as_the_parameter_file_stores_them():
    parser = argparse.ArgumentParser()
    add_param_flag(parser, "for the test")
    args = parser.parse_args(["--param", "NAV_DLL_ACT=land", "--param", "MPC_XY_CRUISE=3.5",
                              "--param", "MPC_XY_CRUISE=0.1"])  # a later one of a name wins
    params = params_of(args.param)
    assert params == {"NAV_DLL_ACT": 3, "MPC_XY_CRUISE": 0.1} and isinstance(params["NAV_DLL_ACT"], int)
    assert autopilot_param_args(params) == ("--param", "NAV_DLL_ACT=3", "--param", "MPC_XY_CRUISE=0.1")
    assert params_of([parse_param(a) for a in autopilot_param_args(params)[1::2]]) == params  # the round trip
    with pytest.raises(SystemExit):
        parser.parse_args(["--param", "NOPE=1"])


def test_a_run_takes_its_controller_from_controller_not_ctrl_type():
    with pytest.raises(ValueError, match="--controller"):
        check_run_params({"CTRL_TYPE": 1})


def test_the_campaign_carries_its_params_and_resumes_only_runs_flown_with_them(tmp_path):
    config = CampaignConfig("paper", [1], ["smc"], tmp_path, params={"MPC_XY_CRUISE": 3.5})
    (task,) = config.tasks()
    assert task.params == {"MPC_XY_CRUISE": 3.5} and task.settings()["params"] == {"MPC_XY_CRUISE": 3.5}
    path = Path(tmp_path / "r.json")
    path.write_text('{"scenario": "paper", "seed": 1, "controller": "smc", "estimator": "ekf", "duration_s": null, '
                    '"status": "ok"}')  # a result from before --param: flown with the defaults
    assert _reusable(path, task) is None
    (plain,) = CampaignConfig("paper", [1], ["smc"], tmp_path).tasks()
    assert _reusable(path, plain) is not None

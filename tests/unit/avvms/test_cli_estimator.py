"""`--estimator` (default ekf) and `--world` reach the autopilot's configuration; every scenario takes
`--estimator`."""

from __future__ import annotations

import argparse

from avvms.cli import autopilot, scenario
from avvms.cli.flags import add_flags


def parsed(module, *argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_autopilot_config_names_the_estimator_and_the_world():
    default = autopilot.autopilot_config(parsed(autopilot, "--no-gcs", "--controller", "smc"))
    assert (default.estimator, default.world) == ("ekf", "amphibious")
    chosen = autopilot.autopilot_config(parsed(autopilot, "--no-gcs", "--controller", "smc", "--estimator", "truth",
                                               "--world", "pool"))
    assert (chosen.estimator, chosen.world) == ("truth", "pool")


def test_every_scenario_takes_the_estimator_default_ekf():
    for name in scenario.SCENARIOS:
        assert parsed(scenario, "run", name).estimator == "ekf"
        assert parsed(scenario, "run", name, "--estimator", "truth").estimator == "truth"


def test_the_estimator_help_names_the_truth_link_and_the_default():
    parser = argparse.ArgumentParser()
    add_flags(parser, "estimator")
    text = " ".join(parser.format_help().split())
    assert "{ekf,truth}" in text and "--truth-link" in text and "(default: ekf)" in text


def test_the_scenario_choices_are_the_scripted_scenarios_and_the_mission():
    """`avvms scenario run`'s choices are kept as a literal (argparse runs before the scenarios are imported):
    they must stay the scripted scenarios of `avvms.scenarios.specs` plus the mission file."""
    from avvms.scenarios.specs import SCRIPTED

    assert set(scenario.SCENARIOS) == set(SCRIPTED) | {"mission"}

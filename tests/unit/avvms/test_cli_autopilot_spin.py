"""`avvms autopilot --lockstep-spin-us` reaches the configuration the HIL client is built from (default 0: block)."""

from __future__ import annotations

import argparse

from avvms.cli import autopilot


def parsed(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    autopilot.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_lockstep_spin_us_becomes_the_clients_spin_in_seconds():
    assert autopilot.autopilot_config(parsed("--no-gcs", "--controller", "smc")).lockstep_spin_s == 0.0
    config = autopilot.autopilot_config(parsed("--no-gcs", "--controller", "smc", "--lockstep-spin-us", "250"))
    assert config.lockstep_spin_s == 250e-6

"""`avvms sitl --current N,E,D` / `--wind N,E,D`: parsed strictly, set on the world, felt by the plant."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from avvms.cli.sitl import add_arguments, plant_config
from sitl.stepper import build_stepper
from tests.helpers import LockstepClient
from tests.sitl.test_hil_domains import DRIVES, hold_arm


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(exit_on_error=False)
    add_arguments(parser)
    return parser.parse_args(list(argv))


def test_current_and_wind_flags_parse_finite_ned_vectors():
    args = parse("--current", "0.35,0.1,0.0", "--wind=-2,1.5,0")  # a leading minus needs the = form
    assert args.current == (0.35, 0.1, 0.0) and args.wind == (-2.0, 1.5, 0.0)
    assert parse().current == (0.0, 0.0, 0.0) and parse().wind == (0.0, 0.0, 0.0)
    for bad in ("1,2", "1,2,3,4", "nan,0,0", "0,inf,0", "a,b,c", ""):
        with pytest.raises(argparse.ArgumentError, match="N,E,D"):
            parse(f"--current={bad}")
        with pytest.raises(argparse.ArgumentError, match="N,E,D"):
            parse(f"--wind={bad}")


def test_flags_reach_the_plant_world():
    stepper, _ = build_stepper(plant_config(parse("--current", "0.35,0.1,0", "--wind", "3,-1,0.5", "--domain", "swim")))
    np.testing.assert_array_equal(stepper.plant.world.current_ned(), [0.35, 0.1, 0.0])
    np.testing.assert_array_equal(stepper.plant.world.wind_ned(), [3.0, -1.0, 0.5])


def test_unpowered_floating_vehicle_drifts_with_the_current(sitl):
    """Motors off, floating in the basin: the ground-truth velocity grows towards the current's direction."""
    current = np.array([0.35, 0.1, 0.0])
    proc = sitl("--domain", "swim", "--current", ",".join(map(str, current)), "--no-perturb")
    client = LockstepClient(proc.port)
    swim = DRIVES.bevel_for_domain("swim")
    client.run(250, lambda f: (np.zeros(6), swim, hold_arm(f)))  # 2 s
    client.close()
    v0, v = client.steps[0].truth.vel_ned_m_s, client.steps[-1].truth.vel_ned_m_s
    assert np.linalg.norm(v0[:2]) < 0.01  # starts at rest
    horizontal = np.asarray(v[:2])
    assert 0.1 * 0.35 < horizontal[0] < 0.35  # dragged along, not (yet) faster than the water
    cos = horizontal @ current[:2] / (np.linalg.norm(horizontal) * np.linalg.norm(current[:2]))
    assert cos > 0.99  # in the current's direction

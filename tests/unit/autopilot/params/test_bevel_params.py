"""CA_BEVEL_* parameters reach the control stack (socket-free AutopilotLoop): the mode at the next disarm, the
margins at once; a parameter file sets them at start."""

from __future__ import annotations

import json

from autopilot.loop import AutopilotConfig, AutopilotLoop
from autopilot.stack import BevelMode
from autopilot.vehicle.loader import load_description

DESC = load_description()


def set_param(loop: AutopilotLoop, name: str, value: float) -> None:
    """What the GCS parameter service does on an accepted PARAM_SET."""
    assert loop.params.set(name, value).ok
    loop._param_changed(name, value)


def test_defaults_fixed_bevels_and_the_optimiser_margins():
    loop = AutopilotLoop(DESC, AutopilotConfig())
    assert loop.stack.bevel_mode == BevelMode.FIXED
    settings = loop.stack.bevel_optimizers["rotor"].settings
    assert (settings.margin_force_n, settings.margin_moment_nm) == (1.5, 0.5)


def test_the_mode_waits_for_the_disarm_the_margins_do_not():
    loop = AutopilotLoop(DESC, AutopilotConfig())
    loop.commander.armed = True  # flying
    set_param(loop, "CA_BEVEL_OPT", 1)
    set_param(loop, "CA_BEVEL_MRG_F", 3.0)
    assert loop.stack.bevel_mode == BevelMode.FIXED  # not under a flying vehicle
    for optimizer in loop.stack.bevel_optimizers.values():
        assert optimizer.settings.margin_force_n == 3.0
    loop.commander.armed = False
    set_param(loop, "CA_BEVEL_MRG_M", 1.0)  # disarmed: everything applies, the pending mode too
    assert loop.stack.bevel_mode == BevelMode.ENERGY
    assert loop.stack.bevel_optimizers["thruster"].settings.margin_moment_nm == 1.0


def test_out_of_range_values_are_refused_and_the_stack_kept():
    loop = AutopilotLoop(DESC, AutopilotConfig())
    for name, value in (("CA_BEVEL_OPT", 2), ("CA_BEVEL_MRG_F", -1.0), ("CA_BEVEL_MRG_M", float("nan"))):
        assert not loop.params.set(name, value).ok
    assert loop.stack.bevel_mode == BevelMode.FIXED


def test_a_parameter_file_selects_the_energy_bevels_at_start(tmp_path):
    path = tmp_path / "params.json"
    path.write_text(json.dumps({"CA_BEVEL_OPT": 1, "CA_BEVEL_MRG_F": 2.5}))
    loop = AutopilotLoop(DESC, AutopilotConfig(params_path=path))
    assert loop.stack.bevel_mode == BevelMode.ENERGY
    assert loop.stack.bevel_optimizers["rotor"].settings.margin_force_n == 2.5

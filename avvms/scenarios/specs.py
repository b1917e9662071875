"""The scripted scenarios by name: which plant and autopilot flags each runs with (`ScenarioSpec`).

The script itself (targets, phases) lives in the autopilot (`autopilot/scenarios/<name>.py`, flown with
`avvms autopilot --script <name>`); this module only says how to start the processes for it.
"""

from __future__ import annotations

from autopilot.scenarios.paper import CURRENT_NED_M_S, WORLD
from autopilot.vehicle.domains import Domain
from avvms.scenarios.runner import ScenarioSpec

# the plant's disturbance the full-uncertainty paper scenario flies with (docs/models.md §6): a steady wind drawn up to
# 2 m/s, Dryden gusts of that wind's intensity (σ_w = 0.1 |wind|), the current varying by 15 % of its speed
PAPER_DISTURBANCE = ("--wind-gusts", "mean-wind", "--wind-steady-max", "2.0", "--current-variation", "0.15")

# the paper's mission in the paper's conditions: its parametric uncertainty (masses, inertias, added mass, damping,
# centre of buoyancy; docs/parameters.md §5) and the constant current
PAPER = ScenarioSpec(
    name="paper",
    sitl_args=("--world", WORLD.name, "--domain", Domain.DRIVE.key,
               "--current=" + ",".join(map(str, CURRENT_NED_M_S)), "--uncertainty", "paper"),
    autopilot_args=("--world", WORLD.name, "--domain", Domain.DRIVE.key, "--script", "paper"),
    notes={"frame": "p_world = p_paper + (x0 + 6, y0, z_rest - 1); water phase relative to the EE start pose",
           "current_ned_m_s": CURRENT_NED_M_S, "uncertainty": "paper"},
)

# the same mission with the plant's whole uncertainty (per-unit drive constants, centre of mass, tyre and ground,
# sensor biases) and the disturbance: the robustness campaign's scenario (docs/campaign.md)
PAPER_FULL = ScenarioSpec(
    name="paper-full",
    sitl_args=PAPER.sitl_args[:-2] + ("--uncertainty", "full", *PAPER_DISTURBANCE),
    autopilot_args=PAPER.autopilot_args,
    notes={**PAPER.notes, "uncertainty": "full", "disturbance": " ".join(PAPER_DISTURBANCE)},
)

SCRIPTED: dict[str, ScenarioSpec] = {spec.name: spec for spec in (PAPER, PAPER_FULL)}

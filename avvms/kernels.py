"""Compile every numba kernel of the plant and the autopilot once, or load it from numba's cache: `avvms kernels`.

The per-step small-array code of the plant (`sitl/_kernels.py`) and of the autopilot (`autopilot/*/_kernels.py`)
is compiled by numba on first use and cached beside its module (`__pycache__`, `cache=True`): ~30-60 s of CPU
once per install (or after an upgrade), ~0.5 s per process start afterwards. A process that finds the cache cold
compiles before it reports ready; `avvms kernels` pays the cost up front (the test suite runs it first, so parallel
test workers do not each compile the same kernels). Each plant domain is stepped and each autopilot stage is
called a few times through the public classes the processes use, so the cached signatures are theirs.
"""

from __future__ import annotations

import time

import numpy as np


def _plant_domains() -> None:
    """A few control periods of the plant in each domain (drive on the ground: the contact kernels)."""
    from autopilot.vehicle.loader import load_description
    from avvms.bench.sitl import COMMANDS
    from mav_bridge.defaults import DEFAULT_HOME
    from sitl.stepper import PlantConfig, build_stepper

    desc = load_description()
    for domain, u in COMMANDS.items():
        stepper, _ = build_stepper(PlantConfig(home=DEFAULT_HOME, domain=domain))
        for _ in range(3):
            stepper.advance(np.full(6, u), desc.drives.bevel_for_domain(domain), np.zeros(6))


def _autopilot_stages() -> None:
    """Estimator, IK, every controller and the allocation, twice each (the benchmark's stage drivers), and the
    publish path's end-effector kinematics."""
    from autopilot.snapshot import EndEffectorKinematics
    from autopilot.vehicle.loader import load_description
    from autopilot.vehicle.rigid_body import build_model
    from avvms.bench import autopilot_stages as stages

    desc = load_description()
    EndEffectorKinematics(build_model(desc))
    rng = np.random.default_rng(1)
    _, p_start = stages.bench_estimate(stages.sitl_stepper(1, truth_link=True)[0], desc, 2)
    _, water_refs = stages.bench_ik(desc, 2)
    land_refs, air_refs = stages.air_references(desc, p_start, 2)
    cases = {name: (refs, stages.perturbed_states(refs, rng)) for name, refs in
             (("land", land_refs), ("air", air_refs), ("water", water_refs))}
    _, wrenches = stages.bench_control(desc, cases, 2)
    stages.bench_allocation(desc, wrenches, 2, rng)


def warm_up() -> dict[str, float]:
    """Compile or load every kernel; wall seconds per part."""
    seconds: dict[str, float] = {}
    for name, part in (("plant", _plant_domains), ("autopilot", _autopilot_stages)):
        start = time.perf_counter()
        part()
        seconds[name] = time.perf_counter() - start
    return seconds

"""`avvms.launcher.child_args`: the argv the one start-up sequence gives each child."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from avvms.launcher import SPLIT_SPIN_US, CpuPlacement, VehicleLaunch, child_args, place_vehicle


def test_child_args_give_every_child_the_instance_and_log_dir():
    launch = VehicleLaunch(Path("/logs"), hil="tcp://127.0.0.1:5000", instance=2, gcs="udpout://127.0.0.1:6000",
                           sitl_args=("--seed", "3"), autopilot_args=("--no-gcs",), bridge_args=("--namespace", "x"))
    args = child_args(launch, launch.hil)
    assert args["sitl"] == ["sitl", "--hil", "tcp://127.0.0.1:5000", "--instance", "2", "--log-dir", "/logs",
                            "--seed", "3"]
    assert args["autopilot"] == ["autopilot", "--hil", "tcp://127.0.0.1:5000", "--gcs", "udpout://127.0.0.1:6000",
                                 "--instance", "2", "--log-dir", "/logs", "--estimator", "ekf", "--no-gcs"]
    assert args["bridge"] == ["bridge", "--instance", "2", "--log-dir", "/logs", "--namespace", "x"]
    assert "bridge" not in child_args(VehicleLaunch(Path("/logs")), "tcp://127.0.0.1:5000")


def test_the_truth_estimator_starts_the_plant_with_its_truth_link():
    ekf = child_args(VehicleLaunch(Path("/logs")), "tcp://127.0.0.1:5000")
    truth = child_args(VehicleLaunch(Path("/logs"), estimator="truth", sitl_args=("--seed", "3")),
                       "tcp://127.0.0.1:5000")
    assert "--truth-link" not in ekf["sitl"]
    assert truth["sitl"][-3:] == ["--truth-link", "--seed", "3"]
    assert truth["autopilot"][-2:] == ["--estimator", "truth"]


def test_shared_layout_gives_vehicle_i_the_ith_allowed_cpu_cyclically_for_both_processes():
    allowed = sorted(os.sched_getaffinity(0))
    picks = [place_vehicle(i, "shared") for i in range(2 * len(allowed))]
    if len(allowed) == 1:
        assert picks == [CpuPlacement(), CpuPlacement()]
    else:
        cpus = [frozenset({allowed[i % len(allowed)]}) for i in range(2 * len(allowed))]
        assert picks == [CpuPlacement(cpu, cpu, 0) for cpu in cpus]
    assert place_vehicle(0, "free") == CpuPlacement()


def test_split_layout_gives_each_process_a_cpu_and_a_spin_or_refuses():
    allowed = sorted(os.sched_getaffinity(0))
    assert len(allowed) >= 2, "this test needs a machine with two CPUs or more"
    assert place_vehicle(0, "split") == CpuPlacement(frozenset({allowed[0]}), frozenset({allowed[1]}), SPLIT_SPIN_US)
    with pytest.raises(ValueError, match="two CPUs per vehicle"):
        place_vehicle(0, "split", vehicles=len(allowed) // 2 + 1)
    with pytest.raises(ValueError, match="expected one of shared, split, free"):
        place_vehicle(0, "pinned")


def test_a_spinning_placement_passes_its_spin_to_both_lockstep_processes():
    launch = VehicleLaunch(Path("/logs"), placement=CpuPlacement(frozenset({0}), frozenset({1}), 1500))
    args = child_args(launch, "tcp://127.0.0.1:5000")
    for child in ("sitl", "autopilot"):
        i = args[child].index("--lockstep-spin-us")
        assert args[child][i + 1] == "1500"
    assert "--lockstep-spin-us" not in child_args(VehicleLaunch(Path("/logs")), "tcp://127.0.0.1:5000")["sitl"]

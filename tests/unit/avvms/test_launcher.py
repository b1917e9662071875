"""`avvms.launcher.child_args`: the argv the one start-up sequence gives each child."""

from __future__ import annotations

import os
from pathlib import Path

from avvms.launcher import VehicleLaunch, child_args, lockstep_cpu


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


def test_lockstep_cpu_gives_vehicle_i_the_ith_allowed_cpu_cyclically():
    allowed = sorted(os.sched_getaffinity(0))
    picks = [lockstep_cpu(i) for i in range(2 * len(allowed))]
    if len(allowed) == 1:
        assert picks == [None, None]
    else:
        assert picks == [frozenset({allowed[i % len(allowed)]}) for i in range(2 * len(allowed))]

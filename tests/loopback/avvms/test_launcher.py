"""`avvms.launcher.start_vehicle`: a free HIL port lost to another process is retried with a new one."""

from __future__ import annotations

import os
import socket

import pytest

from avvms import launcher
from avvms.launcher import ProcessGroup, VehicleLaunch, start_vehicle
from tests.support.processes import subprocess_env


def test_a_lost_free_port_is_retried(tmp_path, monkeypatch):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        picks = iter([busy])
        real = launcher.free_tcp_port
        monkeypatch.setattr(launcher, "free_tcp_port", lambda: next(picks, None) or real())
        with ProcessGroup(tmp_path, env=subprocess_env()) as group:
            vehicle = start_vehicle(group, VehicleLaunch(tmp_path / "logs", sitl_args=("--speed", "0"),
                                                         autopilot_args=("--no-gcs",)))
            assert vehicle.hil.startswith("tcp://127.0.0.1:") and not vehicle.hil.endswith(f":{busy}")
            assert f"--hil {vehicle.hil}" in " ".join(vehicle.autopilot.argv)
            assert vehicle.autopilot.process.poll() is None and vehicle.bridge is None
            assert vehicle.gcs == "udpout://127.0.0.1:14550"  # the autopilot's default, instance 0


@pytest.mark.parametrize("layout", ["shared", "split"])
def test_a_placed_vehicle_runs_its_plant_and_autopilot_on_their_cpus(tmp_path, layout):
    """`VehicleLaunch.placement`: each lockstep process runs on the CPU `place_vehicle` gave it."""
    placement = launcher.place_vehicle(1 if layout == "shared" else 0, layout)
    assert placement.plant is not None, "this test needs a machine with two CPUs or more"
    with ProcessGroup(tmp_path, env=subprocess_env()) as group:
        started = start_vehicle(group, VehicleLaunch(tmp_path, placement=placement, sitl_args=("--speed", "0"),
                                                     autopilot_args=("--no-gcs",)))
        assert os.sched_getaffinity(started.sitl.process.pid) == placement.plant
        assert os.sched_getaffinity(started.autopilot.process.pid) == placement.autopilot

"""`avvms.launcher.start_vehicle`: the one start-up sequence (plant, then the autopilot on the plant's port),
the argv it gives each child, and a free HIL port lost to another process retried with a new one."""

from __future__ import annotations

import socket
from pathlib import Path

from avvms import launcher
from avvms.launcher import ProcessGroup, VehicleLaunch, child_args, start_vehicle
from tests.helpers import subprocess_env


def test_child_args_give_every_child_the_instance_and_log_dir():
    launch = VehicleLaunch(Path("/logs"), hil="tcp://127.0.0.1:5000", instance=2, gcs="udpout://127.0.0.1:6000",
                           sitl_args=("--seed", "3"), autopilot_args=("--no-gcs",), bridge_args=("--namespace", "x"))
    args = child_args(launch, launch.hil)
    assert args["sitl"] == ["sitl", "--hil", "tcp://127.0.0.1:5000", "--instance", "2", "--log-dir", "/logs",
                            "--seed", "3"]
    assert args["autopilot"] == ["autopilot", "--hil", "tcp://127.0.0.1:5000", "--gcs", "udpout://127.0.0.1:6000",
                                 "--instance", "2", "--log-dir", "/logs", "--no-gcs"]
    assert args["bridge"] == ["bridge", "--instance", "2", "--log-dir", "/logs", "--namespace", "x"]
    assert "bridge" not in child_args(VehicleLaunch(Path("/logs")), "tcp://127.0.0.1:5000")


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

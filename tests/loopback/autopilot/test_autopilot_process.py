"""The `avvms autopilot` process against the real `avvms sitl` over the lockstep HIL link (issue 3 item 1)."""

from __future__ import annotations

import re
import subprocess
import sys

from avvms.ports import LOOPBACK, free_udp_port
from tests.support.processes import REPO_ROOT, start_sitl, subprocess_env
from tests.support.vehicle_time import VehicleClock


def _start_autopilot(url: str, log_path, *extra: str) -> subprocess.Popen:
    log = open(log_path, "w")
    proc = subprocess.Popen([sys.executable, "-m", "avvms", "autopilot", "--hil", url, *extra], stdout=log,
                            stderr=subprocess.STDOUT, env=subprocess_env(), cwd=REPO_ROOT)
    log.close()
    return proc


def _steps_served(sitl) -> int:
    sitl.stop()
    found = re.findall(r"after (\d+) steps", sitl.stderr_text())
    assert found, sitl.stderr_text()[-2000:]
    return int(found[-1])


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_autopilot_runs_in_lockstep_and_survives_a_plant_restart(sitl, tmp_path):
    gcs_port = free_udp_port()
    clock = VehicleClock.listen(gcs_port)  # the autopilot's time_boot_ms is the plant's clock
    first = sitl()
    autopilot = _start_autopilot(first.url, tmp_path / "autopilot.log", "--gcs", f"udpout://{LOOPBACK}:{gcs_port}")
    try:
        first.wait_for_log("connected", timeout_s=30)
        clock.wait_s(2.0)  # 2 s of vehicle time served
        served_first = _steps_served(first)
        assert served_first > 20  # the plant stepped only on the autopilot's lockstep answers
        assert autopilot.poll() is None  # the plant went away: the autopilot keeps running
        # a new plant on the same port: the autopilot reconnects and the new run advances
        second = start_sitl(["--speed", "0", "--hil", first.url], tmp_path / "sitl-second")
        try:
            second.wait_for_log("connected", timeout_s=30)
            clock.wait_s(2.0)  # the new run's clock starts again from 0: the wait counts from its time
            assert _steps_served(second) > 20
        finally:
            second.stop()
        assert autopilot.poll() is None
    finally:
        _stop(autopilot)
        clock.close()
    log = (tmp_path / "autopilot.log").read_text()
    assert log.count("HIL link connected") >= 2, log[-2000:]


def test_autopilot_refuses_a_bad_vehicle_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[body]\nmass_kg = -1\n')
    proc = subprocess.run([sys.executable, "-m", "avvms", "autopilot", "--vehicle", str(bad)], env=subprocess_env(),
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "body.mass_kg" in proc.stderr

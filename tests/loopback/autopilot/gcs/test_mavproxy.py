"""Real MAVProxy 1.8.75, scripted through stdin, against the GcsServer + kinematic test vehicle."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from autopilot.modes import navigation as nav
from tests.loopback.autopilot.gcs.conftest import Harness

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy not installed")
def test_mavproxy_arm_mode_params_wp(tmp_path):
    h = Harness(tmp_path, second_link=True)
    home = tmp_path / "home"
    home.mkdir()
    proc = subprocess.Popen([sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{h.second_port}", "--no-state",
                             "--mav20"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, cwd=tmp_path, env=dict(os.environ, HOME=str(home)))
    try:
        for cmd in ["arm throttle", "long MAV_CMD_DO_SET_MODE 1 4 5", "param show MIS_TAKEOFF_ALT",
                    "param set MIS_TAKEOFF_ALT 3.5", "wp list", "param show NAV_DLL_ACT"]:
            time.sleep(2.0 if cmd == "arm throttle" else 1.0)
            proc.stdin.write(cmd + "\n")
            proc.stdin.flush()
        time.sleep(1.5)
    finally:
        proc.terminate()
        out = proc.communicate(timeout=15)[0]
        h_state = (h.vehicle.armed, h.vehicle.mode, h.params.get("MIS_TAKEOFF_ALT"))
        h.close()
    assert "COMPONENT_ARM_DISARM: ACCEPTED" in out and "ARMED" in out, out[-3000:]
    assert "DO_SET_MODE: ACCEPTED" in out and "Mode RTL" in out  # MAVProxy decodes our custom_mode as PX4
    assert h_state == (True, nav.RTL, 3.5), out[-3000:]
    assert re.search(r"Received \d+ parameters", out)  # MAVFTP NAK → PARAM_REQUEST_LIST fallback
    assert re.search(r"MIS_TAKEOFF_ALT\s+2\.5", out)
    assert re.search(r"NAV_DLL_ACT\s+2\b", out)  # bytewise INT32 decoded as 2, not 2.8e-45
    assert "Requesting 0 waypoints" in out

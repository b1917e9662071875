"""`--param NAME=VALUE` (avvms/param_overrides.py) through the real command lines: `avvms sim` hands the values to its
autopilot, which answers them over MAVLink (PARAM_REQUEST_READ); a bad value or name is refused with a message
naming it before any process starts. (`avvms scenario run` recording them in report.json: test_paper.py.)"""

from __future__ import annotations

import subprocess
import sys

from autopilot.params.store import ParamType, decode_wire
from tests.loopback.avvms.conftest import SimProcess, gcs_of
from tests.support.processes import REPO_ROOT, subprocess_env


def test_sim_param_values_reach_the_autopilot(tmp_path):
    sim = SimProcess(tmp_path, "--no-bridge", "--speed", "0", "--param", "MPC_XY_CRUISE=3.5", "--param",
                     "NAV_DLL_ACT=hold")
    try:
        sim.wait_running()
        with gcs_of(sim) as gcs:
            values = {}
            for name in ("MPC_XY_CRUISE", "NAV_DLL_ACT"):
                gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
                msg = gcs.wait("PARAM_VALUE", lambda m, name=name: m.param_id == name, timeout_s=10.0)
                assert msg is not None, name
                values[name] = decode_wire(msg.param_value, ParamType(msg.param_type))
        assert values == {"MPC_XY_CRUISE": 3.5, "NAV_DLL_ACT": 1.0}
    finally:
        assert sim.stop() == 0


def test_a_bad_param_is_refused_before_any_process_starts(tmp_path):
    """Three command lines at once (each a usage error, exit 2): the message names the problem, and nothing was
    started (no output or log directory)."""
    runs = {"scenario": ["scenario", "run", "paper", "--param", "MPC_XY_CRUISE=99", "--out", str(tmp_path / "sc")],
            "campaign": ["campaign", "run", "paper", "--param", "CTRL_TYPE=1", "--out", str(tmp_path / "ca")],
            "autopilot": ["autopilot", "--no-gcs", "--param", "NAV_DLL_ACT=3"]}
    procs = {name: subprocess.Popen([sys.executable, "-m", "avvms", *argv], cwd=REPO_ROOT, env=subprocess_env(),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name, argv in runs.items()}
    results = {name: (p.wait(timeout=60), p.communicate()[1]) for name, p in procs.items()}
    assert results["scenario"][0] == 2 and "MPC_XY_CRUISE: 99 outside [0.1, 20]" in results["scenario"][1]
    assert results["campaign"][0] == 2 and "--param CTRL_TYPE" in results["campaign"][1]
    assert results["autopilot"][0] == 2 and "--param needs a parameter file" in results["autopilot"][1]
    assert not (tmp_path / "sc").exists() and not (tmp_path / "ca").exists()

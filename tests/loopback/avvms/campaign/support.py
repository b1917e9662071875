"""Shared by the campaign tests: start `python -m avvms campaign run paper` (the shortened scenario) as a real
subprocess, read what it wrote."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from tests.support.processes import REPO_ROOT, subprocess_env

DURATION_S = 14.0  # vehicle seconds: the paper's land phase (t = 1.2 ... 13.2 s) flown to its end, then cut
CAMPAIGN_TIMEOUT_S = 400.0


def start_campaign(out: Path, *flags: str, env: dict[str, str] | None = None) -> subprocess.Popen:
    """`avvms campaign run paper --duration DURATION_S --out OUT FLAGS...` (in `env`, default `subprocess_env()`);
    its output goes to OUT.<n>.log."""
    out.parent.mkdir(parents=True, exist_ok=True)
    n = len(list(out.parent.glob(f"{out.name}.*.log")))
    log = open(out.parent / f"{out.name}.{n}.log", "wb")  # noqa: SIM115 - owned by the child
    argv = [sys.executable, "-m", "avvms", "campaign", "run", "paper", "--duration", str(DURATION_S),
            "--out", str(out), *flags]
    proc = subprocess.Popen(argv, cwd=REPO_ROOT, env=env or subprocess_env(), stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL)
    log.close()
    proc.log_path = Path(log.name)  # type: ignore[attr-defined]
    return proc


def finish(proc: subprocess.Popen, timeout_s: float = CAMPAIGN_TIMEOUT_S) -> tuple[int, str]:
    """Wait for the campaign to exit (killed at `timeout_s`); returns its exit code and output."""
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    return proc.returncode, proc.log_path.read_text(errors="replace")  # type: ignore[attr-defined]


def run_campaign(out: Path, *flags: str) -> tuple[int, str, float]:
    """Run a campaign to its end: exit code, output, wall time (s)."""
    t0 = time.monotonic()
    code, text = finish(start_campaign(out, *flags))
    return code, text, time.monotonic() - t0


def load(out: Path) -> dict:
    return json.loads((out / "campaign.json").read_text())


def runs_by_key(campaign: dict) -> dict[str, dict]:
    return {r["key"]: r for r in campaign["runs"]}


RAY_READY = "Ray runtime started"
RAY_PORT_FLAGS = ("--port", "--node-manager-port", "--object-manager-port", "--dashboard-port",
                  "--dashboard-agent-listen-port", "--dashboard-agent-grpc-port", "--runtime-env-agent-port",
                  "--metrics-export-port")  # every port of the head node: free ones, none of Ray's fixed defaults


def ray_env(temp_dir: Path) -> dict[str, str]:
    """The environment of the test's Ray cluster and of the campaign that uses it: this checkout importable, the
    cluster's token in `temp_dir`, and Ray kept on the loopback address (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0: a
    single-node cluster whose node address stays 127.0.0.1 instead of being resolved to the machine's IP)."""
    return subprocess_env() | {"RAY_AUTH_TOKEN_PATH": str(temp_dir / "auth_token"),
                               "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}

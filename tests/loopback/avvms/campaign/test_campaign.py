"""Issue 11 items 3, 4, 7: `avvms campaign run`, real processes over the real links, on the local pool and on a
real local Ray cluster (127.0.0.1 only).

Local: one campaign of 2 seeds x 2 controllers of the shortened paper scenario (`--duration`, the land phase) with
two workers; the test SIGKILLs one run's autopilot mid-flight: that run is recorded as failed with its reason, the
others finish, and `--resume` reruns only it. Then campaign.json and campaign.csv are complete and the statistics
are those of the per-run figures. Ray: the test starts a head node (`ray start --head --block` on 127.0.0.1, free
ports, a temporary directory and token), runs 2 seeds as Ray tasks and stops it; the seed flown by both executors
gives the same campaign row. Measured on the shared 2-core machine (other sessions running): local campaign
~66 s (3 seeds; 2 seeds since issue 12, for the suite's time: ~45 s), resume ~23 s, Ray start ~5 s, Ray campaign ~23 s.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from avvms.ports import free_tcp_port
from avvms.scenarios.report import PAPER_BOUNDS
from tests.loopback.avvms.campaign.support import (
    RAY_PORT_FLAGS,
    RAY_READY,
    finish,
    load,
    ray_env,
    run_campaign,
    runs_by_key,
    start_campaign,
)
from tests.loopback.avvms.conftest import pids_mentioning, proc_cmdline, wait_until

SEEDS, CONTROLLERS = (1, 2), ("smc", "pid")
SEED_RANGE = f"{SEEDS[0]}-{SEEDS[-1]}"
KILLED = "pid-seed1"  # a run of the first wave: its slot frees early


def _autopilot_pid(run_dir: Path) -> int | None:
    """The pid of the run's autopilot process (its command line names the run directory), once it has written
    its first block of rows (mid-flight)."""
    csv_path = run_dir / "pid" / "timeseries.csv"
    if not csv_path.exists() or csv_path.stat().st_size < 10_000:
        return None
    pids = [pid for pid, argv in pids_mentioning(str(run_dir)).items() if argv[3:4] == ["autopilot"]]
    return pids[0] if pids else None


@pytest.fixture(scope="module")
def killed_then_resumed(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("campaign") / "out"
    t0 = time.monotonic()
    proc = start_campaign(out, "--seeds", SEED_RANGE, "--controller", ",".join(CONTROLLERS), "--workers", "2")
    pid = wait_until(lambda: _autopilot_pid(out / "runs" / "pid" / "seed1"), timeout=300.0, poll=0.1)
    assert pid, f"no autopilot of {KILLED} mid-flight:\n{proc.log_path.read_text()[-3000:]}"
    os.kill(pid, signal.SIGKILL)
    proc.wait(400.0)
    first = {"code": proc.returncode, "output": proc.log_path.read_text(), "wall_s": time.monotonic() - t0,
             "campaign": load(out), "results_mtime": {p.name: p.stat().st_mtime_ns
                                                      for p in (out / "results").glob("*.json")}}
    code, text, wall = run_campaign(out, "--seeds", SEED_RANGE, "--controller", ",".join(CONTROLLERS), "--workers", "2",
                                    "--resume")
    print(f"campaign {first['wall_s']:.1f} s wall, resume {wall:.1f} s wall")
    return {"out": out, "killed_pid": pid, "first": first,
            "resumed": {"code": code, "output": text, "wall_s": wall, "campaign": load(out)}}


def test_a_killed_autopilot_is_a_failed_run_and_the_campaign_goes_on(killed_then_resumed):
    first = killed_then_resumed["first"]
    assert first["code"] == 1, first["output"][-3000:]  # 1: a run failed
    runs = runs_by_key(first["campaign"])
    assert set(runs) == {f"{c}-seed{s}" for s in SEEDS for c in CONTROLLERS}
    failed = runs[KILLED]
    assert failed["status"] == "failed" and failed["success"] is False
    assert "autopilot exited with -9" in failed["reason"], failed["reason"]
    assert all(r["status"] == "ok" for k, r in runs.items() if k != KILLED), first["output"][-3000:]
    assert first["campaign"]["summary"]["pid"]["failed"] == 1
    assert f"{KILLED} failed" in first["output"]  # the plain progress line of a non-TTY stderr


def test_resume_reruns_only_the_failed_run(killed_then_resumed):
    first, resumed = killed_then_resumed["first"], killed_then_resumed["resumed"]
    assert resumed["code"] == 0, resumed["output"][-3000:]
    out = killed_then_resumed["out"]
    mtimes = {p.name: p.stat().st_mtime_ns for p in (out / "results").glob("*.json")}
    changed = {name for name in mtimes if mtimes[name] != first["results_mtime"][name]}
    assert changed == {f"{KILLED}.json"}
    assert "1 to run on local" in resumed["output"]
    assert all(r["status"] == "ok" for r in resumed["campaign"]["runs"])


def report_factors(result: dict) -> dict:
    """The drawn factors in the run's own report.json."""
    return json.loads((Path(result["run_dir"]) / "report.json").read_text())["drawn_factors"]


def test_campaign_json_and_csv_are_complete(killed_then_resumed):
    campaign = killed_then_resumed["resumed"]["campaign"]
    assert campaign["executor"] == "local" and campaign["scenario"] == "paper"
    assert campaign["seeds"] == list(SEEDS) and campaign["controllers"] == list(CONTROLLERS)
    assert campaign["worker_cpus"] == [[c] for c in sorted(os.sched_getaffinity(0))[:2]]
    assert campaign["bounds"] == PAPER_BOUNDS
    worker_pids = set()
    for r in campaign["runs"]:
        assert r["phases_scored"] == ["land"] and r["duration_s"] == 14.0
        assert 13.5 < r["sim_s"] <= 14.0 and r["wall_s"] > 0 and r["host"]
        assert r["figures"]["land.duration_s"] == pytest.approx(12.0, abs=0.02)
        assert 0 < r["figures"]["land.vehicle_pos_err_max_m"] < 0.05
        assert 0.8 <= r["factors"]["body_mass"] <= 1.2 and len(r["factors"]) == 53  # the plant's draw, flattened
        assert r["factors"]["link_mass.5"] == report_factors(r)["link_mass"][5]
        worker_pids.add(r["worker_pid"])
        report = json.loads((Path(r["run_dir"]) / "report.json").read_text())
        assert report["controllers"][r["controller"]]["phases_not_scored"] == ["air", "water"]
    assert len(worker_pids) == len(SEEDS) * len(CONTROLLERS)  # one worker process per run
    with open(killed_then_resumed["out"] / "campaign.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(int(r["seed"]), r["controller"]) for r in rows] == [(s, c) for s in SEEDS for c in CONTROLLERS]
    by_key = runs_by_key(campaign)
    for row in rows:
        figures = by_key[row["key"]]["figures"]
        for name, value in figures.items():
            assert float(row[name]) == value
    assert (killed_then_resumed["out"] / "errors_land.png").stat().st_size > 5000
    assert (killed_then_resumed["out"] / "factors_land.png").stat().st_size > 5000


def test_statistics_are_those_of_the_runs(killed_then_resumed):
    campaign = killed_then_resumed["resumed"]["campaign"]
    for controller in CONTROLLERS:
        runs = [r for r in campaign["runs"] if r["controller"] == controller]
        summary = campaign["summary"][controller]
        assert summary["runs"] == summary["ok"] == len(SEEDS) and summary["failed"] == 0
        for name, stats in summary["figures"].items():
            values = np.array([r["figures"][name] for r in runs])
            assert stats["n"] == len(SEEDS)
            assert stats["median"] == pytest.approx(np.median(values), rel=1e-12)
            assert stats["p95"] == pytest.approx(np.percentile(values, 95), rel=1e-12)
            assert stats["worst"] == values.max()
        bounds = PAPER_BOUNDS["land"]
        ok = [all(r["figures"][f"land.{k}"] <= b for k, b in bounds.items()) for r in runs]
        assert summary["success_rate"] == pytest.approx(sum(ok) / len(SEEDS))
        for k, b in bounds.items():
            assert summary["figures"][f"land.{k}"]["success_rate"] == pytest.approx(
                np.mean([r["figures"][f"land.{k}"] <= b for r in runs]))
        assert [r["success"] for r in runs] == ok


def test_the_table_command_prints_the_campaigns_medians_and_p95(killed_then_resumed):
    out = killed_then_resumed["out"]
    campaign = killed_then_resumed["resumed"]["campaign"]
    proc = subprocess.run([sys.executable, "-m", "avvms", "campaign", "table", str(out)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].split("|")[3:-2] == [f" {c} " for c in CONTROLLERS]
    row = next(line for line in lines if line.startswith("| land | vehicle position, max |"))
    for controller, cell in zip(CONTROLLERS, row.split("|")[3:-2]):
        stats = campaign["summary"][controller]["figures"]["land.vehicle_pos_err_max_m"]
        assert cell.strip() == f"{stats['median'] * 1e3:.3g} mm / {stats['p95'] * 1e3:.3g} mm"
    assert row.split("|")[-2].strip() == f"{PAPER_BOUNDS['land']['vehicle_pos_err_max_m'] * 1e3:.3g} mm"
    assert not any(line.startswith("| air |") for line in lines)  # --duration: the land phase only
    assert lines[-1].startswith("| — | runs within every bound | ")


@pytest.fixture(scope="module")
def ray_cluster():
    """A one-node Ray cluster on 127.0.0.1 (2 CPUs), its processes stopped and checked gone afterwards."""
    temp_dir = Path(tempfile.mkdtemp(prefix="avvms-ray-", dir="/tmp"))  # short: Ray's socket paths live under it
    (temp_dir / "auth_token").write_text(os.urandom(32).hex())
    env = ray_env(temp_dir)
    ports = {flag: free_tcp_port() for flag in RAY_PORT_FLAGS}
    argv = [sys.executable, "-m", "ray.scripts.scripts", "start", "--head", "--block", "--node-ip-address",
            "127.0.0.1", "--num-cpus", "2", "--temp-dir", str(temp_dir), "--include-dashboard", "false",
            "--disable-usage-stats", "--min-worker-port", "0", "--max-worker-port", "0",
            "--object-store-memory", str(100 * 2**20), *(str(x) for kv in ports.items() for x in kv)]
    log_path = temp_dir / "ray-start.log"
    t0, cluster = time.monotonic(), {"worker_pids": set()}
    with open(log_path, "wb") as log:
        head = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        wait_until(lambda: RAY_READY in log_path.read_text() or head.poll() is not None, timeout=120.0, poll=0.2)
        assert head.poll() is None, log_path.read_text()[-3000:]
        print(f"ray start {time.monotonic() - t0:.1f} s wall")
        raylets = [pid for pid, argv in pids_mentioning(str(temp_dir)).items() if argv[0].endswith("/raylet")]
        assert len(raylets) == 1, pids_mentioning(str(temp_dir))
        cluster = {"address": f"127.0.0.1:{ports['--port']}", "env": env, "worker_pids": set(),
                   "raylet_pid": raylets[0]}
        yield cluster
    finally:
        # the head's children name the temp dir; its workers (retitled "ray::...") the tests add
        pids = set(pids_mentioning(str(temp_dir))) | cluster["worker_pids"]
        head.send_signal(signal.SIGTERM)  # --block: the head stops every Ray process it started
        try:
            head.wait(60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()
        alive = lambda: {pid for pid in pids if proc_cmdline(pid)}  # noqa: E731
        left = wait_until(lambda: not alive(), timeout=30.0, poll=0.2) is False
        for pid in alive():
            os.kill(pid, signal.SIGKILL)
        shutil.rmtree(temp_dir, ignore_errors=True)
        assert not left, "Ray processes outlived the head node"


def test_ray_runs_are_ray_tasks_and_give_the_local_rows(ray_cluster, killed_then_resumed, tmp_path):
    out = tmp_path / "ray"
    t0 = time.monotonic()
    proc = start_campaign(out, "--seeds", "1-2", "--controller", "smc", "--ray", ray_cluster["address"],
                          env=ray_cluster["env"])
    driver = proc.pid
    code, text = finish(proc)
    print(f"ray campaign {time.monotonic() - t0:.1f} s wall")
    assert code == 0, text[-3000:]
    campaign = load(out)
    assert campaign["executor"] == "ray" and campaign["ray_address"] == ray_cluster["address"]
    runs = runs_by_key(campaign)
    assert set(runs) == {"smc-seed1", "smc-seed2"}
    for r in runs.values():
        assert r["status"] == "ok" and r["executor"] == "ray", r["reason"]
        assert r["worker_pid"] != driver and r["host"]
        assert r["ray"]["node_ip"] == "127.0.0.1" and len(r["ray"]["task_id"]) > 20
        ray_cluster["worker_pids"].add(r["worker_pid"])
        assert r["ray"]["worker_parent_pid"] == ray_cluster["raylet_pid"]  # a worker of this cluster's raylet
    assert len({r["ray"]["task_id"] for r in runs.values()}) == 2
    # the same seed flown by the local pool and by Ray: the same row (every figure equal)
    local = runs_by_key(killed_then_resumed["resumed"]["campaign"])["smc-seed1"]
    same = ("figures", "phases_scored", "sim_s", "truth_join", "factors", "seed", "controller", "estimator")
    assert {k: runs["smc-seed1"][k] for k in same} == {k: local[k] for k in same}

"""Files that survive SIGKILL (issue 12 item 7, docs/crash_safety.md §2-§3): the autopilot is killed again and
again in the middle of bursts of PARAM_SETs and of mission uploads and started again on the same --log-dir.
params.json and mission.json must always parse and hold one whole version (the previous or the new one, never a
mix), and the appended .tlog must read back with pymavlink's mavutil, without bad data, up to its last flush. A
SIGTERM of `avvms sim` loses nothing."""

from __future__ import annotations

import csv
import json
import math
import random
import signal
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil

from autopilot.gcs.tlog import FLUSH_PERIOD_S
from autopilot.mission.store import Cmd, MissionItem
from avvms.launcher import AUTOPILOT_READY, ProcessGroup, VehicleLaunch, start_vehicle
from avvms.ports import LOOPBACK, free_tcp_port, free_udp_port
from avvms.scenarios.gcs_client import GcsClient
from mav_bridge.frames import Frame
from mav_bridge.streams import estimator_converged
from tests.support.processes import subprocess_env
from tests.support.vehicle_time import VehicleClock

KILLS = 4  # two during parameter bursts, two during mission uploads (each restart ~3 s of wall time)
DEFAULT_CRUISE_M_S = 2.0  # MPC_XY_CRUISE's default


def _cruise(i: int) -> float:
    """The i-th MPC_XY_CRUISE value of the bursts (float32-exact, distinct, within the bounds 0.1..20)."""
    return 0.5 + 0.0625 * i  # i < 300


def _mission(generation: int) -> list[MissionItem]:
    """Mission `generation`: 3 + generation waypoints, each marked with its generation in param1."""
    return [MissionItem(seq=i, frame=int(Frame.LOCAL_NED), command=int(Cmd.NAV_WAYPOINT), param1=float(generation),
                        x=int(i * 1e4), z=0.0) for i in range(3 + generation)]


class Vehicle:
    """The plant and an autopilot on `log_dir`, killed and restarted by the test; a GCS on its GCS port."""

    def __init__(self, group: ProcessGroup, log_dir):
        self.group, self.log_dir, self.starts = group, log_dir, 1
        port = free_udp_port()
        launch = VehicleLaunch(log_dir, gcs=f"udpout://{LOOPBACK}:{port}", api=f"udpout://{LOOPBACK}:{free_udp_port()}",
                               bridge_out=f"udpout://{LOOPBACK}:{free_udp_port()}", sitl_args=("--speed", "2"))
        self.autopilot = start_vehicle(group, launch).autopilot
        self.gcs = GcsClient(port)

    def ready(self) -> None:
        """Its heartbeat seen and its .tlog grown by a flush of this run (records reach the file every
        FLUSH_PERIOD_S of wall time)."""
        tlog = self.log_dir / "autopilot.tlog"
        size = tlog.stat().st_size if tlog.exists() else 0
        assert self.gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1, timeout_s=60.0) is not None
        deadline = time.monotonic() + 10.0 * FLUSH_PERIOD_S
        while tlog.stat().st_size == size and time.monotonic() < deadline:
            self.gcs.recv(timeout_s=0.1)
        assert tlog.stat().st_size > size

    def kill(self) -> float:
        """SIGKILL the autopilot; returns the wall clock (time.time(), s) of the kill."""
        self.autopilot.process.kill()
        self.autopilot.process.wait()
        return time.time()

    def restart(self) -> None:
        self.autopilot = self.group.start(f"autopilot-{self.starts}", self.autopilot.argv[3:])
        self.starts += 1
        self.group.wait_ready(self.autopilot.name, AUTOPILOT_READY)
        self.gcs.drain()
        self.ready()


@pytest.fixture
def vehicle(tmp_path):
    with ProcessGroup(tmp_path, env=subprocess_env()) as group:
        v = Vehicle(group, tmp_path / "ap")
        try:
            v.ready()
            yield v
        finally:
            v.gcs.close()


def _param_burst(v: Vehicle, first: int, kill_after: int) -> float:
    """PARAM_SET MPC_XY_CRUISE to _cruise(first), _cruise(first + 1), ... every 2 ms; SIGKILL after `kill_after`."""
    for i in range(first, first + kill_after):
        v.gcs.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", _cruise(i), 9)
        time.sleep(0.002)
    return v.kill()


def _upload_loop(v: Vehicle, first: int, kill_after_s: float) -> float:
    """Upload missions `first`, `first` + 1, ... back to back; SIGKILL after `kill_after_s` of wall time."""
    killed: list[float] = []
    timer = threading.Timer(kill_after_s, lambda: killed.append(v.kill()))
    timer.start()
    generation = first
    try:
        while not killed:
            try:
                v.gcs.upload_mission(_mission(generation % 8), timeout_s=1.0)
            except TimeoutError:  # the autopilot died mid-upload
                break
            generation += 1
    finally:
        timer.join()
    return killed[0]


def _check_files(v: Vehicle, keys: set[str]) -> tuple[float, int]:
    """params.json and mission.json parse and are whole; returns (MPC_XY_CRUISE, mission generation)."""
    params = json.loads((v.log_dir / "params.json").read_text())
    assert set(params) == keys  # every parameter of the store, none torn off
    cruise = params["MPC_XY_CRUISE"]
    assert cruise == DEFAULT_CRUISE_M_S or any(cruise == _cruise(i) for i in range(300))
    generation = -1
    mission_file = v.log_dir / "mission.json"
    if mission_file.exists():
        items = json.loads(mission_file.read_text())["0"]
        generation = int(items[0]["param1"])
        assert len(items) == 3 + generation and all(it["param1"] == generation for it in items)  # one whole upload
        assert [it["seq"] for it in items] == list(range(len(items)))
    return cruise, generation


def _tlog_records(v: Vehicle) -> list:
    """Every message of the vehicle's appended .tlog (`_tlog_records_at`)."""
    return _tlog_records_at(v.log_dir / "autopilot.tlog")


def _tlog_records_at(path) -> list:
    """Every message of the .tlog at `path`, read by mavutil (none may be bad data)."""
    log = mavutil.mavlink_connection(str(path), dialect="common")
    messages = []
    while (m := log.recv_match()) is not None:
        messages.append(m)
    log.close()
    assert not [m for m in messages if m.get_type() == "BAD_DATA"]
    return messages


def test_sigkill_during_param_sets_and_mission_uploads_keeps_whole_files(vehicle):
    rng = random.Random(12)
    v = vehicle
    v.gcs.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", _cruise(0), 9)
    assert v.gcs.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE", timeout_s=5.0) is not None
    keys = set(json.loads((v.log_dir / "params.json").read_text()))
    counted, seen_generations, seen_values, cut_short = 0, set(), set(), 0
    for k in range(KILLS):
        if k % 2 == 0:
            killed_at = _param_burst(v, 1 + 60 * k, rng.randint(10, 50))
        else:
            killed_at = _upload_loop(v, 8 * k, rng.uniform(0.3, 1.2))
        cruise, generation = _check_files(v, keys)
        seen_values.add(cruise)
        seen_generations.add(generation)
        messages = _tlog_records(v)
        last_s = max(m._timestamp for m in messages)
        assert killed_at - last_s < FLUSH_PERIOD_S + 0.5  # what reached the file: up to the last flush
        assert len(messages) > counted  # the restarts append; the earlier runs' records stay readable
        counted = len(messages)
        cut_short += bool(list(v.log_dir.glob("*.tmp")))  # killed inside a save: its temporary is left
        v.restart()
        assert not list(v.log_dir.glob("*.tmp"))  # the restarted autopilot discarded it
        v.gcs.mav.param_request_read_send(1, 1, b"MPC_XY_CRUISE", -1)
        reloaded = v.gcs.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE", timeout_s=5.0)
        assert reloaded is not None and reloaded.param_value == cruise  # the restart loads what the file holds
    print(f"crash safety: {KILLS} kills ({cut_short} inside a save), parameter values kept {sorted(seen_values)}, "
          f"mission generations {sorted(seen_generations)}, {counted} tlog records")
    assert len(seen_values) >= 2 and max(seen_generations) >= 0  # the bursts did change the files


def test_sigterm_of_avvms_sim_loses_nothing(tmp_path):
    """`avvms sim --no-bridge` flying, then SIGTERM: exit code 0 and every log whole to its end (docs/crash_safety.md
    §4): the truth log has every 8 ms step up to the last the GCS saw, the .tlog reads back to the stop, the
    parameters parse."""
    gcs_port, api_port, out_port = free_udp_port(), free_udp_port(), free_udp_port()
    cmd = [sys.executable, "-m", "avvms", "sim", "--no-bridge", "--domain", "fly", "--speed", "2", "--log-dir",
           str(tmp_path), "--hil", f"tcp://{LOOPBACK}:{free_tcp_port()}", "--gcs", f"udpout://{LOOPBACK}:{gcs_port}",
           "--api", f"udpout://{LOOPBACK}:{api_port}", "--bridge-out", f"udpout://{LOOPBACK}:{out_port}"]
    out = open(tmp_path / "sim.out", "wb")  # noqa: SIM115 - closed in finally
    sim = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=subprocess_env())
    gcs = GcsClient(gcs_port)
    try:
        assert gcs.wait("ESTIMATOR_STATUS", lambda m: estimator_converged(m.flags), timeout_s=90.0) is not None
        assert gcs.command_ack(400, 1).result == 0  # arm
        assert gcs.command_ack(22, 0, 0, 0, math.nan, math.nan, math.nan, 1.5).result == 0  # take off
        gcs.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", _cruise(16), 9)  # saved at once (no flush at the stop)
        assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE", timeout_s=5.0) is not None
        clock = VehicleClock(gcs.conn)
        clock.wait_s(2.0)
        last_seen_s = clock.now_s()
        sim.send_signal(signal.SIGTERM)
        stopped_at = time.time()
        assert sim.wait(timeout=30) == 0, (tmp_path / "sim.out").read_text()[-2000:]
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
        gcs.close()
        out.close()
    assert "all 2 children exited 0" in (tmp_path / "sim.out").read_text()
    logs = tmp_path / "vehicle0"
    with open(logs / "truth.csv", newline="") as f:
        t = [float(row["t_s"]) for row in csv.DictReader(f)]
    steps = [b - a for a, b in zip(t, t[1:], strict=False)]
    assert t[-1] >= last_seen_s and max(steps) < 0.0081 and min(steps) > 0.0079  # every step, to the end
    messages = _tlog_records_at(logs / "autopilot.tlog")
    assert max(m._timestamp for m in messages) > stopped_at - 0.5  # written until the stop, not a flush before
    assert any(m.get_type() == "COMMAND_ACK" for m in messages)
    assert json.loads((logs / "params.json").read_text())["MPC_XY_CRUISE"] == _cruise(16)
    assert "signal 15: stopping" in (logs / "autopilot.log").read_text()

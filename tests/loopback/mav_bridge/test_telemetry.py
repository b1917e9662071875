"""`avvms telemetry`: the real CLI against the real bridge; the table's rate and rendering."""

from __future__ import annotations

import json
import subprocess
import sys
import time

from mav_bridge.telemetry import StreamStats, TelemetryTable, summarize
from tests.loopback.mav_bridge.conftest import BridgeProcess, Sender, send_heartbeat
from tests.support.processes import REPO_ROOT, subprocess_env


def test_telemetry_json_prints_samples_and_records_them(tmp_path):
    proc = BridgeProcess("--status-period", "0.2")
    sender = Sender(proc.udp_port)
    record, stdout = tmp_path / "telemetry.jsonl", (tmp_path / "stdout").open("w+")
    tele = subprocess.Popen(  # stdout to a file: a full pipe would block the CLI
        [sys.executable, "-m", "avvms", "telemetry", "--json", "--zenoh-connect", proc.zenoh_endpoint,
         "--record", str(record), "--duration", "3"],
        cwd=REPO_ROOT, env=subprocess_env(), stdout=stdout, stderr=subprocess.PIPE, text=True)
    try:
        t_ms = 0
        deadline = time.monotonic() + 20.0
        while tele.poll() is None and time.monotonic() < deadline:
            mav = sender.mav(1)
            send_heartbeat(mav)
            for _ in range(5):
                t_ms += 4
                mav.attitude_quaternion_send(t_ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                mav.local_position_ned_send(t_ms, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0)
                time.sleep(0.004)
        _, err = tele.communicate(timeout=10)
        stdout.seek(0)
        out = stdout.read()
    finally:
        if tele.poll() is None:
            tele.kill()
            tele.wait()
        stdout.close()
        sender.close()
        proc.stop()
    assert tele.returncode == 0, err
    lines = [json.loads(line) for line in out.splitlines()]
    keys = {line["key"] for line in lines}
    assert {"avvms/1/pose", "avvms/1/status"} <= keys and "avvms/1/mavlink/HEARTBEAT" not in keys
    assert {"key": "avvms/1/alive", "alive": True} in [{k: v for k, v in line.items() if k != "rx"} for line in lines]
    poses = [line["value"] for line in lines if line["key"] == "avvms/1/pose"]
    assert len(poses) > 50 and poses[-1]["position_ned"] == [1.0, 2.0, 3.0]
    # pose is a best-effort (CongestionControl.DROP) stream: while the CLI's subscription is being established one
    # early sample can be lost (seen once under CI load: seq 53, 55, 56, ...); after its first samples no sample
    # may be lost or reordered
    established = [p["seq"] for p in poses[5:]]
    assert established == list(range(established[0], established[0] + len(established)))
    assert sorted(p["seq"] for p in poses[:6]) == [p["seq"] for p in poses[:6]]
    recorded = [json.loads(line) for line in record.read_text().splitlines()]
    assert [r["value"] for r in recorded] == [line["value"] for line in lines if "value" in line]


def test_rate_over_the_window():
    stats = StreamStats()
    for i in range(101):
        stats.add({"x": i}, 10.0 + i * 0.01)  # 100 Hz for 1 s
    assert abs(stats.rate_hz(11.0) - 100.0) < 1e-6
    assert stats.rate_hz(20.0) == 0.0  # silent for longer than the window


def test_table_lists_streams_and_presence():
    table = TelemetryTable()
    table.on_sample("avvms/1/pose", {"t": 1.23456789, "seq": 4, "q": [1.0, 0.0, 0.0, 0.0]}, 5.0)
    table.on_liveliness("avvms/1/alive", True)
    text = table.render(5.5, width=100)
    assert "avvms/1/pose" in text and '"t":1.235' in text and "seq" not in text
    assert "ALIVE" in text and all(len(line) <= 100 for line in text.splitlines())
    assert summarize({"a": "x" * 50}, 10) == '{"a":"xxx…'


def test_sigterm_stops_telemetry_blocked_on_a_full_stdout_pipe():
    proc = BridgeProcess()
    sender = Sender(proc.udp_port)
    tele = subprocess.Popen(  # stdout is never read: the pipe fills and the CLI blocks writing
        [sys.executable, "-m", "avvms", "telemetry", "--json", "--zenoh-connect", proc.zenoh_endpoint],
        cwd=REPO_ROOT, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        mav = sender.mav(1)
        send_heartbeat(mav)  # binds the bridge's input to this sender (else it admits nothing)
        for i in range(1000):  # ~300 kB of JSON lines, several times a pipe buffer
            mav.attitude_quaternion_send(i, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            time.sleep(0.002)
        assert tele.poll() is None
        tele.terminate()
        assert tele.wait(timeout=10) == 0
    finally:
        if tele.poll() is None:
            tele.kill()
            tele.wait()
        tele.stdout.close()
        sender.close()
        proc.stop()

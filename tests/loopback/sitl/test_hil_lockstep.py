"""Lockstep protocol of `avvms sitl` over real TCP: sim-time stamps, waiting and re-sending without
stepping, pacing, bit-identical streams for one seed, and a reconnecting client resuming the same run."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from autopilot.vehicle.loader import load_description
from avvms.ports import free_port
from mav_bridge.hil import HilCodec
from tests.support.processes import LockstepClient

DESC = load_description()
DRIVE = DESC.drives.bevel_for_domain("drive")
STOW = np.array(DESC.arm.stow_rad)


def policy(frame):
    """Deterministic in the frame: wheels at 30 %, a joint PD on the encoders."""
    torque = 10.0 * (STOW - frame.joints.position_rad) - 1.0 * frame.joints.velocity_rad_s
    return np.full(6, 0.3), DRIVE, torque


def test_waits_resends_identical_bytes_and_steps_one_period_per_answer(sitl):
    proc = sitl("--domain", "drive")
    client = LockstepClient(proc.port)
    first, first_bytes = client.next_frame()
    copies = [client.next_frame() for _ in range(3)]  # silent client: the plant re-sends every ~0.1 s
    assert first.time_usec == 0
    assert all(f.time_usec == 0 and raw == first_bytes for f, raw in copies)
    assert first.gps is not None  # GPS on step 0, 12, 24, ... (10 Hz at 125 Hz)
    last = client.run(24, policy)
    times = [f.time_usec for f in client.steps]
    assert times == [8000 * k for k in range(25)] and last.time_usec == 192000
    assert [f.gps is not None for f in client.steps] == [k % 12 == 0 for k in range(25)]
    client.close()
    assert proc.proc.poll() is None


def test_speed_factor_paces_sim_time(sitl):
    """--speed 0.25: 25 steps of 8 ms take at least 0.8 s of wall time (a lower bound only)."""
    proc = sitl("--domain", "drive", "--speed", "0.25")
    client = LockstepClient(proc.port)
    client.current()
    start = time.monotonic()
    last = client.run(25, policy)
    elapsed = time.monotonic() - start
    client.close()
    assert last.time_usec == 25 * 8000
    assert elapsed >= 0.95 * 25 * 0.008 / 0.25


def test_one_seed_one_byte_stream_even_across_a_reconnect(sitl):
    """Runs A and B (seed 5) give the same bytes step for step although B's client drops out mid-step and a
    new client takes over; seed 6 differs."""
    n, cut = 40, 17
    a = LockstepClient(sitl("--seed", "5").port)
    a.run(n, policy)
    a.close()

    proc_b = sitl("--seed", "5")
    b1 = LockstepClient(proc_b.port)
    waiting = b1.run(cut, policy)
    b1.close()  # disconnect while the plant waits on step `cut`
    b2 = LockstepClient(proc_b.port)
    resumed = b2.run(n - cut, policy)
    b2.close()
    assert b2.steps[0].time_usec == waiting.time_usec == cut * 8000  # same run, same sim time
    assert resumed.time_usec == n * 8000
    stream_a = b"".join(a.step_bytes)
    stream_b = b"".join(b1.step_bytes[:cut] + b2.step_bytes)
    assert b1.step_bytes[cut] == b2.step_bytes[0]  # the re-sent step is byte-identical
    assert stream_a == stream_b

    c = LockstepClient(sitl("--seed", "6").port)
    c.run(n, policy)
    c.close()
    assert len(c.step_bytes) == len(a.step_bytes) and c.step_bytes[0] != a.step_bytes[0]
    parsed = HilCodec().parse(stream_a)
    assert not [m for m in parsed if m.get_type() == "BAD_DATA"]


def test_instance_offsets_the_port_and_logs_go_to_the_log_dir(sitl, tmp_path):
    port = free_port()
    proc = sitl("--hil", f"tcp://127.0.0.1:{port - 3}", "--instance", "3", "--log-dir", str(tmp_path / "logs"))
    assert proc.url == f"tcp://127.0.0.1:{port}"
    client = LockstepClient(proc.port)
    client.run(2, policy)
    client.close()
    proc.stop()
    log = (tmp_path / "logs" / "sitl.log").read_text()
    assert "plant ready" in log and "connected" in log and "stopped at t=0.016 s after 2 steps" in log


def _cpu_s(pid: int) -> float:
    """User + system CPU time (s) of process `pid` so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_lockstep_spin_polls_before_blocking_and_changes_no_byte(sitl, tmp_path):
    """`--lockstep-spin-us 3000`: once a frame is sent the plant polls for the answer for up to 3 ms before it
    blocks (CPU time while a client thinks 4 ms per step), and sends the same frames, re-sends and truth log as
    without the spin."""
    n, spin_us, think_s = 40, 3000, 0.004

    def thinking(frame):
        time.sleep(think_s)
        return policy(frame)

    runs = {}
    for spin in (0, spin_us):
        proc = sitl("--seed", "5", "--lockstep-spin-us", str(spin), "--log-dir", str(tmp_path / str(spin)))
        client = LockstepClient(proc.port)
        first, first_bytes = client.next_frame()
        resent, resent_bytes = client.next_frame()  # silent client: re-sent after ~0.1 s, also while spinning
        assert resent.time_usec == first.time_usec == 0 and resent_bytes == first_bytes
        client.run(5, policy)
        cpu_start = _cpu_s(proc.proc.pid)
        client.run(n, thinking)
        cpu_s = _cpu_s(proc.proc.pid) - cpu_start
        client.close()
        proc.stop()
        log = (tmp_path / str(spin) / "sitl.log").read_text()
        assert f"lockstep spin {spin:g} us" in log
        runs[spin] = (b"".join(client.step_bytes), (tmp_path / str(spin) / "truth.csv").read_bytes(), cpu_s)
    assert len(runs[0][0]) > 0 and runs[spin_us][0] == runs[0][0]
    assert runs[spin_us][1] == runs[0][1]  # the truth log too
    # spinning: up to 3 ms of CPU per step (120 ms); a quarter of it on a loaded machine
    assert runs[spin_us][2] - runs[0][2] > 0.25 * n * spin_us * 1e-6

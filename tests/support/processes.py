"""Test processes: the child environment, the `avvms sitl` subprocess, a pymavlink lockstep HIL client."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avvms.launcher import LOST_PORT, SITL_READY
from avvms.ports import free_port
from mav_bridge.hil import HilCodec, SensorFrame, SensorFrameAssembler

REPO_ROOT = Path(__file__).resolve().parents[2]


def subprocess_env() -> dict[str, str]:
    """Environment for child processes: the repository importable, unbuffered output, no user `ZENOH_CONFIG`
    (the tests choose their own Zenoh endpoints)."""
    env = dict(os.environ)
    env.pop("ZENOH_CONFIG", None)
    env["PYTHONPATH"] = str(REPO_ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


@dataclass
class SitlProcess:
    """A running `python -m avvms sitl ...`; stdout/stderr go to files in `log_dir`."""

    proc: subprocess.Popen
    url: str
    port: int
    log_dir: Path

    def stderr_text(self) -> str:
        return (self.log_dir / "stderr.txt").read_text(errors="replace")

    def wait_for_log(self, needle: str, timeout_s: float = 10.0) -> str:
        """Wait until `needle` appears in the process's log output; returns the whole log."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            text = self.stderr_text()
            if needle in text:
                return text
            time.sleep(0.05)
        raise AssertionError(f"{needle!r} not in the sitl log:\n{self.stderr_text()[-3000:]}")

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        return self.proc.returncode


def start_sitl(args: Sequence[str], log_dir: Path, timeout_s: float = 60.0, attempts: int = 3) -> SitlProcess:
    """Start `python -m avvms sitl --hil tcp://127.0.0.1:<free> <args>` (or with the `--hil` in `args`) and
    wait for its ready line; `port` and `url` are the ones it prints."""
    log_dir.mkdir(parents=True, exist_ok=True)
    for _attempt in range(attempts):
        port = free_port()
        out, err = open(log_dir / "stdout.txt", "w"), open(log_dir / "stderr.txt", "w")
        hil = [] if "--hil" in args else ["--hil", f"tcp://127.0.0.1:{port}"]
        cmd = [sys.executable, "-m", "avvms", "sitl", *hil, *args]
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=subprocess_env(), cwd=REPO_ROOT)
        out.close()
        err.close()
        sitl = SitlProcess(proc, "", port, log_dir)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and proc.poll() is None:
            text = (log_dir / "stdout.txt").read_text()
            if SITL_READY in text:
                sitl.url = text.split(SITL_READY, 1)[1].split()[0]
                sitl.port = int(sitl.url.rsplit(":", 1)[1])
                return sitl
            time.sleep(0.05)
        sitl.stop()
        if LOST_PORT not in sitl.stderr_text():  # only a lost port race is worth a retry
            break
    raise RuntimeError(f"avvms sitl did not start ({cmd}):\n{sitl.stderr_text()[-3000:]}")


Policy = Callable[[SensorFrame], tuple[np.ndarray, np.ndarray, np.ndarray | None]]


@dataclass
class LockstepClient:
    """A minimal autopilot over a real TCP socket: pymavlink codec, lockstep answers, re-sends honoured.

    `steps` keeps every new (not re-sent) frame; `step_bytes` the raw MAVLink bytes of each new step;
    `other_messages` whatever else the plant sent (e.g. STATUSTEXT).
    """

    port: int
    timeout_s: float = 20.0
    codec: HilCodec = field(default_factory=lambda: HilCodec(src_system=1, src_component=1))
    steps: list[SensorFrame] = field(default_factory=list)
    step_bytes: list[bytes] = field(default_factory=list)
    other_messages: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.sock = socket.create_connection(("127.0.0.1", self.port), timeout=self.timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._assembler = SensorFrameAssembler()
        self._frames: list[tuple[SensorFrame, bytes]] = []
        self._partial = bytearray()
        self._last_answer: bytes = b""
        self._last_time: int | None = None
        self._pending: SensorFrame | None = None

    def close(self) -> None:
        self.sock.close()

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def next_frame(self) -> tuple[SensorFrame, bytes]:
        """The next complete sensor frame (re-sends included) and its raw bytes."""
        deadline = time.monotonic() + self.timeout_s
        while not self._frames:
            if time.monotonic() > deadline:
                raise TimeoutError("no sensor frame from the plant")
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("the plant closed the connection")
            for msg in self.codec.parse(data):
                self._partial += msg.get_msgbuf()
                frame = self._assembler.add(msg)
                if frame is not None:
                    self._frames.append((frame, bytes(self._partial)))
                    self._partial.clear()
                elif msg.get_type() not in SensorFrameAssembler.STEP_MESSAGES:
                    self.other_messages.append(msg)
        return self._frames.pop(0)

    def current(self) -> SensorFrame:
        """The frame of the step the plant waits on (re-sends of answered steps get the cached answer)."""
        deadline = time.monotonic() + self.timeout_s
        while self._pending is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f"the plant did not step past t={self._last_time} us (only re-sends)")
            frame, raw = self.next_frame()
            if self._last_time is not None and frame.time_usec <= self._last_time:
                if frame.time_usec == self._last_time:
                    self.sock.sendall(self._last_answer)
                continue
            self.steps.append(frame)
            self.step_bytes.append(raw)
            self._pending = frame
        return self._pending

    def pack_answer(self, time_usec: int, motor: np.ndarray, bevel_rad: np.ndarray,
                    torque: np.ndarray | None = None) -> bytes:
        """Joint torques (if given, lockstep flag set) then HIL_ACTUATOR_CONTROLS (lockstep) for `time_usec`."""
        return self.codec.pack_step_answer(time_usec, motor, bevel_rad, torque)

    def answer(self, motor: np.ndarray, bevel_rad: np.ndarray, torque: np.ndarray | None = None) -> None:
        """Answer the current step."""
        frame = self.current()
        self._last_answer = self.pack_answer(frame.time_usec, motor, bevel_rad, torque)
        self._last_time = frame.time_usec
        self._pending = None
        self.sock.sendall(self._last_answer)

    def run(self, n_steps: int, policy: Policy) -> SensorFrame:
        """Answer `n_steps` steps with `policy(frame) -> (motor, bevel, torque | None)`; returns the current
        (not yet answered) frame after them."""
        for _ in range(n_steps):
            self.answer(*policy(self.current()))
        return self.current()

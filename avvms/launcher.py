"""Child-process supervision for `avvms sim` and scenarios: start, wait until ready, supervise, stop.

Every child gets PR_SET_PDEATHSIG (Linux) so it dies with the launcher, its stdout+stderr go to a log file
in the run directory, and `stop()` sends SIGTERM then SIGKILL, so a run never leaves orphans behind.
"""

from __future__ import annotations

import ctypes
import logging
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class Child:
    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen
    ready_text: str | None = None


@dataclass
class ProcessGroup:
    """The processes of one run. Use as a context manager: leaving it stops every child."""

    run_dir: Path
    children: dict[str, Child] = field(default_factory=dict)

    def __enter__(self) -> ProcessGroup:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self, name: str, args: list[str], *, env: dict[str, str] | None = None) -> Child:
        """Start `python -m avvms <args>` as child `name`; output goes to <run_dir>/<name>.out."""
        argv = [sys.executable, "-m", "avvms", *args]
        log_path = self.run_dir / f"{name}.out"
        out = open(log_path, "wb")  # noqa: SIM115 - owned by the child for its lifetime
        child_env = dict(os.environ if env is None else env)
        child_env.setdefault("PYTHONUNBUFFERED", "1")
        proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=child_env, preexec_fn=_die_with_parent)
        out.close()
        child = Child(name, argv, log_path, proc)
        self.children[name] = child
        log.info("started %s (pid %d): %s", name, proc.pid, " ".join(args))
        return child

    def wait_ready(self, name: str, text: str, timeout_s: float = 60.0) -> str:
        """Wait until child `name` prints a line containing `text`; returns that line."""
        child = self.children[name]
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in child.log_path.read_text(errors="replace").splitlines():
                if text in line:
                    child.ready_text = line
                    return line
            if child.process.poll() is not None:
                raise RuntimeError(f"{name} exited with code {child.process.returncode} before it was ready; "
                                   f"see {child.log_path}:\n{self.tail(name)}")
            time.sleep(0.05)
        raise TimeoutError(f"{name} not ready after {timeout_s} s (waiting for {text!r}); see {child.log_path}")

    def tail(self, name: str, lines: int = 15) -> str:
        return "\n".join(self.children[name].log_path.read_text(errors="replace").splitlines()[-lines:])

    def first_dead(self) -> Child | None:
        """The first child that has exited, if any."""
        for child in self.children.values():
            if child.process.poll() is not None:
                return child
        return None

    def stop(self, timeout_s: float = 5.0) -> None:
        """SIGTERM every child, then SIGKILL the ones still running after `timeout_s`."""
        running = [c for c in self.children.values() if c.process.poll() is None]
        for child in running:
            child.process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for child in running:
            try:
                child.process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop on SIGTERM; killing it", child.name)
                child.process.kill()
                child.process.wait()

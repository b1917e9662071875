"""Loopback fixtures: a free port and the `avvms sitl` subprocess (always stopped)."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from avvms.ports import free_port
from tests.support.processes import SitlProcess, start_sitl


@pytest.fixture
def port() -> int:
    """A free TCP port on 127.0.0.1."""
    return free_port()


@pytest.fixture
def sitl(tmp_path) -> Iterator[Callable[..., SitlProcess]]:
    """Factory: `sitl("--domain", "fly", ...)` starts `python -m avvms sitl` on a free port (speed 0 unless
    given) and waits until it listens; every process started is stopped at teardown."""
    started: list[SitlProcess] = []

    def start(*args: str) -> SitlProcess:
        extra = list(args)
        if "--speed" not in extra:
            extra += ["--speed", "0"]
        proc = start_sitl(extra, tmp_path / f"sitl{len(started)}")
        started.append(proc)
        return proc

    try:
        yield start
    finally:
        for proc in started:
            proc.stop()

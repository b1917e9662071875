"""The guard of the socket-free kinds (`unit`, `simulation`): opening a socket or starting a process fails the test.

`install(monkeypatch, test_id)` replaces, for one test, `socket.socket` (new sockets of any family, TCP and UDP;
wrapping an existing descriptor, as `socket.socketpair` does for asyncio's self-pipe, stays allowed),
`socket.create_connection` and `subprocess.Popen` (which `subprocess.run`, `check_output` and asyncio's
subprocesses go through) by versions that raise `SocketFreeViolation` naming the test. The root conftest
installs it for every test of those kinds; `monkeypatch` undoes it at teardown.
"""

from __future__ import annotations

import socket
import subprocess

import pytest


class SocketFreeViolation(AssertionError):
    """A test of a socket-free kind opened a socket or started a process."""


def violation(test_id: str, what: str) -> SocketFreeViolation:
    """The error for `test_id` doing `what` (e.g. "open a socket (socket.socket)")."""
    return SocketFreeViolation(f"{test_id}: a unit/simulation test may not {what}; "
                               "a test that needs one belongs in tests/loopback or tests/e2e")


def install(monkeypatch: pytest.MonkeyPatch, test_id: str) -> None:
    """From now until `monkeypatch` undoes it, sockets and child processes fail `test_id`."""
    real_socket = socket.socket

    class GuardedSocket(real_socket):
        def __init__(self, family=-1, type=-1, proto=-1, fileno=None):  # noqa: A002 (socket.socket's names)
            if fileno is None:
                raise violation(test_id, "open a socket (socket.socket)")
            super().__init__(family, type, proto, fileno)

    class GuardedPopen(subprocess.Popen):
        def __init__(self, *args, **kwargs):
            raise violation(test_id, f"start a process (subprocess.Popen {args[0] if args else ''!r})")

        def __del__(self) -> None:  # never started: nothing to reap
            pass

    def create_connection(*_args, **_kwargs):
        raise violation(test_id, "open a socket (socket.create_connection)")

    monkeypatch.setattr(socket, "socket", GuardedSocket)
    monkeypatch.setattr(socket, "create_connection", create_connection)
    monkeypatch.setattr(subprocess, "Popen", GuardedPopen)

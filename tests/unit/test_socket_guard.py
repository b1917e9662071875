"""The unit-test guard: a unit test that opens a socket or starts a process fails, naming the test."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys

import pytest

from tests.support.socket_guard import SocketFreeViolation


def test_this_unit_test_runs_under_the_guard(request):
    assert request.node.get_closest_marker("unit") is not None
    with pytest.raises(SocketFreeViolation, match=r"test_this_unit_test_runs_under_the_guard.*socket\.socket"):
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM)


@pytest.mark.parametrize("open_one", [
    lambda: socket.socket(),
    lambda: socket.socket(socket.AF_INET, socket.SOCK_DGRAM),
    lambda: socket.create_connection(("127.0.0.1", 9)),
    lambda: subprocess.Popen([sys.executable, "-c", "pass"]),
    lambda: subprocess.run([sys.executable, "-c", "pass"], check=False),
], ids=["tcp", "udp", "create_connection", "popen", "run"])
def test_sockets_and_processes_fail_the_test_naming_it(request, open_one):
    with pytest.raises(SocketFreeViolation) as raised:
        open_one()
    assert request.node.nodeid in str(raised.value) and "tests/loopback" in str(raised.value)


def test_an_event_loop_still_works():
    """asyncio's self-pipe wraps a socketpair's descriptors: no new network socket, so it stays allowed."""
    assert asyncio.run(asyncio.sleep(0, result=42)) == 42


def test_a_unit_test_opening_a_socket_fails(pytester: pytest.Pytester):
    """The guard as a test sees it: a test in a unit folder that opens a UDP socket fails."""
    pytester.makepyfile(conftest="""
        import pytest
        from tests.support import socket_guard

        @pytest.fixture(autouse=True)
        def _guard(request, monkeypatch):
            socket_guard.install(monkeypatch, request.node.nodeid)
    """)
    pytester.makepyfile(test_opens="""
        import socket

        def test_opens_a_socket():
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM).close()
    """)
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*SocketFreeViolation: test_opens.py::test_opens_a_socket: a unit/simulation test "
                                 "may not open a socket*"])

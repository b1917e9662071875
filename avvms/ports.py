"""Free loopback ports for launched processes and tests (the one helper: TCP and UDP)."""

from __future__ import annotations

import socket

LOOPBACK = "127.0.0.1"


def free_port(kind: int = socket.SOCK_STREAM, host: str = LOOPBACK) -> int:
    """A port on `host` that was free a moment ago (bind to port 0, read it, release it); `kind` is
    socket.SOCK_STREAM (TCP) or socket.SOCK_DGRAM (UDP). Another process may take it before it is used:
    callers that can lose that race retry (see `avvms.launcher.start_vehicle`)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def free_tcp_port(host: str = LOOPBACK) -> int:
    """A free TCP port on `host` (see `free_port`)."""
    return free_port(socket.SOCK_STREAM, host)


def free_udp_port(host: str = LOOPBACK) -> int:
    """A free UDP port on `host` (see `free_port`)."""
    return free_port(socket.SOCK_DGRAM, host)

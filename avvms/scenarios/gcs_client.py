"""`GcsClient`: the one pymavlink ground station of the scenarios and the tests: it listens where the
autopilot sends (udpin), waits for messages, uploads missions with the INT protocol and sends COMMAND_LONGs.

Every received message that carries `time_boot_ms` advances `vehicle_time_s`, so callers can measure in
vehicle time (the autopilot's clock is the plant's) rather than wall time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

from avvms.ports import LOOPBACK

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
MAV_MISSION_ACCEPTED = 0


class GcsClient:
    """A pymavlink ground station on UDP `host:port` (port 0: a free one, read back in `port`); commands go to
    `target` (system, component); with `target_only`, messages from other systems are dropped."""

    def __init__(self, port: int = 0, host: str = LOOPBACK, sysid: int = 245, compid: int = 190,
                 target: tuple[int, int] = (1, 1), target_only: bool = False) -> None:
        from pymavlink import mavutil

        from mav_bridge import dialect

        dialect.use_in_mavutil()
        self.conn = mavutil.mavlink_connection(f"udpin:{host}:{port}", source_system=sysid, source_component=compid)
        self.host, self.port = host, int(self.conn.port.getsockname()[1])
        self.target, self.target_only = target, target_only
        self.vehicle_time_s = 0.0  # the newest time_boot_ms seen (s)

    @property
    def url(self) -> str:
        """Where the autopilot must send to reach this client (its `--gcs` value)."""
        return f"udpout://{self.host}:{self.port}"

    @property
    def mav(self):
        """The pymavlink encoder of the link (`gcs.mav.param_set_send(...)`)."""
        return self.conn.mav

    def recv(self, types: str | Sequence[str] | None = None, timeout_s: float = 0.5):
        """The next message of `types` (any if None) within `timeout_s` wall seconds, or None."""
        deadline = time.monotonic() + timeout_s
        wanted = None if types is None else ({types} if isinstance(types, str) else set(types))
        while (left := deadline - time.monotonic()) > 0:
            m = self.conn.recv_match(blocking=True, timeout=min(left, 0.2))
            if m is None or (self.target_only and m.get_srcSystem() != self.target[0]):
                continue
            t_ms = getattr(m, "time_boot_ms", None)
            if t_ms is not None:
                self.vehicle_time_s = max(self.vehicle_time_s, t_ms / 1000.0)
            if wanted is None or m.get_type() in wanted:
                return m
        return None

    def wait(self, kind: str | Sequence[str], cond: Callable[[object], object] = lambda _m: True,
             timeout_s: float = 10.0):
        """The first message of `kind` for which `cond(msg)` holds within `timeout_s` wall seconds, or None."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            m = self.recv(kind, min(left, 0.2))
            if m is not None and cond(m):
                return m
        return None

    def drain(self) -> None:
        """Drop every message already received (vehicle time still advances)."""
        while (m := self.conn.recv_msg()) is not None:
            t_ms = getattr(m, "time_boot_ms", None)
            if t_ms is not None:
                self.vehicle_time_s = max(self.vehicle_time_s, t_ms / 1000.0)

    def statustexts(self, timeout_s: float) -> list[str]:
        """The text of every STATUSTEXT received during `timeout_s` wall seconds."""
        out, deadline = [], time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            m = self.recv("STATUSTEXT", min(left, 0.2))
            if m is not None:
                out.append(m.text)
        return out

    def whole_statustext(self, first, timeout_s: float = 2.0) -> str:
        """The whole text of the STATUSTEXT `first`: MAVLink 2 sends a long text as 50-character chunks with one
        non-zero `id`; the following chunks are awaited up to `timeout_s` wall seconds each."""
        text = first.text
        while first.id != 0 and len(text) % 50 == 0:
            more = self.wait("STATUSTEXT", lambda s: s.id == first.id, timeout_s=timeout_s)
            if more is None or not more.text:
                break
            text += more.text
        return text

    def command_ack(self, command: int, *params: float, target: tuple[int, int] | None = None,
                    timeout_s: float = 5.0, final: bool = True):
        """COMMAND_LONG p1..p7 (missing: NaN) after a `drain`; the (final, if `final`) COMMAND_ACK message, or
        None within `timeout_s` wall seconds."""
        p = list(params) + [math.nan] * (7 - len(params))
        self.drain()
        self.conn.mav.command_long_send(*(target or self.target), command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command and (m.result != MAV_RESULT_IN_PROGRESS
                                                                              or not final), timeout_s)

    def wait_heartbeat(self, timeout_s: float = 60.0):
        """The vehicle's first HEARTBEAT (then the autopilot knows this peer), or None."""
        return self.recv("HEARTBEAT", timeout_s)

    def command(self, command: int, *params: float, timeout_s: float = 30.0) -> int:
        """COMMAND_LONG p1..p7 (missing: 0); returns the result of its final COMMAND_ACK (after IN_PROGRESS)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(*self.target, command, 0, *p)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.recv("COMMAND_ACK", 0.5)
            if m is not None and m.command == command and m.result != MAV_RESULT_IN_PROGRESS:
                return int(m.result)
        raise TimeoutError(f"command {command}: no final COMMAND_ACK")

    def upload_mission(self, items: Sequence, timeout_s: float = 10.0) -> None:
        """INT mission protocol upload of `autopilot.mission.store.MissionItem`s (answering each request),
        until MISSION_ACK accepted; raises RuntimeError if refused, TimeoutError without an ACK."""
        self.conn.mav.mission_count_send(*self.target, len(items), 0)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.recv(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), 0.5)
            if m is None:
                continue
            if m.get_type() == "MISSION_ACK":
                if m.type != MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"mission upload refused (MAV_MISSION_RESULT {m.type})")
                return
            it = items[m.seq]
            self.conn.mav.mission_item_int_send(*self.target, it.seq, it.frame, it.command, int(it.seq == 0),
                                                it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                it.x, it.y, it.z, 0)
        raise TimeoutError("mission upload: no MISSION_ACK")

    def close(self) -> None:
        self.conn.close()

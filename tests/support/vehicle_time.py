"""Vehicle time for end-to-end tests: the autopilot's `time_boot_ms`, read off its MAVLink stream.

The lockstep sim runs slower than real time when the machine is busy, so "3 s of stick" measured on the wall
clock may be 1 s of vehicle motion. `VehicleClock` waits in the vehicle's own time instead: every message from
the autopilot that carries `time_boot_ms` (ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ... at 10 Hz on a
GCS link, so a resolution of about 0.1 s) advances it. The wall clock is only a safety net against a stalled or
dead stack: a wait fails loudly, naming both clocks, when the vehicle clock stops for `STALL_WALL_S` or when a
wait takes longer than `WALL_MARGIN_S + WALL_PER_VEHICLE_S * vehicle seconds` of wall clock.

Two ways to get one:

- `VehicleClock(conn)` hooks into a pymavlink connection the test already reads (e.g. `GcsClient.conn`): every
  message read on it, by the test or by the clock, advances the clock.
- `VehicleClock.listen(port)` opens its own `udpin` connection on a port the autopilot sends to and the test's
  client does not use (e.g. `Stack.gcs_port` in a MAVSDK test whose client talks on `api_port`).

Waits read (and so consume) the connection. `wait_s`, `until` and `run_for` first drop what is pending and
count from the next message, so a backlog left while nobody read the socket never shortens them; `wait_msg`,
`collect` and `command` keep the message order and count from the first message they read. A vehicle time that
goes back (a new plant run on the same autopilot) restarts the clock: a running wait counts again from the new
time. The `async_*` variants poll without blocking the event loop, for asyncio tests.
"""

from __future__ import annotations

import asyncio
import inspect
import math
import time
from collections.abc import Callable, Iterator

from pymavlink import mavutil

from mav_bridge import dialect

STALL_WALL_S = 30.0  # no vehicle time for this long (wall s): the sim or the autopilot stopped
WALL_MARGIN_S = 60.0  # wall-clock allowance of any wait (s) ...
WALL_PER_VEHICLE_S = 5.0  # ... plus this much wall clock per vehicle second (the sim at 1/5 of real time)
POLL_WALL_S = 0.1  # how long one poll of `until` reads the link between two checks (wall s)
SEND_PERIOD_WALL_S = 0.05  # `run_for` calls its action at about 20 Hz (wall)
RESTART_JUMP_S = 1.0  # the vehicle time going back by more than this (s): a new plant run, the clock restarts
MAV_RESULT_IN_PROGRESS = 5


class VehicleClockStalled(AssertionError):
    """A vehicle-time wait hit its wall-clock safety limit."""


class VehicleClock:
    """The autopilot's boot clock (s) from the `time_boot_ms` of the messages it sends (system `sysid`)."""

    def __init__(self, conn, sysid: int = 1, *, owns_conn: bool = False) -> None:
        self.conn = conn
        self.sysid = sysid
        self._owns_conn = owns_conn
        self._latest_s: float | None = None  # freshest vehicle time seen (s)
        self._count = 0  # messages with a vehicle time seen so far
        self._restarts = 0  # vehicle time went back (a new plant run): running waits count from the new time
        self._advanced_wall_s = time.monotonic()  # wall time of the last advance of the vehicle clock
        self._last: dict[str, object] = {}
        conn.message_hooks.append(self._on_message)

    @classmethod
    def listen(cls, port: int, sysid: int = 1) -> VehicleClock:
        """A clock on its own `udpin:127.0.0.1:port` connection (closed by `close`)."""
        dialect.use_in_mavutil()
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=246, source_component=190)
        return cls(conn, sysid, owns_conn=True)

    def close(self) -> None:
        if self._on_message in self.conn.message_hooks:
            self.conn.message_hooks.remove(self._on_message)
        if self._owns_conn:
            self.conn.close()

    def _on_message(self, _conn, msg) -> None:
        ms = getattr(msg, "time_boot_ms", None)
        if not isinstance(ms, int) or msg.get_srcSystem() != self.sysid:
            return
        self._last[msg.get_type()] = msg
        t = ms / 1e3
        if self._latest_s is not None and t < self._latest_s - RESTART_JUMP_S:
            self._latest_s, self._restarts = None, self._restarts + 1
        if self._latest_s is None or t > self._latest_s:
            self._latest_s, self._advanced_wall_s = t, time.monotonic()
        self._count += 1

    # -- reading the link ----------------------------------------------------------------------------
    def pump(self, wall_s: float = POLL_WALL_S) -> None:
        """Read the link for `wall_s` of wall clock (messages are consumed, the clock advances)."""
        deadline = time.monotonic() + wall_s
        while (left := deadline - time.monotonic()) > 0:
            self.conn.recv_match(blocking=True, timeout=left)

    def drain(self) -> None:
        """Read whatever is pending on the link without waiting."""
        while self.conn.recv_msg() is not None:
            pass

    def last(self, kind: str):
        """The latest message of type `kind` with a `time_boot_ms` seen from the autopilot, or None."""
        return self._last.get(kind)

    def now_s(self) -> float:
        """The freshest vehicle time on the link (s); reads what is pending, waits for a first message if none."""
        self.drain()
        if self._latest_s is None:
            for _ in self._budget(0.0, "first vehicle time"):
                self.pump()
        return self._latest_s

    # -- waits in vehicle time -----------------------------------------------------------------------
    def _budget(self, vehicle_s: float, what: str, *, fresh: bool = False) -> Iterator[None]:
        """Yields until `vehicle_s` of vehicle time have passed since the first message read after the start
        (after dropping the backlog if `fresh`); raises VehicleClockStalled on the wall-clock safety limits."""
        if fresh:
            self.drain()
        count0, restarts0, wall0, t0 = self._count, self._restarts, time.monotonic(), None
        limit = WALL_MARGIN_S + WALL_PER_VEHICLE_S * vehicle_s
        while True:
            if self._restarts != restarts0:  # a new plant run: count again from its time
                restarts0, t0 = self._restarts, self._latest_s
            if t0 is None and self._count > count0:
                t0 = self._latest_s
            if t0 is not None and self._latest_s - t0 >= vehicle_s:
                return
            wall = time.monotonic()
            stalled = wall - max(self._advanced_wall_s, wall0)
            if wall - wall0 > limit or stalled > STALL_WALL_S:
                done = 0.0 if t0 is None else self._latest_s - t0
                raise VehicleClockStalled(
                    f"{what}: the vehicle clock advanced {done:.2f} s of the {vehicle_s:.2f} s waited for in "
                    f"{wall - wall0:.1f} s of wall clock (wall limit {limit:.0f} s; vehicle time {self._latest_s} s, "
                    f"unchanged for {stalled:.1f} s of wall clock): the sim or the autopilot stalled")
            yield

    def wait_s(self, seconds: float) -> None:
        """Return once the vehicle clock advanced `seconds` (s of vehicle time)."""
        for _ in self._budget(seconds, f"wait_s({seconds})", fresh=True):
            self.pump()

    def until(self, cond: Callable[[], object], vehicle_timeout_s: float) -> bool:
        """Poll `cond()` about every 0.1 s of wall clock while reading the link; False once `vehicle_timeout_s`
        of vehicle time passed without it being true."""
        for _ in self._budget(vehicle_timeout_s, f"until({cond})", fresh=True):
            if cond():
                return True
            self.pump()
        return False

    def run_for(self, seconds: float, action: Callable[[], object], period_wall_s: float = SEND_PERIOD_WALL_S) -> None:
        """Call `action()` every `period_wall_s` of wall clock (reading the link in between) for `seconds` of
        vehicle time, e.g. to stream set-points or sticks."""
        for _ in self._budget(seconds, f"run_for({seconds})", fresh=True):
            action()
            self.pump(period_wall_s)

    def wait_msg(self, kind, cond: Callable[[object], object] = lambda _m: True, vehicle_timeout_s: float = 10.0):
        """The next message of type `kind` (a name or a list of names) for which `cond(msg)` holds, or None
        after `vehicle_timeout_s` of vehicle time: `GcsClient.wait` in vehicle time."""
        for _ in self._budget(vehicle_timeout_s, f"wait_msg({kind})"):
            m = self.conn.recv_match(type=kind, blocking=True, timeout=POLL_WALL_S)
            if m is not None and cond(m):
                return m
        return None

    def collect(self, kind, vehicle_s: float) -> list:
        """Every message of type `kind` received during `vehicle_s` of vehicle time."""
        out = []
        for _ in self._budget(vehicle_s, f"collect({kind})"):
            m = self.conn.recv_match(type=kind, blocking=True, timeout=POLL_WALL_S)
            if m is not None:
                out.append(m)
        return out

    def statustexts(self, vehicle_s: float) -> list[str]:
        """The STATUSTEXT texts received during `vehicle_s` of vehicle time: `GcsClient.statustexts` in vehicle time."""
        return [m.text for m in self.collect("STATUSTEXT", vehicle_s)]

    def command(self, cmd: int, *params: float, target: tuple[int, int] = (1, 1), vehicle_timeout_s: float = 5.0,
                final: bool = True):
        """COMMAND_LONG p1..p7 (missing → NaN) sent on the clock's link; the (final, if `final`) COMMAND_ACK or
        None after `vehicle_timeout_s`: `GcsClient.command_ack` in vehicle time, e.g. for a domain change."""
        p = list(params) + [math.nan] * (7 - len(params))
        self.drain()
        self.conn.mav.command_long_send(target[0], target[1], cmd, 0, *p)
        return self.wait_msg("COMMAND_ACK", lambda m: m.command == cmd and (m.result != MAV_RESULT_IN_PROGRESS
                                                                            or not final), vehicle_timeout_s)

    # -- asyncio -------------------------------------------------------------------------------------
    async def async_wait_s(self, seconds: float) -> None:
        """`wait_s` for a coroutine: reads the link without blocking, yields to the event loop between reads."""
        for _ in self._budget(seconds, f"async_wait_s({seconds})", fresh=True):
            await asyncio.sleep(SEND_PERIOD_WALL_S)
            self.drain()

    async def async_until(self, cond: Callable[[], object], vehicle_timeout_s: float) -> bool:
        """`until` for a coroutine; `cond` may be a plain function or return an awaitable."""
        for _ in self._budget(vehicle_timeout_s, f"async_until({cond})", fresh=True):
            value = cond()
            if await value if inspect.isawaitable(value) else value:
                return True
            await asyncio.sleep(SEND_PERIOD_WALL_S)
            self.drain()
        return False

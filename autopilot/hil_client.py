"""Autopilot end of the lockstep HIL link: TCP client to the plant, reconnecting, answering each step.

The plant owns time (docs/interfaces.md §1): each `SensorFrame` it sends is answered with one
AVVMS_JOINT_TORQUE_COMMAND and one HIL_ACTUATOR_CONTROLS (lockstep flag) stamped with the frame's
`time_usec`. A frame with the same `time_usec` as the last one is a re-send (the plant has not stepped,
e.g. after a reconnect): it is answered again with the same command, never computed twice. Failure injections
queued with `send_fault` (MAV_CMD_INJECT_FAILURE, docs/faults.md §1) go out as AVVMS_FAULT_INJECT just before the
next step answer; the queue is a deque, so the GCS side may fill it from another thread.

With `spin_s` > 0 (`avvms autopilot --lockstep-spin-us`, for a layout where the autopilot has a CPU of its own) the
client polls the socket without blocking for up to `spin_s` before each blocking receive: the next frame is then
read without the scheduler's wake-up latency, at the price of a CPU busy for that long.
"""

from __future__ import annotations

import logging
import socket
import struct
import sys
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from mav_bridge import links
from mav_bridge.hil import FaultInjection, HilCodec, SensorFrame, SensorFrameAssembler

log = logging.getLogger(__name__)

_RECV_BYTES = 65536
_IO_TIMEOUT_S = 0.5  # a blocked receive returns to check `stop()`; a send blocked this long drops the link


def set_io_timeouts(sock: socket.socket, seconds: float) -> None:
    """Make `sock` blocking with kernel receive and send timeouts (SO_RCVTIMEO / SO_SNDTIMEO) of `seconds`.

    Python's own `settimeout` polls the socket before every recv and send (two extra system calls per lockstep
    step); with kernel timeouts a call that times out fails with EAGAIN (`BlockingIOError`) instead of
    `TimeoutError`."""
    if sys.platform == "win32":  # pragma: no cover - a DWORD of milliseconds there
        value = struct.pack("L", int(seconds * 1e3))
    else:  # struct timeval
        value = struct.pack("ll", int(seconds), int(seconds % 1.0 * 1e6))
    sock.settimeout(None)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, value)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO, value)


StepFunction = Callable[[SensorFrame], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""frame -> (motor (6) in [-1, 1], bevel command (6) rad, joint torque (6) N m)."""


class HilClient:
    """Connects to the plant at `url` (tcp://host:port) and serves `step` for every new sensor frame."""

    def __init__(self, url: str, *, sysid: int = 1, reconnect_s: float = 0.5, spin_s: float = 0.0):
        """`spin_s`: how long (s) to poll for the next frame without blocking before a blocking receive (0: block
        at once)."""
        self.url = links.parse_url(url)
        if self.url.scheme != "tcp":
            raise ValueError(f"HIL link {url!r}: the autopilot connects over tcp://")
        self.sysid = sysid
        self.reconnect_s = reconnect_s
        self.spin_s = spin_s
        self.codec = HilCodec(src_system=sysid, src_component=1)
        self._sock: socket.socket | None = None
        self._assembler = SensorFrameAssembler()
        self._last_time_usec: int | None = None
        self._last_reply = b""
        self._rx = bytearray(_RECV_BYTES)  # receive buffer, reused
        self._rx_view = memoryview(self._rx)
        self._faults: deque[FaultInjection] = deque()  # to send before the next answer (append/popleft: atomic)
        self.frames = 0
        self.faults_sent = 0

    def send_fault(self, fault: FaultInjection) -> None:
        """Queue `fault` for the plant: sent before the next step answer (any thread may call this)."""
        self._faults.append(fault)

    def _connect(self, stop: Callable[[], bool]) -> bool:
        while not stop():
            try:
                sock = socket.create_connection((self.url.host, self.url.port), timeout=2.0)
            except OSError:
                time.sleep(self.reconnect_s)
                continue
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            set_io_timeouts(sock, _IO_TIMEOUT_S)
            self._sock = sock
            self._assembler = SensorFrameAssembler()
            mav = self.codec.mavlink
            # PX4 sends a HEARTBEAT first to start the simulator's sensor stream (docs/hil.md §1).
            sock.sendall(self.codec.pack(mav.MAVLink_heartbeat_message(
                mav.MAV_TYPE_GENERIC, mav.MAV_AUTOPILOT_PX4, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, 0, 3)))
            log.info("HIL link connected to %s", self.url)
            return True
        return False

    def _drop(self, why: str) -> None:
        log.warning("HIL link %s: %s; reconnecting", self.url, why)
        if self._sock is not None:
            self._sock.close()
        self._sock = None

    def run(self, step: StepFunction, stop: Callable[[], bool], after: Callable[[], None] | None = None) -> None:
        """Serve frames until `stop()` is true; survives plant restarts (reconnects and resumes). `after()` runs
        once per computed frame, after its answer has been sent (work that may overlap the plant's next step)."""
        while not stop():
            if self._sock is None and not self._connect(stop):
                return
            try:
                n = self._receive(self._sock)
            except (TimeoutError, BlockingIOError):  # nothing within the timeout: check `stop()` again
                continue
            except OSError as exc:
                self._drop(str(exc))
                continue
            if not n:
                self._drop("closed by the plant")
                continue
            for msg in self.codec.parse_hil(self._rx_view[:n]):
                if msg.get_type() == "BAD_DATA":
                    continue
                frame = self._assembler.add(msg)
                if frame is not None and self._answer(frame, step) and after is not None:
                    after()

    def _receive(self, sock: socket.socket) -> int:
        """`recv_into` the receive buffer (bytes read, 0: closed); first polled for up to `spin_s`."""
        if self.spin_s > 0.0:
            end = time.perf_counter() + self.spin_s
            while True:
                try:
                    return sock.recv_into(self._rx, 0, socket.MSG_DONTWAIT)
                except BlockingIOError:
                    if time.perf_counter() >= end:
                        break
        return sock.recv_into(self._rx)

    def _answer(self, frame: SensorFrame, step: StepFunction) -> bool:
        """Answer `frame` (computing the answer unless it is a re-send); True if it was computed."""
        computed = frame.time_usec != self._last_time_usec
        if computed:
            if self._last_time_usec is not None and frame.time_usec < self._last_time_usec:
                log.warning("plant time went back (%d -> %d us): a new run", self._last_time_usec, frame.time_usec)
            motor, bevel, torque = step(frame)
            self._last_reply = self.codec.pack_step_answer(frame.time_usec, motor, bevel, torque)
            self._last_time_usec = frame.time_usec
            self.frames += 1
        reply = self._last_reply
        faults = self._faults
        if faults:
            packed = []
            while faults:
                packed.append(self.codec.pack_fault_injection(faults.popleft()))
            reply = b"".join(packed) + reply
            log.info("HIL link: %d failure injection(s) forwarded to the plant", len(packed))
            self.faults_sent += len(packed)
        try:
            self._sock.sendall(reply)
        except OSError as exc:
            self._drop(str(exc))
        return computed

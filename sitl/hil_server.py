"""HIL lockstep TCP server: PX4's simulator-MAVLink protocol (docs/hil.md §3); no physics.

One step: the current step's sensor messages (`mav_bridge.hil`, stamped with sim time) go to the client;
the server waits for a lockstep HIL_ACTUATOR_CONTROLS answering that `time_usec` (and, once the client has
sent lockstep AVVMS_JOINT_TORQUE_COMMANDs, for one of those too), then advances the plant one control
period. Until the client answers (start-up, after a reconnect, after a rejected command) the same bytes
are re-sent every `resend_period_s` of wall time without stepping. Bad input never steps the plant:
non-finite values are rejected, out-of-range values clamped, malformed bytes skipped, each kind logged
once per connection; a second client gets a STATUSTEXT and is closed. AVVMS_FAULT_INJECT (a failure injection the
autopilot forwards) is accepted at any time: validated by `mav_bridge.hil.faults.fault_refusal` (a refused one is
logged and changes nothing) and handed to the stepper, which applies it from its next step (docs/hil.md §7).

Per step the server does only what the next frame needs before sending it: the answer's fields are read from
the parsed messages as Python floats (no decoder objects, no numpy), the plant advanced, the frame queued and
sent; then the step's remaining work (`Stepper.finish_step`: the truth-log row, ...). With
`ServerConfig.spin_s` > 0 it polls the client socket without blocking for up to that long once a frame is sent,
before it blocks in `select` (for a layout where the plant has a CPU of its own).
"""

from __future__ import annotations

import logging
import math
import select
import socket
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from mav_bridge.hil import (
    BEVEL_CHANNELS,
    LOCKSTEP_FLAG,
    MOTOR_CHANNELS,
    FaultInjection,
    HilCodec,
    fault_injection_from_msg,
)
from mav_bridge.hil.faults import TYPE_NAMES, UNIT_NAMES, fault_refusal

log = logging.getLogger(__name__)

BUSY_TEXT = "sitl: a client is already connected"
_RECV_BYTES = 65536
_CONTROL_CHANNELS = 12  # HIL_ACTUATOR_CONTROLS channels in use: motors, then bevels (mav_bridge.hil.messages)


def _clamp(values: Sequence[float], limit: float) -> list[float]:
    """Each finite value clipped to [-limit, limit] (np.clip's values, on Python floats)."""
    return [min(max(x, -limit), limit) for x in values]


def _clamp_each(values: Sequence[float], limits: Sequence[float]) -> list[float]:
    """Each finite value clipped to [-limit, limit] with its own limit (np.clip's values, on Python floats)."""
    return [min(max(x, -limit), limit) for x, limit in zip(values, limits, strict=True)]


class Stepper(Protocol):
    """What the server drives: the encoded sensor bytes of the current step, a one-period advance and the work of
    the step taken that its frame does not need."""

    time_usec: int
    frame_bytes: bytes

    def advance(self, motor: Sequence[float], bevel_rad: Sequence[float], joint_torque: Sequence[float]) -> bool:
        """Step one control period (6 motor commands in [-1, 1], 6 bevels in rad, 6 joint torques in N m, all
        finite); False if the step was not taken (state kept)."""

    def finish_step(self) -> None:
        """The rest of the step taken (called once its frame has been sent; the stepper runs it itself if not)."""

    def inject(self, fault: FaultInjection) -> None:
        """Apply an accepted failure injection from the next step taken on (docs/hil.md §7)."""


@dataclass(frozen=True)
class ServerConfig:
    """Where to listen and how to pace. `speed`: F x real time (0 = free-run); `torque_limits_n_m`: per joint,
    the clamp of AVVMS_JOINT_TORQUE_COMMAND; `resend_period_s`: wall time before an unanswered frame is sent
    again; `spin_s`: once a frame is sent, poll the client socket without blocking for up to this long (wall s)
    before blocking in `select` (0 = block at once; a bounded busy wait for a plant with a CPU of its own, as
    `avvms sitl --lockstep-spin-us`): the same bytes and behaviour, the answer seen without a wake-up."""

    host: str
    port: int
    speed: float = 1.0
    torque_limits_n_m: tuple[float, ...] = (10.0,) * 6
    resend_period_s: float = 0.1
    spin_s: float = 0.0


class _Connection:
    """One autopilot client: socket, parser, output queue and what it has sent for the current step."""

    def __init__(self, sock: socket.socket, peer: Any):
        self.sock, self.peer = sock, peer
        self.codec = HilCodec()  # parser only; the server's own codec packs
        self.out = bytearray()
        self.rx = bytearray(_RECV_BYTES)  # receive buffer, reused
        self.rx_view = memoryview(self.rx)
        self.controls: Sequence[float] | None = None  # validated channels 0-11 answering the current step
        self.torque: list[float] | None = None  # validated, clamped torques (N m) answering the current step
        self.torque_lockstep = False  # the client sends lockstep joint torque commands
        self.logged: Counter[str] = Counter()
        self.resend_at = 0.0


class HilServer:
    """Single-threaded lockstep server around a `Stepper` (see the module docstring)."""

    def __init__(self, stepper: Stepper, config: ServerConfig):
        self.stepper, self.config = stepper, config
        self._limits = [float(limit) for limit in config.torque_limits_n_m]  # N m, per joint
        self._held_torque = [0.0] * len(self._limits)  # N m, the last accepted joint torques
        self._busy_codec = HilCodec()  # separate sequence counter: refusals do not change the step stream
        self._client: _Connection | None = None
        self._listener: socket.socket | None = None
        self._rlist: list[socket.socket] = []  # what `poll` selects for reading: the listener (and the client)
        self._anchor: tuple[float, int] | None = None  # (wall s, sim us) for pacing
        self._send_at = 0.0
        self._frame_queued = True  # the current step's bytes have been handed to the connection
        self.stopping = False

    # -- lifecycle -------------------------------------------------------------------------------------
    def listen(self) -> str:
        """Bind and listen; returns the URL (tcp://host:port)."""
        self._listener = socket.create_server((self.config.host, self.config.port), backlog=4)
        self._listener.setblocking(False)
        self._rlist = [self._listener]
        host, port = self._listener.getsockname()[:2]
        return f"tcp://{host}:{port}"

    def close(self) -> None:
        if self._client is not None:
            self._drop_client("server stopping")
        if self._listener is not None:
            self._listener.close()
            self._listener = None
            self._rlist = []

    def serve_forever(self) -> None:
        while not self.stopping:
            self.poll(0.2)

    # -- one iteration ---------------------------------------------------------------------------------
    def poll(self, max_wait_s: float) -> None:
        """Wait up to `max_wait_s` for socket events or timers and handle them."""
        now = time.monotonic()
        c = self._client
        deadline = now + max_wait_s
        if not self._frame_queued:  # pacing: the next frame is due at _send_at
            deadline = min(deadline, self._send_at)
        elif c is not None:  # waiting for the answer: re-send at resend_at
            deadline = min(deadline, c.resend_at)
            if self.config.spin_s > 0.0 and not c.out:
                if self._spin(c, min(now + self.config.spin_s, deadline)):
                    self._maybe_step()
                    self._send_due()
                    return
                now = time.monotonic()
        try:
            readable, writable, _ = select.select(self._rlist, [c.sock] if c is not None and c.out else [], [],
                                                  max(0.0, deadline - now))
        except InterruptedError:
            return
        if c is not None and c.sock in readable:  # before accepting: a client that left frees the slot
            self._receive(c)
        if self._listener in readable:
            self._accept()
        if c is not None and c is self._client and c.sock in writable:
            self._flush(c)
        self._maybe_step()
        self._send_due()

    def _accept(self) -> None:
        try:
            sock, peer = self._listener.accept()
        except OSError:
            return
        for _ in range(16):  # drain the current client: if it has just left, the newcomer takes its place
            if self._client is None or not self._receive(self._client):
                break
        if self._client is not None:
            log.warning("refused a second client %s: %s (serving %s)", peer, BUSY_TEXT, self._client.peer)
            try:
                sock.setblocking(True)
                sock.settimeout(0.5)
                sock.sendall(self._busy_codec.pack_statustext(BUSY_TEXT))
            except OSError:
                pass
            sock.close()
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client = _Connection(sock, peer)
        self._rlist = [self._listener, sock]
        self._anchor = None
        log.info("client %s connected: serving the step at t=%.3f s (time_usec %d)", peer,
                 self.stepper.time_usec / 1e6, self.stepper.time_usec)
        if self._frame_queued:
            self._queue_frame(self._client)

    def _drop_client(self, reason: str) -> None:
        c = self._client
        self._client = None
        if c is None:
            return
        self._rlist = [self._listener] if self._listener is not None else []
        extra = ", ".join(f"{k}: {n}" for k, n in sorted(c.logged.items()) if n > 1)
        log.info("client %s disconnected (%s) at t=%.3f s; state kept, waiting for a client%s", c.peer, reason,
                 self.stepper.time_usec / 1e6, f" [counts: {extra}]" if extra else "")
        try:
            c.sock.close()
        except OSError:
            pass

    def _receive(self, c: _Connection) -> bool:
        """Read and handle what the client sent; False when nothing was there or the client left."""
        try:
            n = c.sock.recv_into(c.rx)
        except (BlockingIOError, InterruptedError):
            return False
        except OSError as exc:
            self._drop_client(f"receive error: {exc}")
            return False
        return self._received(c, n)

    def _spin(self, c: _Connection, until: float) -> bool:
        """Poll the client socket without blocking until `until` (time.monotonic(), s: `spin_s` from now, never past
        the poll's deadline); True once something was read and handled (or the client left), False if nothing came."""
        while True:
            try:
                n = c.sock.recv_into(c.rx)
            except (BlockingIOError, InterruptedError):
                if time.monotonic() >= until:
                    return False
                continue
            except OSError as exc:
                self._drop_client(f"receive error: {exc}")
                return True
            self._received(c, n)
            return True

    def _received(self, c: _Connection, n: int) -> bool:
        """Handle the `n` bytes just read into `c.rx` (0: the client closed); False when the client left."""
        if not n:
            self._drop_client("closed by the client")
            return False
        try:
            messages = c.codec.parse_hil(c.rx_view[:n])
        except Exception as exc:  # pymavlink in robust mode should not raise; never let it crash the plant
            self._once(c, "parser", f"MAVLink parser error {exc!r}: bytes dropped")
            c.codec = HilCodec()
            return True
        for msg in messages:
            self._handle(c, msg)
        return True

    def _flush(self, c: _Connection) -> None:
        try:
            sent = c.sock.send(c.out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self._drop_client(f"send error: {exc}")
            return
        del c.out[:sent]

    # -- messages --------------------------------------------------------------------------------------
    def _once(self, c: _Connection, kind: str, text: str) -> None:
        """Log `text` the first time `kind` happens on this connection; count the rest."""
        c.logged[kind] += 1
        if c.logged[kind] == 1:
            log.warning("%s (logged once per connection)", text)

    def _handle(self, c: _Connection, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            reason = str(getattr(msg, "reason", "bad data"))
            key = reason.split(" 0x")[0][:40]
            self._once(c, f"bad:{key}", f"skipped malformed MAVLink bytes from {c.peer}: {reason}")
        elif kind == "HIL_ACTUATOR_CONTROLS":
            self._on_controls(c, msg)
        elif kind == "AVVMS_JOINT_TORQUE_COMMAND":
            self._on_torque(c, msg)
        elif kind == "AVVMS_FAULT_INJECT":
            self._on_fault(c, msg)
        elif kind.startswith("UNKNOWN_"):
            self._once(c, "unknown message id", f"ignoring a message with an unknown id from {c.peer}: {kind}")
        elif kind not in ("HEARTBEAT",):
            self._once(c, f"ignored:{kind}", f"ignoring {kind} from {c.peer} (not part of the HIL link)")

    def _answers_current_step(self, c: _Connection, kind: str, time_usec: int) -> bool:
        now = self.stepper.time_usec
        if time_usec == now:
            return True
        if time_usec < now:  # normal after a re-send: an answer to a step already taken
            log.debug("stale %s for t=%d us (current %d us) ignored", kind, time_usec, now)
        else:
            self._once(c, f"future:{kind}", f"{kind} time_usec {time_usec} is not the current step {now}: "
                                            "ignored (answer with the HIL_SENSOR time_usec)")
        return False

    def _on_controls(self, c: _Connection, msg: Any) -> None:
        """A HIL_ACTUATOR_CONTROLS (a `wire.HilMessage` view or a pymavlink message: the same fields; channels are
        Python floats): validate channels 0-11 for the current step (`mav_bridge.hil.messages` for the channels)."""
        time_usec = int(msg.time_usec)
        if not msg.flags & LOCKSTEP_FLAG:
            self._once(c, "no-lockstep", "HIL_ACTUATOR_CONTROLS without the lockstep flag (flags bit 0): ignored")
            return
        if not self._answers_current_step(c, "HIL_ACTUATOR_CONTROLS", time_usec):
            return
        used = tuple(map(float, msg.controls[:_CONTROL_CHANNELS]))
        if not all(map(math.isfinite, used)):
            bad = [i for i in range(_CONTROL_CHANNELS) if not math.isfinite(used[i])]
            self._once(c, "controls:non-finite", f"rejected HIL_ACTUATOR_CONTROLS at t={time_usec} us: "
                                                 f"non-finite channel(s) {bad}; not stepping, state kept")
            return
        if max(map(abs, used)) > 1.0:
            bad = [i for i in range(_CONTROL_CHANNELS) if abs(used[i]) > 1.0]
            self._once(c, "controls:range", f"HIL_ACTUATOR_CONTROLS channel(s) {bad} outside [-1, 1]: clamped")
        c.controls = used

    def _on_torque(self, c: _Connection, msg: Any) -> None:
        """An AVVMS_JOINT_TORQUE_COMMAND (view or pymavlink message): validate and clamp it for the current step."""
        time_usec = int(msg.time_usec)
        c.torque_lockstep = c.torque_lockstep or bool(msg.flags & LOCKSTEP_FLAG)
        if not self._answers_current_step(c, "AVVMS_JOINT_TORQUE_COMMAND", time_usec):
            return
        torque = list(map(float, msg.torque))  # Python floats: a 6-vector's checks, no numpy
        if not all(map(math.isfinite, torque)):
            self._once(c, "torque:non-finite", f"rejected AVVMS_JOINT_TORQUE_COMMAND at t={time_usec} us: "
                                               f"non-finite torque {torque}; keeping the last torques")
            return
        clamped = _clamp_each(torque, self._limits)
        if clamped != torque:
            self._once(c, "torque:range", f"joint torque {torque} outside the limits {self._limits} N m: clamped")
        c.torque = clamped

    def _on_fault(self, c: _Connection, msg: Any) -> None:
        """An AVVMS_FAULT_INJECT (any time): refused ones are logged (one warning each, nothing applied), accepted
        ones go to the stepper for its next step (docs/hil.md §7)."""
        fault = fault_injection_from_msg(msg)
        refusal = fault_refusal(fault.failure_unit, fault.failure_type, fault.instance)
        if refusal is not None:
            log.warning("refused AVVMS_FAULT_INJECT from %s (unit %d, type %d, instance %d): %s", c.peer,
                        fault.failure_unit, fault.failure_type, fault.instance, refusal)
            return
        log.info("AVVMS_FAULT_INJECT %s %s instance %d (value %g) at t=%.3f s: applied from the next step",
                 UNIT_NAMES[fault.failure_unit], TYPE_NAMES[fault.failure_type], fault.instance, fault.value,
                 self.stepper.time_usec / 1e6)
        self.stepper.inject(fault)

    # -- stepping and sending --------------------------------------------------------------------------
    def _maybe_step(self) -> None:
        c = self._client
        if c is None or c.controls is None or not self._frame_queued:
            return
        if c.torque_lockstep and c.torque is None:
            return
        if c.torque is not None:
            self._held_torque = c.torque
        channels = c.controls  # finite (checked)
        motor = _clamp(channels[MOTOR_CHANNELS], 1.0)  # |motor command| <= 1
        bevel = _clamp([x * math.pi for x in channels[BEVEL_CHANNELS]], math.pi)  # channel = bevel / pi: rad
        c.controls, c.torque = None, None
        if self.stepper.advance(motor, bevel, self._held_torque):
            self._schedule_send()

    def _schedule_send(self) -> None:
        """Pace the next frame at `speed` x real time (free-run when speed is 0)."""
        self._frame_queued = False
        now = time.monotonic()
        if self.config.speed <= 0.0:
            self._send_at = now
            return
        if self._anchor is None:
            self._anchor = (now, self.stepper.time_usec)
        wall0, sim0 = self._anchor
        self._send_at = wall0 + (self.stepper.time_usec - sim0) / 1e6 / self.config.speed
        if self._send_at < now - 0.1:  # fell behind (slow client or machine): re-anchor, do not rush
            self._anchor, self._send_at = (now, self.stepper.time_usec), now

    def _send_due(self) -> None:
        now = time.monotonic()
        c = self._client
        if not self._frame_queued and now >= self._send_at:
            self._frame_queued = True
            if c is not None:
                self._queue_frame(c)
            self.stepper.finish_step()
        elif c is not None and self._frame_queued and now >= c.resend_at and not c.out:
            log.debug("re-sending step t=%d us (no answer yet)", self.stepper.time_usec)
            if c.controls is not None and c.torque_lockstep and c.torque is None:
                self._once(c, "waiting-torque", "HIL_ACTUATOR_CONTROLS received but no AVVMS_JOINT_TORQUE_COMMAND "
                                                "for this step: waiting (this client sends torques in lockstep)")
            self._anchor = None
            self._queue_frame(c)

    def _queue_frame(self, c: _Connection) -> None:
        c.out += self.stepper.frame_bytes
        c.resend_at = time.monotonic() + self.config.resend_period_s
        self._flush(c)

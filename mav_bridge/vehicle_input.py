"""The bridge's MAVLink input: admits only its vehicle's frames (docs/zenoh.md §4).

A UDP input is read one datagram at a time (`recvfrom`), so every frame is known by its source address:

- the input is *bound* to one source (address, port): the one pinned with `--vehicle-source`, else the source of
  the first vehicle HEARTBEAT heard (autopilot != MAV_AUTOPILOT_INVALID, not a GCS; of `--trust-sysid` if given);
- a datagram from any other source is dropped unread (`foreign_source`, counted per datagram);
- an automatic binding is released once the bound source's vehicle heartbeats have been silent for
  `release_after_s`, so a restarted autopilot (new ephemeral port) is taken back; a pinned one never is.

A stream input (`tcp://`, `tcpin://`) has one peer at a time: the connection is the source, and the frame rules
below still apply. With a signing key (MAVLink 2 signing, pymavlink's check: signature and per-stream timestamp),
only correctly signed frames pass: unsigned ones (no allow-list: the bridge republishes what it admits) and bad or
replayed signatures are dropped. Each dropped frame is counted by reason (`DROP_REASONS`) and logged (the first of
each reason, then at most one summary line per `LOG_PERIOD_S`).
"""

from __future__ import annotations

import logging
import socket
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from mav_bridge.codec import message_source
from mav_bridge.signing_key import KEY_BYTES, KEY_FILE_BYTES, check_keeping_streams, signing_now, unpack_key_file
from mav_bridge.streams import is_vehicle_heartbeat

log = logging.getLogger(__name__)

DROP_REASONS = {
    "foreign_source": "datagram from another source than the bound vehicle (not parsed)",
    "unbound": "frame before any vehicle heartbeat bound the input",
    "foreign_sysid": "frame of another sysid than --trust-sysid",
    "unsigned": "unsigned frame while a signing key is set",
    "bad_signature": "wrong or replayed signature",
    "bad_data": "bytes pymavlink could not decode as a frame (bad CRC, length, prefix, partial frame)",
    "undecodable": "datagram on which pymavlink raised",
}
SIGNED_FLAG = mavutil.mavlink.MAVLINK_IFLAG_SIGNED  # in incompat_flags (byte 2 of a MAVLink 2 header)
V2_MARKER = mavutil.mavlink.PROTOCOL_MARKER_V2
UDP_MAX_DATAGRAM = 65_535
RECEIVE_BUFFER_BYTES = 1 << 20  # absorbs a flood's bursts so the vehicle's datagrams are not lost in the kernel
# (Linux caps it at net.core.rmem_max; its default buffer of 208 KiB holds a few hundred small datagrams)
MAX_DATAGRAMS_PER_READ = 256  # then the caller runs its timers: a flood must not starve them
LOG_PERIOD_S = 5.0


@dataclass(frozen=True)
class SigningKey:
    """A MAVLink 2 signing secret and the timestamp stored with it (10 us units since 2015-01-01; None: a hex file)."""

    secret: bytes
    timestamp: int | None


def read_signing_key(path: str | Path) -> SigningKey:
    """Read a key file: PX4's binary layout (32-byte key, then the 8-byte little-endian timestamp) or the key as
    64 hex characters; raises ValueError naming the file and what is wrong."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"signing key {path}: {exc.strerror or exc}") from None
    if len(data) == KEY_FILE_BYTES:
        secret, timestamp = unpack_key_file(data)
    else:
        text = data.decode("ascii", errors="replace").strip()
        try:
            secret = bytes.fromhex(text) if len(text) == 2 * KEY_BYTES else b""
        except ValueError:
            secret = b""
        if not secret:
            raise ValueError(f"signing key {path}: expected {KEY_FILE_BYTES} bytes ({KEY_BYTES}-byte key + "
                             f"8-byte little-endian timestamp) or {2 * KEY_BYTES} hex characters, "
                             f"got {len(data)} bytes")
        timestamp = None
    if secret == bytes(KEY_BYTES):
        raise ValueError(f"signing key {path}: the key is all zeros (that means signing off)")
    return SigningKey(secret, timestamp)


def parse_source(text: str) -> tuple[str, int]:
    """`HOST:PORT` -> (IPv4 address, port) as `recvfrom` reports it; raises ValueError."""
    host, sep, port_text = text.rpartition(":")
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise ValueError(f"--vehicle-source {text!r}: expected HOST:PORT")
    try:
        address = socket.getaddrinfo(host, int(port_text), socket.AF_INET, socket.SOCK_DGRAM)[0][4]
    except OSError as exc:
        raise ValueError(f"--vehicle-source {text!r}: {exc}") from None
    return address[0], address[1]


def _endpoint(source: tuple[str, int] | None) -> str | None:
    return None if source is None else f"{source[0]}:{source[1]}"


class VehicleInput:
    """Reads a pymavlink connection and returns only the admitted messages; `dropped` counts the rest by reason.

    `now` arguments are monotonic wall-clock seconds.
    """

    def __init__(self, connection: Any, *, vehicle_source: tuple[str, int] | None = None,
                 trust_sysid: int | None = None, release_after_s: float = 5.0,
                 signing_key: SigningKey | None = None) -> None:
        self.connection = connection
        self.datagrams = isinstance(connection, mavutil.mavudp)
        if vehicle_source is not None and not self.datagrams:
            raise ValueError("--vehicle-source needs a UDP MAVLink input (a TCP link is bound by its connection)")
        self.pinned = vehicle_source is not None
        self.source = vehicle_source
        self.trust_sysid = trust_sysid
        self.release_after_s = release_after_s
        self.signing = signing_key is not None
        self.admitted = 0
        self.binds = 0
        self.dropped: Counter[str] = Counter()
        self._last_heartbeat = 0.0
        self._last_log: dict[str, float] = {}
        if self.datagrams:
            connection.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        mav = connection.mav
        self._reset_length = mav.expected_length  # the parser's initial expected length
        if signing_key is not None:
            connection.setup_signing(signing_key.secret, sign_outgoing=False, allow_unsigned_callback=None,
                                     initial_timestamp=max(signing_now(), signing_key.timestamp or 0))
            check, streams = mav.check_signature, mav.signing.stream_timestamps
            mav.check_signature = lambda buf, sysid, compid: check_keeping_streams(check, streams, buf, sysid,
                                                                                   compid)[0]
        if self.pinned:
            log.info("MAVLink input pinned to %s", _endpoint(self.source))

    def fileno(self) -> int:
        return self.connection.fd

    def pending(self) -> bool:
        """Bytes of a stream link already buffered in the parser (a datagram input keeps none)."""
        return not self.datagrams and self.connection.mav.buf_len() > 0

    # --- reading ----------------------------------------------------------------------------------------
    def read(self, now: float) -> list[Any]:
        """The admitted messages of what is waiting on the link (at most MAX_DATAGRAMS_PER_READ datagrams)."""
        out: list[Any] = []
        if not self.datagrams:
            while len(out) < MAX_DATAGRAMS_PER_READ:
                try:
                    msg = self.connection.recv_msg()
                except Exception as exc:  # pymavlink raising on bytes it cannot parse: count, keep reading
                    self._drop("undecodable", exc)
                    break
                if msg is None:
                    break
                if self._admit(msg, None, now):
                    out.append(msg)
            return out
        sock = self.connection.port
        for _ in range(MAX_DATAGRAMS_PER_READ):
            try:
                data, source = sock.recvfrom(UDP_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # e.g. ECONNREFUSED reported on a udpout socket
                log.debug("MAVLink input: %s", exc)
                break
            if self.source is not None and source != self.source:
                self._drop("foreign_source", _endpoint(source))
                continue
            out.extend(m for m in self._parse(data) if self._admit(m, source, now))
        return out

    def _parse(self, data: bytes) -> list[Any]:
        """Frames of one datagram. UDP carries whole frames, so the parser is reset after each datagram: a partial
        frame left over is garbage (else its header would swallow the next datagram's frames)."""
        mav = self.connection.mav
        try:
            msgs = mav.parse_buffer(data) or []
        except Exception as exc:  # pymavlink raises on some malformed input even with robust parsing
            self._drop("undecodable", exc)
            msgs = []
        if mav.buf_len() > 0:
            self._drop("bad_data", f"{mav.buf_len()} bytes of a partial frame")
        mav.buf, mav.buf_index, mav.expected_length = bytearray(), 0, self._reset_length
        return msgs

    def _admit(self, msg: Any, source: tuple[str, int] | None, now: float) -> bool:
        """Whether `msg` (from `source`; None on a stream link) is the vehicle's; counts and logs a drop."""
        name = msg.get_type()
        if name == "BAD_DATA":
            reason = getattr(msg, "reason", "")
            if reason == "Invalid signature":
                data = bytes(msg.data)
                signed = len(data) > 2 and data[0] == V2_MARKER and data[2] & SIGNED_FLAG
                self._drop("bad_signature" if signed else "unsigned", _endpoint(source))
            else:
                self._drop("bad_data", reason)
            return False
        if self.signing and name.startswith("UNKNOWN_") and not self._unknown_signed(msg, source):
            return False  # pymavlink skips the signature check for ids it does not know
        sysid = message_source(msg)[0]
        if self.trust_sysid is not None and sysid != self.trust_sysid:
            self._drop("foreign_sysid", f"sysid {sysid}")
            return False
        heartbeat = is_vehicle_heartbeat(msg)
        if source is not None and self.source is None:
            if not heartbeat:
                self._drop("unbound", _endpoint(source))
                return False
            self.source = source
            self.binds += 1
            log.info("MAVLink input bound to %s (vehicle heartbeat of sysid %d)", _endpoint(source), sysid)
        if heartbeat:
            self._last_heartbeat = now
        self.admitted += 1
        return True

    def _unknown_signed(self, msg: Any, source: tuple[str, int] | None) -> bool:
        buf = bytearray(msg.get_msgbuf())
        sysid, compid, _ = message_source(msg)
        if not (len(buf) > 2 and buf[0] == V2_MARKER and buf[2] & SIGNED_FLAG):
            self._drop("unsigned", _endpoint(source))
            return False
        if not self.connection.mav.check_signature(buf, sysid, compid):
            self._drop("bad_signature", _endpoint(source))
            return False
        return True

    def _drop(self, reason: str, detail: object) -> None:
        self.dropped[reason] += 1
        now = time.monotonic()
        last = self._last_log.get(reason)
        if last is None or now - last >= LOG_PERIOD_S:
            self._last_log[reason] = now
            # frames before the first heartbeat are normal at a vehicle's start: not a warning
            log.log(logging.INFO if reason == "unbound" else logging.WARNING,
                    "MAVLink input dropped %s (%d so far; %s): %s", reason, self.dropped[reason],
                    DROP_REASONS[reason], detail)

    # --- timers and status ------------------------------------------------------------------------------
    def expire(self, now: float) -> None:
        """Release an automatic binding whose vehicle heartbeats have been silent for `release_after_s`."""
        if (self.datagrams and not self.pinned and self.source is not None
                and now - self._last_heartbeat > self.release_after_s):
            log.warning("MAVLink input released %s: no vehicle heartbeat for %.1f s", _endpoint(self.source),
                        self.release_after_s)
            self.source = None

    def status(self) -> dict[str, Any]:
        """What the bridge publishes about its input (docs/zenoh.md §4): binding, signing, counters."""
        return {"source": _endpoint(self.source), "pinned": self.pinned, "trust_sysid": self.trust_sysid,
                "signing": self.signing, "binds": self.binds, "admitted": self.admitted,
                "dropped": dict(sorted(self.dropped.items()))}

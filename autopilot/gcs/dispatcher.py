"""GCS endpoints and the message-type → handler table (MAVSDK's core/mavlink_message_handler).

The autopilot SENDS to each `udpout://` endpoint (14550 GCS, 14540 API, 14560 bridge) and receives the
replies on the same socket, as PX4 does; a `udpin://` endpoint listens and replies to its senders.
Each `Link` remembers the peers (sysid, compid) heard on it. With a signing key every link signs what it sends
and drops what is not signed with it (`autopilot.gcs.signing`, docs/mavlink.md §8). No service logic here.
"""

from __future__ import annotations

import functools
import logging
import select
import threading
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil

from autopilot.gcs.signing import LinkSigning
from autopilot.gcs.tlog import TlogWriter
from mav_bridge import dialect
from mav_bridge.defaults import DEFAULT_CONTROL_RATE_HZ
from mav_bridge.hil.wire import MessageType, crc16, frame
from mav_bridge.links import DEFAULT_API, DEFAULT_BRIDGE_OUT, DEFAULT_GCS, parse_url
from mav_bridge.signing_key import SIGNATURE_BLOCK_BYTES

log = logging.getLogger(__name__)

MAX_MESSAGES_PER_POLL = 200  # per link and step: bounded work even under a flood
SIGNATURE_REFUSED = "Invalid signature"  # pymavlink's reason (BAD_DATA) for a frame its signing check refused
# A step's frames on one link leave in datagrams of at most this size (several MAVLink frames in one UDP datagram
# are legal; under a 1500-byte Ethernet MTU and the 2048-byte receive buffers of MAVSDK and QGroundControl)
MAX_DATAGRAM_BYTES = 1400
mavlink = dialect.load()
OUR_COMPONENTS = (mavlink.MAV_COMP_ID_AUTOPILOT1, mavlink.MAV_COMP_ID_ALL)  # MAVProxy addresses component 0


def addressed_to_us(msg, sysid: int) -> bool:
    """True when `msg` targets system `sysid` (or 0, broadcast) and our component (1) or all components (0)."""
    return msg.target_system in (sysid, 0) and msg.target_component in OUR_COMPONENTS


@dataclass(frozen=True)
class LinkSpec:
    """A GCS endpoint: name (gcs, api, bridge, ...), URL, optional stream rate overrides {MSGNAME: Hz}."""

    name: str
    url: str
    stream_rates_hz: dict[str, float] | None = None


# The bridge republishes pose, joints and the end effector on Zenoh at the control rate (docs/interfaces.md §5).
BRIDGE_CONTROL_RATE_STREAMS = ("ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "AVVMS_JOINT_STATE", "AVVMS_END_EFFECTOR")
BRIDGE_RATES_HZ = {"AVVMS_DRIVE_STATE": 20.0, "AVVMS_DOMAIN_STATUS": 5.0}


def bridge_rates(control_rate_hz: float) -> dict[str, float]:
    """Stream rates on the bridge link: the state streams at the control rate, the others as BRIDGE_RATES_HZ."""
    return {**{name: control_rate_hz for name in BRIDGE_CONTROL_RATE_STREAMS}, **BRIDGE_RATES_HZ}


def default_link_specs(gcs: str = DEFAULT_GCS, api: str = DEFAULT_API, bridge: str = DEFAULT_BRIDGE_OUT,
                       extra: tuple[str, ...] = (), instance: int = 0,
                       control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ) -> list[LinkSpec]:
    """The autopilot's endpoints from the `--gcs/--api/--bridge-out/--mavlink-out` flags, +instance on every port."""
    def url(u: str) -> str:
        return str(parse_url(u).with_port_offset(instance))
    specs = [LinkSpec("gcs", url(gcs)), LinkSpec("api", url(api)),
             LinkSpec("bridge", url(bridge), bridge_rates(control_rate_hz))]
    specs += [LinkSpec(f"out{i}", url(u)) for i, u in enumerate(extra)]
    return specs


def with_sequence(frame: bytes, seq: int, crc_extra: int) -> bytes:
    """A MAVLink 1/2 `frame` with sequence number `seq` and its checksum (CRC-16/MCRF4XX over the frame after the
    start byte, then the message's CRC extra) recomputed; always unsigned (a signed frame loses its signature)."""
    buf = bytearray(frame)
    if buf[0] == mavlink.PROTOCOL_MARKER_V2:
        if buf[2] & mavlink.MAVLINK_IFLAG_SIGNED:
            del buf[-SIGNATURE_BLOCK_BYTES:]
            buf[2] &= ~mavlink.MAVLINK_IFLAG_SIGNED
        buf[4] = seq
    else:
        buf[2] = seq
    buf[-2:] = crc16(bytes((crc_extra,)), crc16(memoryview(buf)[1:-2])).to_bytes(2, "little")
    return bytes(buf)


class _Packer:
    """One message class's MAVLink 2 framing from a message object's attributes, without pymavlink's `pack`.

    The payload is the class's own struct (`wire.MessageType`) over its fields in wire order, array elements one by
    one and char arrays as their raw bytes (pymavlink's `_<name>_raw`): the argument list of the class's generated
    `pack`, compiled once per class into one function (`payload`); the frame is then `wire.frame`'s,
    byte-identical to pymavlink's unsigned MAVLink 2 `pack`."""

    __slots__ = ("kind", "payload")

    def __init__(self, cls: Any) -> None:
        self.kind = MessageType(cls)
        types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
        args = []
        for name, length in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
            if types[name] == "char" and length > 0:
                args.append(f"m._{name}_raw")
            elif length > 0:
                args += [f"m.{name}[{i}]" for i in range(length)]
            else:
                args.append(f"m.{name}")
        source = f"lambda m: pack({', '.join(args)})"
        self.payload = eval(compile(source, f"<payload of {cls.msgname}>", "eval"),  # noqa: S307 - our own source
                            {"pack": self.kind.struct.pack})

    def pack(self, msg: Any, seq: int, src_system: int, src_component: int) -> bytes:
        """The frame of `msg` with sequence number `seq` from (`src_system`, `src_component`)."""
        return frame(self.kind, self.payload(msg), seq, src_system, src_component)


@functools.cache
def _packer(cls: type) -> _Packer:
    return _Packer(cls)


def pack_frame(msg: Any, seq: int, src_system: int, src_component: int) -> bytes:
    """`msg` (a message object of the dialect) as the unsigned MAVLink 2 frame pymavlink's `pack` would build."""
    return _packer(type(msg)).pack(msg, seq, src_system, src_component)


class Link:
    """One MAVLink endpoint (pymavlink connection) with its peers; `link_id`: its signing link id."""

    def __init__(self, spec: LinkSpec, sysid: int, compid: int, tlog: TlogWriter | None = None,
                 link_id: int = 0) -> None:
        url = parse_url(spec.url)
        if url.scheme not in ("udpout", "udpin", "udp"):
            raise ValueError(f"GCS link {spec.name}: {spec.url} (only udpout:// and udpin:// are GCS links)")
        dialect.use_in_mavutil()
        self.spec = spec
        self.name = spec.name
        self.conn = mavutil.mavlink_connection(url.mavutil_device(), source_system=sysid, source_component=compid)
        self.peers: set[tuple[int, int]] = set()
        self.tlog = tlog
        self.rejected: Counter[str] = Counter()  # frames dropped on receive, by reason (logged at `close`)
        self.signing = LinkSigning(self.conn.mav, link_id, self.rejected, self.name)
        self._reset_length = mavlink.HEADER_LEN_V1 + 2  # the parser's initial expected length
        self._batch: list[bytes] | None = None  # frames held for one datagram (`hold` ... `release`), else None
        self._batch_bytes = 0
        # one sender at a time: sequence number, frame and datagram in the same order (a GCS counts gaps as loss),
        # also when a thread other than the stepping one sends during a held step; it also guards the signing state
        # (each signed frame its own timestamp), which the receive path's signature checks move as well
        self._lock = threading.Lock()

    def send(self, msg, frame: bytes | None = None) -> bytes | None:
        """Send `msg`; returns the frame sent (None if the send failed).

        `frame`: `msg` as already packed for another link of the same dispatcher (same system and component
        ids): then only its sequence number and checksum are redone for this link, the payload is not packed
        again. The bytes are those `mav.send` would write (signed with the link's key, id and timestamp when signing
        is on); between `hold` and `release` they join datagrams."""
        mav = self.conn.mav
        try:
            with self._lock:
                if mav.send_callback is not None:
                    self._flush()  # pymavlink writes at once: what is held goes first
                    mav.send(msg)
                    sent = bytes(msg.get_msgbuf())
                else:
                    if frame is None:
                        sent = _packer(type(msg)).pack(msg, mav.seq, mav.srcSystem, mav.srcComponent)
                    else:
                        sent = with_sequence(frame, mav.seq, msg.crc_extra)
                    if self.signing.enabled:
                        sent = self.signing.sign(sent, msg.crc_extra)
                    batch = self._batch
                    if batch is None:
                        self.conn.write(sent)
                    else:
                        if self._batch_bytes + len(sent) > MAX_DATAGRAM_BYTES:
                            self._flush()
                            batch = self._batch
                        batch.append(sent)
                        self._batch_bytes += len(sent)
                    mav.seq = (mav.seq + 1) % 256  # the bookkeeping of pymavlink's MAVLink.send
                    mav.total_packets_sent += 1
                    mav.total_bytes_sent += len(sent)
        except Exception as e:  # a failing socket must not stop the loop
            log.warning("link %s: send %s failed: %s", self.name, msg.get_type(), e)
            return None
        if self.tlog is not None:
            self.tlog.write(sent)
        return sent

    def set_signing(self, key: bytes | None, timestamp: int) -> None:
        """Sign with `key` from `timestamp` on and drop frames not signed with it; None: signing off."""
        with self._lock:  # no frame half signed with the old key
            self.signing.set_key(key, timestamp)

    def advance_signing(self, timestamp: int) -> int:
        """Bring the signing timestamp up to `timestamp` (the clock) if behind; returns it (`LinkSigning.advance`)."""
        with self._lock:
            return self.signing.advance(timestamp)

    def hold(self) -> None:
        """From now on, collect the frames sent into datagrams of at most MAX_DATAGRAM_BYTES until `release`."""
        with self._lock:
            if self._batch is None:
                self._batch, self._batch_bytes = [], 0

    def release(self) -> None:
        """Send the frames held (one datagram, or several of at most MAX_DATAGRAM_BYTES), then send at once again."""
        with self._lock:
            if self._batch:
                self._flush()
            self._batch = None

    def _flush(self) -> None:
        """Send the frames held as one datagram (the caller holds `_lock`)."""
        batch = self._batch
        if batch:
            self._batch, self._batch_bytes = [], 0
            try:
                self.conn.write(batch[0] if len(batch) == 1 else b"".join(batch))
            except Exception as e:  # a failing socket must not stop the loop
                log.warning("link %s: send of %d frames failed: %s", self.name, len(batch), e)

    def receive(self) -> list:
        """Messages of the datagrams pending on the socket, parsed one datagram at a time.

        UDP carries whole MAVLink frames, so a partial frame left at the end of a datagram is garbage:
        the parser state is reset after each datagram, otherwise a bogus header (length 255) would
        swallow the next valid packets. Dropped and counted in `rejected`: bad data, frames of message ids
        the dialect does not define, a partial frame at the end of a datagram.
        """
        out = []
        mav = self.conn.mav
        for _ in range(MAX_MESSAGES_PER_POLL):
            try:
                data = self.conn.recv()
            except OSError as e:
                log.warning("link %s: receive failed: %s", self.name, e)
                break
            if not data:
                break
            try:
                with self._lock:  # the signing state (timestamp, streams) is shared with `send`
                    msgs = mav.parse_buffer(data) or []
            except Exception as e:  # pymavlink raises on some malformed input even with robust parsing
                if not self.rejected["undecodable datagram"]:
                    log.warning("link %s: undecodable datagram (%d bytes): %s", self.name, len(data), e)
                self.rejected["undecodable datagram"] += 1
                msgs = []
            if mav.buf_len():
                self.rejected["truncated frame"] += 1
            mav.buf, mav.buf_index, mav.expected_length = bytearray(), 0, self._reset_length
            good = [m for m in msgs if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN_")]
            if len(good) != len(msgs):  # the frames refused for their signature `LinkSigning` has counted
                unknown = sum(m.get_type().startswith("UNKNOWN_") for m in msgs)
                if unknown:
                    self.rejected["unknown message id"] += unknown
                if bad := sum(m.get_type() == "BAD_DATA" and m.reason != SIGNATURE_REFUSED for m in msgs):
                    self.rejected["bad data"] += bad
            if self.tlog is not None:
                for m in good:
                    if m.get_msgId() != mavlink.MAVLINK_MSG_ID_SETUP_SIGNING:  # a key never goes to a log (spec)
                        self.tlog.write(m.get_msgbuf())
            out.extend(good)
        return out

    def close(self) -> None:
        if self.rejected:
            log.info("link %s: rejected frames %s", self.name, dict(sorted(self.rejected.items())))
        self.conn.close()


Handler = Callable[[object, Link], None]


class Dispatcher:
    """Owns the links; routes each received message to the handlers registered for its type."""

    def __init__(self, specs: list[LinkSpec], sysid: int = 1, compid: int = 1, tlog: TlogWriter | None = None) -> None:
        self.sysid, self.compid = sysid, compid
        self.tlog = tlog
        self.links = [Link(s, sysid, compid, tlog, link_id) for link_id, s in enumerate(specs)]
        self._poller = select.poll()  # registered once: a step's check costs one call, no descriptor lists
        for link in self.links:
            self._poller.register(link.conn.port, select.POLLIN)
        self._handlers: dict[str, list[Handler]] = {}
        self._new_peer: list[Callable[[Link, int, int], None]] = []
        self._refused: list[Callable[[Link, str, int], None]] = []

    def register(self, msg_type: str, handler: Handler) -> None:
        self._handlers.setdefault(msg_type, []).append(handler)

    def on_new_peer(self, callback: Callable[[Link, int, int], None]) -> None:
        self._new_peer.append(callback)

    def on_refused(self, callback: Callable[[Link, str, int], None]) -> None:
        """`callback(link, reason, message id)` for each frame dropped for its signature, after the poll read it."""
        self._refused.append(callback)

    def set_signing(self, key: bytes | None, timestamp: int) -> None:
        """Signing on every link with `key` from `timestamp` on (`Link.set_signing`); None: off."""
        for link in self.links:
            link.set_signing(key, timestamp)

    def advance_signing(self, timestamp: int) -> int:
        """Bring every link's signing timestamp up to `timestamp` (the clock); returns the newest one."""
        return max((link.advance_signing(timestamp) for link in self.links), default=timestamp)

    def poll(self) -> int:
        """Receive everything pending on every link and dispatch it; returns the number of messages.

        One `poll` finds the links with pending datagrams (or errors); only those are read."""
        count = 0
        events = self._poller.poll(0)
        if not events:
            return 0
        ready = {fd for fd, _event in events}
        for link in self.links:
            if link.conn.port.fileno() not in ready:
                continue
            received = link.receive()
            refused, link.signing.refused = link.signing.refused, []
            for reason, msgid in refused:
                for cb in self._refused:
                    cb(link, reason, msgid)
            for msg in received:
                src = (msg.get_srcSystem(), msg.get_srcComponent())
                if src == (self.sysid, self.compid):
                    continue  # our own traffic echoed by a router
                count += 1
                if src not in link.peers:
                    link.peers.add(src)
                    for cb in self._new_peer:
                        cb(link, *src)
                for handler in self._handlers.get(msg.get_type(), ()):
                    try:
                        handler(msg, link)
                    except Exception:
                        log.exception("link %s: handler for %s failed", link.name, msg.get_type())
        return count

    def hold(self) -> None:
        """Collect what every link sends into one datagram per link (`Link.hold`) until `release`."""
        for link in self.links:
            link.hold()

    def release(self) -> None:
        """Send what the links hold (`Link.release`: one datagram each) and send at once again."""
        for link in self.links:
            link.release()

    def broadcast(self, msg) -> None:
        """Send `msg` on every link, packed once (`Link.send` with the first link's frame)."""
        frame = None
        for link in self.links:
            frame = link.send(msg, frame) or frame

    def close(self) -> None:
        for link in self.links:
            link.release()
            link.close()
        if self.tlog is not None:
            self.tlog.close()

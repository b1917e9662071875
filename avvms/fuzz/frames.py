"""Hostile MAVLink frames, seeded (docs/fuzzing.md §2): every generator draws from one `random.Random`.

A `FrameFactory` builds the byte strings the targets send: random bytes; frames with a valid CRC (MAVLink 2 and,
for ids < 256, MAVLink 1) around random field values of a given message id, also with NaN / inf in every float
field; truncated and oversized frames; frames with the signed flag and a random signature; and the protocol steps
out of order (`mission_steps`, `param_steps`). Field values are drawn per wire type, edge values first
(`FLOAT_EDGES`, integer bounds). Nothing here opens a socket.
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from mav_bridge import dialect
from mav_bridge.hil.wire import CRC_LEN, HEADER_LEN, STX_V2, MessageType, crc16, frame

mavlink = dialect.load()

STX_V1 = 0xFE
MAX_PAYLOAD = 255
SIGNATURE_LEN = 13  # link id, 48-bit timestamp, 48-bit signature (MAVLink 2 signing)
INCOMPAT_SIGNED = 0x01
FLOAT_EDGES = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 3.4e38, -3.4e38, 1e-45)
NON_FINITE = (math.nan, math.inf, -math.inf)
_INT_RANGES = {"int8_t": (-2**7, 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-2**15, 2**15 - 1),
               "uint16_t": (0, 2**16 - 1), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
               "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1), "uint8_t_mavlink_version": (0, 255)}


@dataclass(frozen=True)
class Frame:
    """One hostile item: the bytes sent (one datagram, or a chunk of a TCP stream) and what kind it is."""

    kind: str
    data: bytes


class FrameFactory:
    """Seeded source of hostile frames from (`src_system`, `src_component`) addressed to `target` (sysid, compid)."""

    def __init__(self, seed: int, src_system: int = 245, src_component: int = 190,
                 target: tuple[int, int] = (1, 1)) -> None:
        self.rng = random.Random(seed)
        self.src = (src_system, src_component)
        self.target = target
        self._seq = 0
        self._types: dict[int, MessageType] = {}
        self.guard: Callable[[int, dict[str, Any]], None] | None = None
        """Called with (msgid, fields) before each random-field frame is packed: a port's rule for what it must
        never be sent (`avvms.fuzz.ports`)."""

    # -- field values ----------------------------------------------------------------------------------
    def value(self, ftype: str, finite: bool | None = None) -> Any:
        """A random value of MAVLink wire type `ftype`; floats: `finite` True (finite only), False (NaN / inf only),
        None (either, edges often)."""
        r = self.rng
        if ftype in ("float", "double"):
            if finite is False:
                return r.choice(NON_FINITE)
            if finite is None and r.random() < 0.3:
                return r.choice(FLOAT_EDGES)
            x = r.choice((r.uniform(-1.0, 1.0), r.uniform(-1e4, 1e4), float(r.randint(-70000, 70000))))
            return x if ftype == "double" else struct.unpack("<f", struct.pack("<f", x))[0]
        if ftype == "char":
            return bytes(r.getrandbits(8) for _ in range(r.randint(0, 16)))
        lo, hi = _INT_RANGES[ftype]
        return r.choice((lo, hi, 0, 1, r.randint(lo, hi), r.randint(0, min(hi, 300))))

    def fields(self, cls: Any, finite: bool | None = None, **fixed: Any) -> dict[str, Any]:
        """Random values for every field of message class `cls` (arrays as lists), `fixed` ones as given; the target
        fields address `self.target` half of the time."""
        out: dict[str, Any] = {}
        types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
        for name, length in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
            ftype = types[name]
            if ftype == "char":
                out[name] = self.value("char")[:length or 1]
            elif length:
                out[name] = [self.value(ftype, finite) for _ in range(length)]
            else:
                out[name] = self.value(ftype, finite)
        if self.rng.random() < 0.5:
            for name, value in zip(("target_system", "target_component"), self.target, strict=True):
                if name in out:
                    out[name] = value
        out.update(fixed)
        return out

    # -- frames ----------------------------------------------------------------------------------------
    def _kind(self, cls: Any) -> MessageType:
        kind = self._types.get(cls.id)
        if kind is None:
            kind = self._types[cls.id] = MessageType(cls)
        return kind

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) % 256
        return self._seq

    def payload(self, cls: Any, values: dict[str, Any]) -> bytes:
        """The full wire-order payload of `values` (as `fields` returns them)."""
        args: list[Any] = []
        types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
        for name, length in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
            if types[name] == "char" or not length:
                args.append(values[name])
            else:
                args += values[name]
        return self._kind(cls).struct.pack(*args)

    def message(self, msgid: int, finite: bool | None = None, version: int = 2, extra: bytes = b"",
                **fixed: Any) -> bytes:
        """A valid-CRC frame of message `msgid` with random (or `fixed`) field values, `guard` applied; MAVLink
        `version` 1 (ids < 256) or 2. `extra`: bytes after the full payload, beyond every field (an oversized frame
        whose fields are still the guarded ones)."""
        cls = mavlink.mavlink_map[msgid]
        values = self.fields(cls, finite, **fixed)
        if self.guard is not None:
            self.guard(msgid, values)
        payload = self.payload(cls, values)
        if version == 1 and msgid < 256:
            return self._v1(cls, payload + extra)
        if extra:
            body = (payload + extra)[:MAX_PAYLOAD]
            head = bytes((STX_V2, len(body), 0, 0, self._next_seq(), *self.src, *msgid.to_bytes(3, "little")))
            return head + body + crc16(bytes((cls.crc_extra,)), crc16(head[1:] + body)).to_bytes(2, "little")
        return frame(self._kind(cls), payload, self._next_seq(), *self.src)

    def _v1(self, cls: Any, payload: bytes) -> bytes:
        """A MAVLink 1 frame (header FE, len, seq, sysid, compid, 8-bit msgid) of the whole `payload` (MAVLink 1 has
        no truncation; extension fields and `extra` bytes make it longer than a MAVLink 1 receiver expects)."""
        body = payload[:MAX_PAYLOAD]
        data = bytes((STX_V1, len(body), self._next_seq(), *self.src, cls.id)) + body
        crc = crc16(bytes((cls.crc_extra,)), crc16(data[1:]))
        return data + crc.to_bytes(2, "little")

    def random_bytes(self, n: int | None = None) -> bytes:
        """`n` (else 1..300) random bytes, start markers included at random places half of the time."""
        r = self.rng
        data = bytearray(r.getrandbits(8) for _ in range(n if n is not None else r.randint(1, 300)))
        if data and r.random() < 0.5:
            data[r.randrange(len(data))] = r.choice((STX_V1, STX_V2))
        return bytes(data)

    def truncated(self, data: bytes) -> bytes:
        """`data` cut at a random point (a header without its payload, a frame without its CRC, ...)."""
        return data[:self.rng.randrange(max(1, len(data)))]

    def oversized(self, msgid: int) -> bytes:
        """A frame of `msgid` longer than its message: random bytes after the full payload (length byte and CRC
        consistent), or random bytes after the frame itself (256..2000): a frame parsers must bound."""
        r = self.rng
        if r.random() < 0.5:
            return self.message(msgid, extra=self.random_bytes(r.randint(1, 255)))
        return self.message(msgid) + self.random_bytes(r.randint(256, 2000))

    def signed(self, data: bytes) -> bytes:
        """A MAVLink 2 `data` with the signed incompat flag and a random 13-byte signature (CRC recomputed)."""
        if data[0] != STX_V2:
            return data
        head = bytearray(data[:HEADER_LEN])
        head[2] |= INCOMPAT_SIGNED
        msgid = data[7] | data[8] << 8 | data[9] << 16
        cls = mavlink.mavlink_map.get(msgid)
        extra = bytes((cls.crc_extra,)) if cls is not None else b"\x00"
        body = data[HEADER_LEN:-CRC_LEN]
        crc = crc16(extra, crc16(bytes(head[1:]) + body))
        return bytes(head) + body + crc.to_bytes(2, "little") + self.random_bytes(SIGNATURE_LEN)

    def unknown_id(self) -> bytes:
        """A valid-CRC-looking MAVLink 2 frame of a message id the dialect does not define."""
        r = self.rng
        while True:
            msgid = r.randrange(1 << 24)
            if msgid not in mavlink.mavlink_map:
                break
        body = self.random_bytes(r.randint(1, 255))
        head = bytes((STX_V2, len(body), 0, 0, self._next_seq(), *self.src, msgid & 0xFF, msgid >> 8 & 0xFF,
                      msgid >> 16))
        return head + body + crc16(b"\x00", crc16(head[1:] + body)).to_bytes(2, "little")

    def hostile(self, msgids: Sequence[int]) -> Frame:
        """One hostile item for a port handling `msgids`: a random pick of the kinds above."""
        r = self.rng
        roll = r.random()
        if roll < 0.15:
            return Frame("random bytes", self.random_bytes())
        if roll < 0.20:
            return Frame("unknown id", self.unknown_id())
        msgid = r.choice(msgids) if r.random() < 0.8 else r.choice(tuple(mavlink.mavlink_map))
        if roll < 0.50:
            return Frame("random fields", self.message(msgid))
        if roll < 0.62:
            return Frame("non-finite fields", self.message(msgid, finite=False))
        if roll < 0.70:
            return Frame("mavlink1", self.message(msgid, version=1))
        if roll < 0.80:
            return Frame("truncated", self.truncated(self.message(msgid)))
        if roll < 0.90:
            return Frame("oversized", self.oversized(msgid))
        if roll < 0.95:
            return Frame("signed", self.signed(self.message(msgid)))
        return Frame("concatenated", b"".join(self.message(r.choice(msgids)) for _ in range(r.randint(2, 8))))

    # -- protocol steps out of order -------------------------------------------------------------------
    def mission_steps(self) -> Iterable[Frame]:
        """A mission-protocol exchange out of order: items without a count, wrong sequence numbers, a count of 0 or
        65535, acks and requests at odd times, a clear in the middle (docs/fuzzing.md §2)."""
        r = self.rng
        ts, tc = self.target
        mtype = r.choice((0, 0, 1, 2, 255))  # MAV_MISSION_TYPE: mission, fence, rally, all, invalid
        ids = mavlink
        steps = [
            (ids.MAVLINK_MSG_ID_MISSION_ITEM_INT, {"seq": r.randint(0, 70000) % 65536}),
            (ids.MAVLINK_MSG_ID_MISSION_ACK, {}),
            (ids.MAVLINK_MSG_ID_MISSION_COUNT, {"count": r.choice((0, 1, 3, 65535))}),
            (ids.MAVLINK_MSG_ID_MISSION_ITEM_INT, {"seq": r.choice((0, 1, 2, 7, 65535))}),
            (ids.MAVLINK_MSG_ID_MISSION_ITEM, {"seq": r.choice((0, 1))}),
            (ids.MAVLINK_MSG_ID_MISSION_REQUEST_INT, {"seq": r.choice((0, 5, 65535))}),
            (ids.MAVLINK_MSG_ID_MISSION_REQUEST, {"seq": r.choice((0, 5))}),
            (ids.MAVLINK_MSG_ID_MISSION_REQUEST_LIST, {}),
            (ids.MAVLINK_MSG_ID_MISSION_CLEAR_ALL, {}),
            (ids.MAVLINK_MSG_ID_MISSION_SET_CURRENT, {"seq": r.choice((0, 3, 65535))}),
        ]
        r.shuffle(steps)
        for msgid, fixed in steps[:r.randint(2, len(steps))]:
            fixed = {"target_system": ts, "target_component": tc, "mission_type": mtype, **fixed}
            cls = mavlink.mavlink_map[msgid]
            fixed = {k: v for k, v in fixed.items() if k in cls.fieldnames}
            yield Frame("mission protocol", self.message(msgid, **fixed))

    def param_steps(self, known: Sequence[str]) -> Iterable[Frame]:
        """Parameter-protocol steps: PARAM_SET of unknown names, known names with NaN / inf / huge values or a wrong
        type, reads by out-of-range index or unknown name, list requests in the middle."""
        r = self.rng
        ts, tc = self.target
        name = r.choice(known).encode() if r.random() < 0.6 else self.value("char")
        value = r.choice((*NON_FINITE, 3.4e38, -3.4e38)) if r.random() < 0.8 else self.value("float")
        unknown = f"FUZZ_{r.randrange(10**6)}".encode()
        steps = [
            (mavlink.MAVLINK_MSG_ID_PARAM_SET, {"param_id": name, "param_value": value,
                                                "param_type": r.choice((0, 1, 6, 9, 10, 200))}),
            (mavlink.MAVLINK_MSG_ID_PARAM_SET, {"param_id": unknown, "param_value": self.value("float")}),
            (mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ, {"param_id": unknown, "param_index": -1}),
            (mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ, {"param_id": b"", "param_index": r.choice((-2, 999, 32767))}),
            (mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, {}),
        ]
        for msgid, fixed in steps[:r.randint(1, len(steps))]:
            yield Frame("param protocol", self.message(msgid, target_system=ts, target_component=tc, **fixed))


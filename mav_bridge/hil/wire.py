"""MAVLink 2 framing of the HIL link's messages with precompiled structs: no pymavlink message objects per step.

`frame` builds the bytes pymavlink's `MAVLink_message.pack` builds (unsigned MAVLink 2: header, payload with its
trailing zeros cut, CRC-16/MCRF4XX over header, payload and the message's crc_extra; mavlink-devguide
"Serialization"), `frame_into` writes them into a caller's buffer. `FastParser` reads the frames of the HIL message
types (`HilMessage` views with pymavlink's field names) after a header, length and CRC check and hands everything
else to pymavlink's robust parser, so malformed bytes, unknown ids and other messages come back exactly as
`MAVLink.parse_buffer` returns them.
"""

from __future__ import annotations

import collections
import functools
import operator
import struct
from typing import Any

from pymavlink.generator.mavcrc import x25crc

try:  # the C CRC pymavlink itself uses when installed
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - pymavlink's pure-Python CRC, same values
    _mcrf4xx = None

STX_V2 = 0xFD
HEADER_LEN = 10  # STX, len, incompat, compat, seq, sysid, compid, msgid (3 bytes)
CRC_LEN = 2
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


def _crc16_python(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:  # pragma: no cover
    acc = x25crc()
    acc.crc = crc
    acc.accumulate(bytes(data))
    return acc.crc


crc16 = _mcrf4xx if _mcrf4xx is not None else _crc16_python
"""crc16(data, crc=0xFFFF): CRC-16/MCRF4XX (X.25) of `data` continuing from `crc`, as pymavlink's `x25crc`."""


_new_tuple = tuple.__new__  # a view from its grouped values in one C call (the named tuple's __new__ is Python)


class HilMessage:
    """Base of the decoded HIL messages: immutable views (named tuples) with pymavlink's field names as attributes
    (arrays as tuples) and `get_type`; one subclass per message type (`MessageType.view`)."""

    __slots__ = ()
    msgname = ""

    def get_type(self) -> str:
        return self.msgname


class MessageType:
    """One message type's wire layout: id, name, crc_extra and payload struct (pymavlink's, in wire field order).

    `view`: the `HilMessage` class of its decoded values, fields in wire order; `group` turns an unpacked payload
    tuple into them (arrays as tuples)."""

    __slots__ = ("msgid", "name", "struct", "size", "crc_extra", "id_bytes", "view", "group")

    def __init__(self, cls: Any):
        self.msgid: int = cls.id
        self.name: str = cls.msgname
        self.struct: struct.Struct = cls.unpacker
        self.size: int = cls.unpacker.size
        self.crc_extra = bytes([cls.crc_extra])
        self.id_bytes = (cls.id & 0xFFFF, cls.id >> 16)
        self.view = _view_class(cls.msgname, tuple(cls.ordered_fieldnames))
        items, pos = [], 0  # per field: its index in the unpacked tuple, or the slice of an array field
        for length in cls.array_lengths:
            items.append(slice(pos, pos + length) if length else pos)
            pos += max(length, 1)
        self.group = operator.itemgetter(*items)


@functools.cache
def _view_class(name: str, fields: tuple[str, ...]) -> type:
    base = collections.namedtuple(name, fields)
    return type(name, (base, HilMessage), {"__slots__": (), "msgname": name})


def frame(kind: MessageType, payload: bytes, seq: int, src_system: int, src_component: int) -> bytes:
    """One unsigned MAVLink 2 frame of `payload` (the full wire-order struct), byte-identical to pymavlink's pack."""
    body = payload.rstrip(b"\x00") or payload[:1]  # MAVLink 2 payload truncation (at least one byte stays)
    data = _HEADER.pack(STX_V2, len(body), 0, 0, seq, src_system, src_component, *kind.id_bytes) + body
    return data + _CRC.pack(crc16(kind.crc_extra, crc16(data[1:])))


def frame_into(buf: bytearray, offset: int, kind: MessageType, seq: int, src_system: int, src_component: int,
               *wire_values: Any) -> int:
    """Write the frame `frame` builds for `wire_values` (the payload fields in wire order, arrays flattened) into
    `buf` at `offset`, without intermediate bytes objects; returns the offset after it. `buf` must hold
    HEADER_LEN + kind.size + CRC_LEN bytes from `offset`."""
    start = offset + HEADER_LEN
    kind.struct.pack_into(buf, start, *wire_values)
    view = memoryview(buf)
    mlen = len(view[start:start + kind.size].tobytes().rstrip(b"\x00")) or 1  # MAVLink 2 payload truncation
    _HEADER.pack_into(buf, offset, STX_V2, mlen, 0, 0, seq, src_system, src_component, *kind.id_bytes)
    end = start + mlen
    _CRC.pack_into(buf, end, crc16(kind.crc_extra, crc16(view[offset + 1:end])))
    return end + CRC_LEN


class FastParser:
    """Parses a byte stream: frames of the `types` (by id) as `HilMessage`, the rest with pymavlink's parser `mav`.

    A frame takes the fast path only if it is complete, unsigned, incompat_flags 0 and its CRC matches; from the
    first byte that is not such a frame, the rest of the data goes to `mav.parse_buffer` (which also keeps any
    partial frame it holds), so bad bytes are reported as pymavlink reports them. A partial frame at the end is
    kept here while pymavlink's buffer is empty."""

    def __init__(self, mav: Any, types: dict[int, MessageType]):
        self.mav, self.types = mav, types
        self._tail = b""

    def parse(self, data: bytes | memoryview) -> list[Any]:
        """Messages (and pymavlink's `MAVLink_bad_data` items) found in `data` after what came before. `data` may be
        a view of a receive buffer: nothing here keeps a reference to it."""
        if self.mav.buf_len() > 0:  # pymavlink holds a partial frame: it must see the next bytes first
            return self.mav.parse_buffer(data) or []
        buf = self._tail + data if self._tail else data
        self._tail = b""
        out: list[Any] = []
        i, n, types = 0, len(buf), self.types
        while i < n:
            if buf[i] != STX_V2:
                break
            if n - i < HEADER_LEN:  # wait for the rest of this header
                self._tail = bytes(buf[i:])
                return out
            _, mlen, incompat, _, _, _, _, id_low, id_high = _HEADER.unpack_from(buf, i)
            kind = types.get(id_low | id_high << 16)
            if kind is None or incompat != 0:
                break
            end = i + HEADER_LEN + mlen + CRC_LEN
            if end > n:  # wait for the rest of this frame
                self._tail = bytes(buf[i:])
                return out
            if buf[end - 2] | buf[end - 1] << 8 != crc16(kind.crc_extra, crc16(buf[i + 1:end - CRC_LEN])):
                break
            payload = buf[i + HEADER_LEN:end - CRC_LEN]
            if mlen < kind.size:
                payload = bytes(payload) + bytes(kind.size - mlen)
            out.append(_new_tuple(kind.view, kind.group(kind.struct.unpack_from(payload))))
            i = end
        if i < n:
            out += self.mav.parse_buffer(buf[i:]) or []
        return out

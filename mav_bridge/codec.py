"""MAVLink message -> JSON-safe dict (NaN/inf -> null, bytes -> text or ints), for any dialect.

Nothing here knows Zenoh or our vehicle: it works on whatever pymavlink decoded.
"""

from __future__ import annotations

import json
import math
from typing import Any

# MAVLink 2 / 1 frame layout (mavlink-devguide "Serialization"): offsets of sysid, compid and msgid.
_V2_MARKER = 0xFD
_V1_MARKER = 0xFE


def sanitize(value: Any) -> Any:
    """A JSON-safe copy of a decoded field value: non-finite floats become None, bytes become str.

    MAVLink arrays hold numbers only (char arrays decode to str), so lists are handled in one flat pass.
    """
    kind = type(value)
    if kind is float:
        return value if math.isfinite(value) else None
    if kind is list or kind is tuple:
        return [None if type(v) is float and not math.isfinite(v) else v for v in value]
    if kind is bytes or kind is bytearray:
        return value.decode("utf-8", errors="replace").rstrip("\x00")
    if kind is str:
        return value.rstrip("\x00")
    return value


def message_fields(msg: Any) -> dict[str, Any]:
    """The decoded fields of a pymavlink message as a JSON-safe dict (field order of the XML)."""
    if msg.get_type().startswith("UNKNOWN_"):
        return {"payload_hex": bytes(msg.get_msgbuf()).hex()}
    return {name: sanitize(getattr(msg, name, None)) for name in msg.get_fieldnames()}


def vehicle_time_s(msg: Any) -> float | None:
    """Vehicle time of a message in s, from `time_boot_ms` or `time_usec`, or None if it has neither."""
    ms = getattr(msg, "time_boot_ms", None)
    if isinstance(ms, int):
        return ms / 1e3
    us = getattr(msg, "time_usec", None)
    if isinstance(us, int):
        return us / 1e6
    return None


def message_source(msg: Any) -> tuple[int, int, int]:
    """(sysid, compid, msgid) of a message; for messages of unknown id, read from the raw frame."""
    if msg.get_type().startswith("UNKNOWN_"):
        buf = bytes(msg.get_msgbuf())
        if len(buf) >= 10 and buf[0] == _V2_MARKER:
            return buf[5], buf[6], buf[7] | buf[8] << 8 | buf[9] << 16
        if len(buf) >= 6 and buf[0] == _V1_MARKER:
            return buf[3], buf[4], buf[5]
        return 0, 0, int(msg.get_type()[len("UNKNOWN_"):])
    return msg.get_srcSystem(), msg.get_srcComponent(), msg.get_msgId()


def message_to_dict(msg: Any) -> dict[str, Any]:
    """The JSON form of a message published on `mavlink/<MSGNAME>`: source, name, vehicle time and fields.

    Fields sit under "fields" so that message fields named like our metadata (MISSION_CURRENT.seq) stay apart.
    """
    sysid, compid, msgid = message_source(msg)
    return {"t": vehicle_time_s(msg), "sysid": sysid, "compid": compid, "msgid": msgid,
            "name": msg.get_type(), "fields": message_fields(msg)}


def encode_json(payload: dict[str, Any]) -> bytes:
    """Compact JSON bytes; raises ValueError if a non-finite float slipped through (callers sanitize)."""
    return json.dumps(payload, separators=(",", ":"), allow_nan=False).encode()

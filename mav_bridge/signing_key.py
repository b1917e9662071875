"""The MAVLink 2 signing key file and timestamp: one definition for the autopilot (which writes the file) and the
bridge (which reads it) (docs/mavlink.md §8).

The file is PX4's `mavlink-signing-key.bin` (PX4 docs/en/mavlink/message_signing.md "Key Storage"): the 32-byte
secret key, then the signing timestamp as uint64 little-endian. Timestamps count 10 us units since
2015-01-01 00:00 UTC (mavlink-devguide `guide/message_signing.md`).
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable

KEY_FILE_NAME = "mavlink-signing-key.bin"  # PX4: /mavlink/mavlink-signing-key.bin on the SD card
KEY_BYTES = 32
_KEY_FILE = struct.Struct("<32sQ")
KEY_FILE_BYTES = _KEY_FILE.size
EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01 00:00:00 UTC, the signing timestamp's origin
TICKS_PER_S = 100_000  # signing timestamp units (10 us) per second
SIGNATURE_BLOCK_BYTES = 13  # a signed frame ends with link id (1), timestamp (6), signature (6)


def signing_timestamp(unix_s: float) -> int:
    """The signing timestamp (10 us units since 2015-01-01 UTC) of the Unix time `unix_s` (s); 0 before 2015."""
    return max(0, int((unix_s - EPOCH_UNIX_S) * TICKS_PER_S))


def signing_now() -> int:
    """The signing timestamp of the wall clock now."""
    return signing_timestamp(time.time())


def pack_key_file(key: bytes, timestamp: int) -> bytes:
    """The 40 bytes of the key file: `key` (32 bytes), then `timestamp` as uint64 little-endian."""
    if len(key) != KEY_BYTES:
        raise ValueError(f"a signing key has {KEY_BYTES} bytes, not {len(key)}")
    return _KEY_FILE.pack(key, timestamp)


def unpack_key_file(data: bytes) -> tuple[bytes, int]:
    """(key, timestamp) of a key file's bytes; ValueError unless it has exactly 40 bytes."""
    if len(data) != _KEY_FILE.size:
        raise ValueError(f"{len(data)} bytes, expected {_KEY_FILE.size} (32-byte key + 8-byte timestamp)")
    key, timestamp = _KEY_FILE.unpack(data)
    return key, timestamp


def check_keeping_streams(check: Callable[[bytearray, int, int], bool], streams: dict,
                          msgbuf: bytearray, src_system: int, src_component: int) -> tuple[bool, bool]:
    """pymavlink's signature `check` (its `MAVLink.check_signature`) of one signed frame, with the stream's
    timestamp in `streams` (its `signing.stream_timestamps`) left as it was when the check fails: pymavlink records
    a stream's timestamp before it compares the signature, so one forged frame with a far-future timestamp would
    make the real sender's frames look replayed. Returns (accepted, replay): `replay` when the check failed with
    the stream's timestamp unmoved (the frame's timestamp did not pass it), else a bad signature."""
    stream = (msgbuf[-SIGNATURE_BLOCK_BYTES], src_system, src_component)  # (link id, sysid, compid)
    before = streams.get(stream)
    if check(msgbuf, src_system, src_component):
        return True, False
    replay = streams.get(stream) == before
    if before is None:
        streams.pop(stream, None)
    else:
        streams[stream] = before
    return False, replay

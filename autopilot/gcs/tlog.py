"""MAVLink telemetry log (`.tlog`): every message sent and received on the GCS links, as QGroundControl writes.

Format (pymavlink's `mavlogdump.py` reads it): per message an 8-byte big-endian timestamp in µs since the
Unix epoch (wall clock, as QGC and MAVProxy stamp it), then the raw MAVLink frame. Flush policy
(docs/crash_safety.md §3): records collect in memory and go to the file in one write(2) of whole records every
`FLUSH_PERIOD_S` of wall time, when `BUFFER_BYTES` have collected, on `flush` and on `close` (SIGTERM), so a
SIGKILL loses at most the last `FLUSH_PERIOD_S` and the file always ends on a record boundary. A restarted
autopilot appends to the file (the log of the run before the restart stays). A failing disk never stops the loop
(logged once, then the log is dropped).
"""

from __future__ import annotations

import io
import logging
import struct
import time
from collections.abc import Callable
from pathlib import Path

log = logging.getLogger(__name__)

_STAMP = struct.Struct(">Q")
FLUSH_PERIOD_S = 1.0
"""Wall time (s) between two writes of the collected records to the file: what a SIGKILL can lose."""
BUFFER_BYTES = 1 << 16
"""Collected bytes that are written at once, before FLUSH_PERIOD_S is up."""


class TlogWriter:
    """Appends stamped MAVLink frames to `path` (see the module docstring for the flush policy)."""

    def __init__(self, path: str | Path, wall_clock: Callable[[], float] = time.time):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: io.FileIO | None = io.FileIO(self.path, "ab")  # unbuffered: each flush is one write of records
        self._wall = wall_clock
        self._pending = bytearray()
        self._flush_at = self._wall() + FLUSH_PERIOD_S
        self.messages = 0

    def write(self, frame: bytes) -> None:
        """Append one raw MAVLink frame stamped with the wall clock."""
        if self._file is None or not frame:
            return
        now = self._wall()
        self._pending += _STAMP.pack(int(now * 1e6))
        self._pending += frame
        self.messages += 1
        if now >= self._flush_at or len(self._pending) >= BUFFER_BYTES:
            self.flush()

    def flush(self) -> None:
        """Write the collected records to the file (one write(2); the OS has them, a SIGKILL keeps them)."""
        if self._file is None:
            return
        self._flush_at = self._wall() + FLUSH_PERIOD_S
        if not self._pending:
            return
        data = bytes(self._pending)
        self._pending.clear()
        try:
            written = 0
            while written < len(data):  # a regular file takes it whole; a short write goes on where it stopped
                written += self._file.write(data[written:])
        except OSError as exc:
            log.error("tlog %s: write failed (%s); telemetry log stopped", self.path, exc)
            self._file.close()
            self._file = None

    def close(self) -> None:
        """Flush and close (the autopilot's exit, also after SIGTERM / SIGINT)."""
        self.flush()
        if self._file is not None:
            self._file.close()
            self._file = None

"""MAVLink telemetry log (`.tlog`): every message sent and received on the GCS links, as QGroundControl writes.

Format (pymavlink's `mavlogdump.py` reads it): per message an 8-byte big-endian timestamp in µs since the
Unix epoch (wall clock, as QGC and MAVProxy stamp it), then the raw MAVLink frame. Writes are buffered;
`close` flushes. A failing disk never stops the loop (logged once, then the log is dropped).
"""

from __future__ import annotations

import logging
import struct
import time
from collections.abc import Callable
from pathlib import Path

log = logging.getLogger(__name__)

_STAMP = struct.Struct(">Q")


class TlogWriter:
    def __init__(self, path: str | Path, wall_clock: Callable[[], float] = time.time):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb", buffering=1 << 16)
        self._wall = wall_clock
        self.messages = 0

    def write(self, frame: bytes) -> None:
        """Append one raw MAVLink frame stamped with the wall clock."""
        if self._file is None or not frame:
            return
        try:
            self._file.write(_STAMP.pack(int(self._wall() * 1e6)) + bytes(frame))
            self.messages += 1
        except OSError as exc:
            log.error("tlog %s: write failed (%s); telemetry log stopped", self.path, exc)
            self._file = None

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

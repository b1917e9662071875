"""Atomic file writes for the autopilot's persistent state (parameters, missions, the signing key), safe against
SIGKILL and power loss (docs/crash_safety.md §2)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def atomic_write_bytes(path: str | Path, data: bytes, mode: int | None = None) -> None:
    """Write `data` to `path` atomically: a temporary file in the same directory (file mode `mode`, set before any
    byte is written; None: mkstemp's 0600), fsync, rename over it, fsync of the directory. A process killed at
    any point leaves either the old or the new file at `path`, never a mix (rename(2) is atomic); the directory
    fsync makes the rename itself durable."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        if mode is not None:
            os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_directory(path.parent)


def atomic_write_text(path: str | Path, text: str) -> None:
    """`atomic_write_bytes` of `text` in UTF-8."""
    atomic_write_bytes(path, text.encode())


def discard_stale_temporaries(path: str | Path) -> int:
    """Delete the temporary files `atomic_write_bytes` left beside `path` when a process was killed before its
    rename (never the file itself); returns how many. Call it when the owner starts, before it writes."""
    path = Path(path)
    removed = 0
    for tmp in path.parent.glob(f"{path.name}*.tmp"):
        tmp.unlink(missing_ok=True)
        removed += 1
    return removed


def _fsync_directory(directory: Path) -> None:
    """fsync a directory (its entries: a rename in it); a platform without directory descriptors skips it."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # e.g. a file system that refuses fsync on directories
        pass
    finally:
        os.close(fd)

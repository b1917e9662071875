"""The .tlog's flush policy (docs/crash_safety.md §3) with an injected wall clock: records reach the file only in
whole-record writes, at most FLUSH_PERIOD_S late, a restart appends; and the persistence helpers (§2)."""

from __future__ import annotations

import struct

from autopilot.gcs.tlog import FLUSH_PERIOD_S, TlogWriter
from autopilot.persistence import atomic_write_text, discard_stale_temporaries

FRAME = bytes.fromhex("fd09000000010100000000000000000203510403")  # 20 bytes, content irrelevant here
RECORD = 8 + len(FRAME)


class Clock:
    def __init__(self) -> None:
        self.now = 1_000.0

    def __call__(self) -> float:
        return self.now


def test_records_reach_the_file_whole_and_at_most_a_flush_period_late(tmp_path):
    path, clock = tmp_path / "autopilot.tlog", Clock()
    tlog = TlogWriter(path, wall_clock=clock)
    for _ in range(3):
        tlog.write(FRAME)
    assert path.stat().st_size == 0  # collected, not yet written
    clock.now += FLUSH_PERIOD_S
    tlog.write(FRAME)
    assert path.stat().st_size == 4 * RECORD  # one write of whole records
    data = path.read_bytes()
    assert struct.unpack(">Q", data[:8])[0] == 1_000_000_000 and data[8:RECORD] == FRAME
    tlog.write(FRAME)
    tlog.close()
    assert path.stat().st_size == 5 * RECORD  # close flushes


def test_a_restarted_writer_appends(tmp_path):
    path = tmp_path / "autopilot.tlog"
    for _ in range(2):
        tlog = TlogWriter(path, wall_clock=Clock())
        tlog.write(FRAME)
        tlog.close()
    assert path.stat().st_size == 2 * RECORD


def test_stale_temporaries_of_a_cut_short_write_are_discarded(tmp_path):
    target = tmp_path / "params.json"
    atomic_write_text(target, '{"A": 1}')
    (tmp_path / "params.jsonab12.tmp").write_text('{"A": ')  # a save killed before its rename
    (tmp_path / "mission.jsoncd34.tmp").write_text("[")  # another file's: not ours to delete
    assert discard_stale_temporaries(target) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.jsoncd34.tmp", "params.json"]
    assert target.read_text() == '{"A": 1}'

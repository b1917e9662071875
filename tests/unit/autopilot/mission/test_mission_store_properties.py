"""Property tests (hypothesis) of the mission store's persistence, no sockets: after any sequence of uploads and
clears the file reloads to the lists in memory, and clearing an empty list writes nothing (the flood of
MISSION_CLEAR_ALL `python -m avvms.fuzz` found stalling the lockstep on one fsync each; docs/fuzzing.md §5)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.mission.store import MissionItem, MissionStore

mission_types = st.sampled_from((0, 1, 2))
steps = st.one_of(st.tuples(st.just("clear"), mission_types),
                  st.tuples(st.just("replace"), mission_types, st.integers(0, 3)))


@settings(max_examples=60, deadline=None)
@given(st.lists(steps, max_size=10))
def test_the_file_always_reloads_to_what_is_in_memory(sequence):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mission.json"
        store = MissionStore(path)
        for kind, mtype, *n in sequence:
            if kind == "clear":
                store.clear(mtype)
            else:
                store.replace([MissionItem(0, 0, 16, z=float(i)) for i in range(n[0])], mtype)
        reloaded = MissionStore(path)
        for mtype in (0, 1, 2):
            assert [it.z for it in reloaded.items(mtype)] == [it.z for it in store.items(mtype)]


def test_clearing_an_empty_list_writes_nothing(tmp_path):
    path = tmp_path / "mission.json"
    store = MissionStore(path)
    for _ in range(100):  # fuzz: a flood of MISSION_CLEAR_ALL / MISSION_COUNT 0
        store.clear(0)
    assert not path.exists() and store.version == 0
    store.replace([MissionItem(0, 0, 16, z=1.0)])
    store.clear(0)
    written = path.stat().st_mtime_ns
    store.clear(0)
    assert path.stat().st_mtime_ns == written and store.version == 2

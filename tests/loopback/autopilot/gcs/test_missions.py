"""Mission protocol over loopback: upload, download, clear, set current, a hole in the sequence, a silent GCS,
invalid items, and MISSION_ITEM_REACHED / MISSION_CURRENT while the kinematic vehicle flies it."""

from __future__ import annotations

import math
import time

from autopilot.mission.store import MissionStore
from avvms.bench.gcs_harness import Harness

NAN = math.nan
HOME_LAT, HOME_LON = 473977420, 85455940


def _items(n: int = 3) -> list[tuple]:
    """(frame, command, p1..p4, x, y, z) rows: takeoff then waypoints ~1 m apart, relative altitude."""
    rows = [(6, 22, 0, 0, 0, NAN, HOME_LAT, HOME_LON, 2.0)]
    for i in range(1, n):
        rows.append((6, 16, 0, 0, 0, NAN, HOME_LAT + 90 * i, HOME_LON, 2.0))
    return rows


def _send_item(h: Harness, seq: int, row: tuple) -> None:
    frame, cmd, p1, p2, p3, p4, x, y, z = row
    h.mav.mission_item_int_send(1, 1, seq, frame, cmd, 0, 1, p1, p2, p3, p4, x, y, z, 0)


def upload(h: Harness, rows: list[tuple]):
    """Answer every MISSION_REQUEST_INT; returns the final MISSION_ACK."""
    h.drain()
    h.mav.mission_count_send(1, 1, len(rows), 0)
    while True:
        m = h.wait(["MISSION_REQUEST_INT", "MISSION_ACK"], timeout=2.0)
        if m is None or m.get_type() == "MISSION_ACK":
            return m
        _send_item(h, m.seq, rows[m.seq])


def download(h: Harness) -> list:
    h.drain()
    h.mav.mission_request_list_send(1, 1, 0)
    count = h.wait("MISSION_COUNT").count
    items = []
    for seq in range(count):
        h.mav.mission_request_int_send(1, 1, seq, 0)
        items.append(h.wait("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s))
    h.mav.mission_ack_send(1, 1, 0, 0)
    return items


def test_upload_download_round_trip(harness):
    rows = _items(4)
    ack = upload(harness, rows)
    assert ack is not None and ack.type == 0 and ack.mission_type == 0
    assert harness.missions.count() == 4
    got = download(harness)
    assert [(m.frame, m.command, m.x, m.y, m.z) for m in got] == [(r[0], r[1], r[6], r[7], r[8]) for r in rows]
    assert math.isnan(got[0].param4)


def test_clear_and_set_current(harness):
    upload(harness, _items(3))
    harness.mav.mission_set_current_send(1, 1, 2)
    cur = harness.wait("MISSION_CURRENT", lambda m: m.seq == 2)
    assert cur is not None and cur.total == 3
    harness.drain()
    harness.mav.mission_clear_all_send(1, 1, 0)
    ack = harness.wait("MISSION_ACK")
    assert ack.type == 0 and harness.missions.count() == 0


def test_hole_in_sequence_rerequests_expected_item(harness):
    rows = _items(3)
    harness.drain()
    harness.mav.mission_count_send(1, 1, 3, 0)
    assert harness.wait("MISSION_REQUEST_INT").seq == 0
    _send_item(harness, 0, rows[0])
    assert harness.wait("MISSION_REQUEST_INT").seq == 1
    _send_item(harness, 2, rows[2])  # skip item 1
    again = harness.wait("MISSION_REQUEST_INT")
    assert again.seq == 1 and harness.missions.count() == 0
    _send_item(harness, 1, rows[1])
    assert harness.wait("MISSION_REQUEST_INT").seq == 2
    _send_item(harness, 2, rows[2])
    assert harness.wait("MISSION_ACK").type == 0 and harness.missions.count() == 3


def test_silent_gcs_cancels_and_keeps_old_mission(harness):
    upload(harness, _items(2))
    harness.drain()
    harness.mav.mission_count_send(1, 1, 5, 0)
    t0 = time.monotonic()
    requests = 0
    while True:
        m = harness.wait(["MISSION_REQUEST_INT", "MISSION_ACK"], timeout=5.0)
        if m.get_type() == "MISSION_ACK":
            break
        requests += 1
    assert m.type == 15  # OPERATION_CANCELLED
    assert requests == 6 and 2.0 < time.monotonic() - t0 < 4.5  # first request + 5 retries at 0.5 s
    assert harness.missions.count() == 2


def test_invalid_item_refused(harness):
    rows = _items(2)
    rows[1] = (6, 16, 0, 0, 0, NAN, 2_000_000_000, HOME_LON, 2.0)  # latitude 200°
    ack = upload(harness, rows)
    assert ack.type == 10  # INVALID_PARAM5_X
    assert harness.missions.count() == 0
    ack = upload(harness, [(6, 31999, 0, 0, 0, 0, 0, 0, 0)])
    assert ack.type == 3  # UNSUPPORTED


def test_progress_reached_and_current_until_complete(harness):
    harness.command(400, 1, 0)
    upload(harness, _items(3))
    harness.drain()
    ack, _ = harness.command(176, 1, 4, 4)  # MAVSDK's start_mission: DO_SET_MODE MISSION
    assert ack.result == 0
    reached = []
    expired = harness.vehicle_timer(10.0)
    while len(reached) < 3 and not expired():
        m = harness.wait("MISSION_ITEM_REACHED", timeout=1.0)
        if m is not None:
            reached.append(m.seq)
    assert reached == [0, 1, 2]
    done = harness.wait("MISSION_CURRENT", lambda m: m.mission_state == 5, 3.0)
    assert done is not None and done.total == 3


def test_mission_persisted(tmp_path):
    path = tmp_path / "mission.json"
    h = Harness(tmp_path, mission_path=path)
    try:
        assert upload(h, _items(3)).type == 0
    finally:
        h.close()
    again = MissionStore(path)
    assert again.count() == 3 and math.isnan(again.items()[0].param4)


def test_float_mission_item_accepted_and_request_answered_with_float(harness):
    harness.drain()
    harness.mav.mission_count_send(1, 1, 1, 0)
    assert harness.wait("MISSION_REQUEST_INT").seq == 0
    harness.mav.mission_item_send(1, 1, 0, 3, 16, 0, 1, 0, 0, 0, NAN, 47.3979, 8.5457, 4.0, 0)
    assert harness.wait("MISSION_ACK").type == 0
    it = harness.missions.items()[0]
    # float32 degrees resolve ~4e-6° (0.4 m): the reason MISSION_ITEM_INT exists
    assert abs(it.x - 473979000) < 50 and abs(it.y - 85457000) < 50 and it.z == 4.0
    harness.mav.mission_request_send(1, 1, 0, 0)  # legacy request → float item
    m = harness.wait("MISSION_ITEM")
    assert abs(m.x - 47.3979) < 1e-6 and abs(m.y - 8.5457) < 1e-6

"""Signing (autopilot.gcs.signing): key file layout and lifecycle, SETUP_SIGNING rules, frames signed as pymavlink
signs them, and the receive side (pymavlink's checks through `LinkSigning`) refusing unsigned, forged and replayed
frames by reason. No sockets: pymavlink parsers on bytes."""

from __future__ import annotations

import stat
from collections import Counter

import pytest

from autopilot.gcs.signing import (
    BAD_SIGNATURE,
    REPLAY,
    RESTART_MARGIN_TICKS,
    SAVE_PERIOD_S,
    UNSIGNED,
    LinkSigning,
    SigningKey,
    mavlink,
    sign_frame,
)
from mav_bridge.signing_key import KEY_FILE_NAME, pack_key_file, signing_timestamp, unpack_key_file

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
T0 = 1_800_000_000.0  # a Unix time (2027) for the fake clocks


class Clock:
    """A settable Unix clock (s)."""

    def __init__(self, t: float = T0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def test_timestamp_units_and_key_file_layout():
    assert signing_timestamp(1420070400.0) == 0
    assert signing_timestamp(1420070401.5) == 150_000  # 10 us units since 2015-01-01 UTC
    assert signing_timestamp(0.0) == 0
    data = pack_key_file(KEY, 0x0102030405060708)
    assert len(data) == 40 and data[:32] == KEY and data[32:] == bytes([8, 7, 6, 5, 4, 3, 2, 1])  # PX4 layout
    assert unpack_key_file(data) == (KEY, 0x0102030405060708)
    with pytest.raises(ValueError, match="39 bytes"):
        unpack_key_file(data[:-1])
    with pytest.raises(ValueError):
        pack_key_file(KEY[:31], 0)


def test_provision_change_disable_and_restart(tmp_path):
    clock = Clock()
    path = tmp_path / KEY_FILE_NAME
    state = SigningKey(path, clock)
    assert state.key is None and not path.exists()
    assert state.setup(KEY, 0, signed=False, armed=True).text == "SETUP_SIGNING refused: armed"
    on = state.setup(KEY, 5, signed=False, armed=False)
    assert on.changed and on.text == "Signing on" and state.key == KEY
    assert state.timestamp == signing_timestamp(T0)  # max(initial, clock)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and unpack_key_file(path.read_bytes()) == (KEY, state.timestamp)
    refused = state.setup(OTHER_KEY, 0, signed=False, armed=False)
    assert not refused.changed and refused.text == "SETUP_SIGNING refused: unsigned" and state.key == KEY
    assert state.setup(bytes(32), 0, signed=False, armed=False).text == "SETUP_SIGNING refused: unsigned"
    changed = state.setup(OTHER_KEY, 0, signed=True, armed=False)
    assert changed.changed and changed.text == "Signing key changed"
    assert unpack_key_file(path.read_bytes())[0] == OTHER_KEY

    # periodic save: not before SAVE_PERIOD_S of clock, then the links' newest timestamp
    saved = unpack_key_file(path.read_bytes())[1]
    clock.t += SAVE_PERIOD_S / 2
    state.advance(state.now())
    assert unpack_key_file(path.read_bytes())[1] == saved
    clock.t += SAVE_PERIOD_S
    state.advance(state.now() + 7)
    assert unpack_key_file(path.read_bytes())[1] == signing_timestamp(clock.t) + 7

    # restart with the clock gone back a minute: the key is back, the timestamp past the stored one + margin
    stored = unpack_key_file(path.read_bytes())[1]
    restarted = SigningKey(path, Clock(clock.t - 60.0))
    assert restarted.key == OTHER_KEY and restarted.timestamp == stored + RESTART_MARGIN_TICKS
    assert unpack_key_file(path.read_bytes())[1] == restarted.timestamp  # saved at once
    # a clock ahead of the stored timestamp wins
    assert SigningKey(path, Clock(clock.t + 3600.0)).timestamp == signing_timestamp(clock.t + 3600.0)

    assert restarted.setup(bytes(32), 1, signed=True, armed=False).text == "SETUP_SIGNING refused: all-zero key"
    off = restarted.setup(bytes(32), 0, signed=True, armed=False)
    assert off.changed and off.text == "Signing off" and restarted.key is None and not path.exists()
    assert restarted.setup(bytes(32), 0, signed=False, armed=False).text == \
        "SETUP_SIGNING refused: signing is off already"
    assert SigningKey(path, clock).key is None


def test_bad_key_files_leave_signing_off_and_no_storage_is_memory_only(tmp_path):
    path = tmp_path / KEY_FILE_NAME
    path.write_bytes(KEY)  # 32 bytes: no timestamp
    assert SigningKey(path).key is None
    path.write_bytes(pack_key_file(bytes(32), 99))
    assert SigningKey(path).key is None
    memory = SigningKey(None)
    assert memory.setup(KEY, 0, signed=False, armed=False).changed and memory.key == KEY
    assert memory.setup(KEY, 1 << 48, signed=True, armed=False).text == \
        f"SETUP_SIGNING refused: timestamp {1 << 48} beyond 48 bits"
    assert list(tmp_path.iterdir()) == [path]


def _parser(key: bytes | None, timestamp: int, link_id: int = 0) -> tuple[object, LinkSigning, Counter]:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    rejected: Counter[str] = Counter()
    link = LinkSigning(mav, link_id, rejected, "test")
    link.set_key(key, timestamp)
    return mav, link, rejected


def _sender(key: bytes, timestamp: int, link_id: int = 3) -> object:
    gcs = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    gcs.signing.secret_key, gcs.signing.sign_outgoing = key, True
    gcs.signing.link_id, gcs.signing.timestamp = link_id, timestamp
    return gcs


def _command(mav) -> bytes:
    return mavlink.MAVLink_command_long_message(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(mav)


def test_signed_frames_are_pymavlinks_and_verify():
    """`sign_frame` over a fast-path frame gives the bytes pymavlink's signed `pack` gives."""
    from autopilot.gcs.dispatcher import pack_frame

    ts = signing_timestamp(T0)
    pymav = _sender(KEY, ts, link_id=2)
    pymav.srcSystem, pymav.srcComponent = 1, 1
    for msg in (mavlink.MAVLink_heartbeat_message(10, 12, 81, 0, 3, 3),
                mavlink.MAVLink_statustext_message(6, b"hello", 0, 0)):
        expected = msg.pack(pymav)
        assert sign_frame(pack_frame(msg, pymav.seq, 1, 1), msg.crc_extra, KEY, 2, ts) == expected
        ts += 1
        pymav.seq += 1
    _mav, link, _rejected = _parser(KEY, ts, link_id=2)
    frame = link.sign(pack_frame(mavlink.MAVLink_heartbeat_message(10, 12, 81, 0, 3, 3), 9, 1, 1), 50)
    assert link.mav.signing.timestamp == ts + 1
    receiver = mavlink.MAVLink(None)
    receiver.signing.secret_key = KEY
    (msg,) = receiver.parse_buffer(frame)
    assert msg.get_type() == "HEARTBEAT" and msg.get_signed() and msg.get_link_id() == 2


def test_receive_refuses_unsigned_forged_and_replayed_frames_by_reason():
    ts = signing_timestamp(T0)
    mav, link, rejected = _parser(KEY, ts)
    gcs = _sender(KEY, ts + 10)
    good = _command(gcs)
    (msg,) = mav.parse_buffer(good)
    assert msg.get_type() == "COMMAND_LONG" and msg.get_signed()
    (bad,) = mav.parse_buffer(good)  # the same frame again: a replay
    assert bad.get_type() == "BAD_DATA"
    forger = _sender(OTHER_KEY, ts + 1_000_000)  # a future timestamp with the wrong key ...
    (bad,) = mav.parse_buffer(_command(forger))
    assert bad.get_type() == "BAD_DATA"
    (msg,) = mav.parse_buffer(_command(gcs))  # ... does not lock the real sender's stream out
    assert msg.get_type() == "COMMAND_LONG"
    plain = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    (bad,) = mav.parse_buffer(_command(plain))
    assert bad.get_type() == "BAD_DATA"
    (hb,) = mav.parse_buffer(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(plain))
    radio = mavlink.MAVLink_radio_status_message(1, 2, 3, 4, 5, 6, 7).pack(plain)
    assert hb.get_type() == "HEARTBEAT" and mav.parse_buffer(radio)[0].get_type() == "RADIO_STATUS"  # allowlist
    stale = _sender(KEY, ts - 7_000_000, link_id=9)  # a new stream more than 1 min behind us
    assert mav.parse_buffer(_command(stale))[0].get_type() == "BAD_DATA"
    assert rejected == Counter({REPLAY: 2, BAD_SIGNATURE: 1, UNSIGNED: 1})
    assert link.refused == [(REPLAY, 76), (BAD_SIGNATURE, 76), (UNSIGNED, 76), (REPLAY, 76)]
    link.set_key(None, 0)  # signing off: everything is accepted again, nothing is signed
    assert mav.parse_buffer(_command(plain))[0].get_type() == "COMMAND_LONG" and not link.enabled


def test_a_signed_frame_reused_for_another_link_is_signed_for_that_link():
    """`Dispatcher.broadcast` hands the first link's (signed) frame to the next: `with_sequence` drops its signature,
    the next link signs with its own id and timestamp, as pymavlink would have packed it there."""
    from autopilot.gcs.dispatcher import with_sequence

    ts = signing_timestamp(T0)
    first, second = _sender(KEY, ts, link_id=0), _sender(KEY, ts + 500, link_id=1)
    for mav in (first, second):
        mav.srcSystem, mav.srcComponent = 1, 1
    second.seq = 77
    msg = mavlink.MAVLink_statustext_message(6, b"Signing on", 0, 0)
    signed_first = msg.pack(first)
    _mav, link, _rejected = _parser(KEY, ts + 500, link_id=1)
    expected = mavlink.MAVLink_statustext_message(6, b"Signing on", 0, 0).pack(second)
    assert link.sign(with_sequence(signed_first, 77, msg.crc_extra), msg.crc_extra) == expected

"""Dispatcher: link specs from the CLI flags; frames resequenced and packed as pymavlink packs them."""

from __future__ import annotations

from autopilot.gcs.dispatcher import bridge_rates, default_link_specs


def test_default_link_specs_with_instance_offset():
    specs = default_link_specs(extra=("udpout://127.0.0.1:15000",), instance=2)
    assert [(s.name, s.url) for s in specs] == [
        ("gcs", "udpout://127.0.0.1:14552"), ("api", "udpout://127.0.0.1:14542"),
        ("bridge", "udpout://127.0.0.1:14562"), ("out0", "udpout://127.0.0.1:15002")]
    assert specs[2].stream_rates_hz == bridge_rates(125.0)
    assert specs[2].stream_rates_hz["ATTITUDE_QUATERNION"] == 125.0


def test_a_frame_resequenced_for_another_link_is_what_pymavlink_packs():
    """Dispatcher.broadcast packs once: the other links' frames differ only in sequence number and checksum."""
    from autopilot.gcs.dispatcher import mavlink, with_sequence

    first = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    other = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    other.seq = 200
    for msg_of in (lambda: mavlink.MAVLink_attitude_quaternion_message(123, 1.0, 0.0, 0.0, 0.0, 0.1, -0.2, 0.3),
                   lambda: mavlink.MAVLink_statustext_message(6, b"hello", 0, 0),
                   lambda: mavlink.MAVLink_heartbeat_message(10, 12, 81, 0, 3, 3)):
        frame = msg_of().pack(first)
        expected = msg_of().pack(other)
        assert with_sequence(frame, other.seq, msg_of().crc_extra) == expected
    v1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    v1.seq = 7
    msg = mavlink.MAVLink_heartbeat_message(10, 12, 81, 0, 3, 3)
    frame1 = msg.pack(v1, force_mavlink1=True)
    v1.seq = 8
    assert with_sequence(frame1, 8, msg.crc_extra) == mavlink.MAVLink_heartbeat_message(10, 12, 81, 0, 3, 3).pack(
        v1, force_mavlink1=True)



_INT_RANGES = {"b": (-2**7, 2**7 - 1), "B": (0, 2**8 - 1), "h": (-2**15, 2**15 - 1), "H": (0, 2**16 - 1),
               "i": (-2**31, 2**31 - 1), "I": (0, 2**32 - 1), "q": (-2**63, 2**63 - 1), "Q": (0, 2**64 - 1)}


def _wire_items(cls):
    """Per wire-order field of message class `cls`: (name, struct letter, array length, is a char array)."""
    import re

    letters = []
    for count, letter in re.findall(r"(\d*)([a-zA-Z?])", cls.unpacker.format.lstrip("<")):
        letters += [letter] if letter == "s" else [letter] * int(count or 1)
    types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    items, pos = [], 0
    for name, length in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
        char = types[name] == "char"
        items.append((name, letters[pos], length, char))
        pos += length if length and not char else 1
    assert pos == len(letters), cls.msgname
    return items


def _random_fields(cls, rng, zero: bool = False) -> dict:
    """Random in-range field values of `cls` (all zero if `zero`), arrays as lists, char arrays as bytes."""
    def one(letter):
        if zero:
            return 0.0 if letter in "fd" else 0
        if letter in "fd":
            return float(rng.normal() * 100.0)
        lo, hi = _INT_RANGES[letter]
        return int(rng.integers(lo, hi, endpoint=True, dtype="uint64" if letter == "Q" else "int64"))

    fields = {}
    for name, letter, length, char in _wire_items(cls):
        if char:
            n = max(length, 1) - int(rng.integers(0, 2))
            fields[name] = b"" if zero else bytes(rng.integers(32, 127, size=n, dtype="uint8").tolist())
        else:
            fields[name] = [one(letter) for _ in range(length)] if length else one(letter)
    return fields


def test_pack_frame_is_pymavlink_pack_for_every_message_of_the_dialect():
    """The links frame messages themselves (`pack_frame`): the bytes are pymavlink's for every message type, with
    arrays, char arrays, extension fields and the MAVLink 2 cut of trailing zeros (all-zero payloads too)."""
    import numpy as np

    from autopilot.gcs.dispatcher import mavlink, pack_frame

    rng = np.random.default_rng(3)
    mav = mavlink.MAVLink(None, srcSystem=7, srcComponent=42)
    for cls in mavlink.mavlink_map.values():
        for k in range(4):
            fields = _random_fields(cls, rng, zero=k == 0)
            mav.seq = int(rng.integers(0, 256))
            expected = cls(**fields).pack(mav)
            assert pack_frame(cls(**fields), mav.seq, 7, 42) == expected, cls.msgname


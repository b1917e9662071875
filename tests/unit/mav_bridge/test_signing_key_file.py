"""`read_signing_key`: the vehicle's mavlink-signing-key.bin (32-byte key + 8-byte LE timestamp) or 64 hex
characters; anything else is refused with the file named (docs/zenoh.md §4.1)."""

from __future__ import annotations

import time

import pytest

from mav_bridge.signing_key import signing_now
from mav_bridge.vehicle_input import SigningKey, read_signing_key

KEY = bytes(range(1, 33))


def test_the_binary_layout_gives_key_and_timestamp(tmp_path):
    path = tmp_path / "mavlink-signing-key.bin"
    path.write_bytes(KEY + (123_456_789).to_bytes(8, "little"))
    assert read_signing_key(path) == SigningKey(KEY, 123_456_789)


def test_a_hex_text_file_gives_the_key_without_timestamp(tmp_path):
    path = tmp_path / "key.txt"
    path.write_text(KEY.hex().upper() + "\n")
    assert read_signing_key(path) == SigningKey(KEY, None)


@pytest.mark.parametrize("content, why", [
    (b"", "expected 40 bytes"),
    (KEY, "expected 40 bytes"),  # the key without its timestamp
    (b"zz" * 32, "expected 40 bytes"),  # 64 characters, not hex
    (bytes(40), "all zeros"),
    ("0" * 64, "all zeros"),
])
def test_bad_files_are_refused_naming_the_file(tmp_path, content, why):
    path = tmp_path / "key"
    path.write_bytes(content.encode() if isinstance(content, str) else content)
    with pytest.raises(ValueError, match=why) as err:
        read_signing_key(path)
    assert str(path) in str(err.value)


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="signing key .*missing"):
        read_signing_key(tmp_path / "missing")


def test_the_signing_clock_counts_10_us_since_2015():
    assert abs(signing_now() / 100_000 - (time.time() - 1_420_070_400)) < 1.0

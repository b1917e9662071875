"""MAVLink 2 message signing on the GCS links, as PX4 1.17+ does it (docs/mavlink.md §8 "Message signing").

`SigningKey` is the vehicle's key and signing timestamp, kept in `mavlink-signing-key.bin` beside the parameters
(PX4's name and layout: 32-byte key, then the timestamp as uint64 little-endian), and the SETUP_SIGNING rules.
`LinkSigning` is one link's side: pymavlink's own signing state of the link's parser (`MAVLink.signing`: the
receive-side signature and replay checks are pymavlink's `MAVLink.check_signature`), the unsigned allowlist, the
counters of refused frames, and `sign` for the frames the dispatcher packs itself.

Timestamps are in 10 us units since 2015-01-01 00:00 UTC (mavlink-devguide `guide/message_signing.md`).
"""

from __future__ import annotations

import hashlib
import logging
import struct
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot.persistence import atomic_write_bytes
from mav_bridge import dialect
from mav_bridge.hil.wire import crc16
from mav_bridge.signing_key import (
    KEY_BYTES,
    TICKS_PER_S,
    check_keeping_streams,
    pack_key_file,
    signing_timestamp,
    unpack_key_file,
)

log = logging.getLogger(__name__)
mavlink = dialect.load()
# pymavlink's check_signature logs every frame it checks at INFO ("new stream", "sig mismatch", ...): a flood of
# forged frames would flood the log. `LinkSigning` counts them and logs the first of each reason instead.
logging.getLogger(mavlink.__name__).setLevel(logging.WARNING)

KEY_FILE_MODE = 0o600
MAX_TIMESTAMP = (1 << 48) - 1  # the signature block carries 48 bits of timestamp
SAVE_PERIOD_S = 10.0  # the timestamp is written to the key file this often (wall s), and at close
# On start the timestamp jumps this far past the stored one: a crash up to SAVE_PERIOD_S after the last save cannot
# make the vehicle reuse a timestamp, even with a clock that went back. Under the 1 min a receiver allows a new
# stream to lag its own timestamp (pymavlink `check_signature`), so a GCS with a correct clock still accepts us.
RESTART_MARGIN_TICKS = int(2 * SAVE_PERIOD_S * TICKS_PER_S)
IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
# Accepted unsigned (or wrongly signed) while signing is on: PX4's allowlist (message_signing.md "Unsigned Message
# Allowlist"); the spec names RADIO_STATUS as an example.
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS,
                              mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, mavlink.MAVLINK_MSG_ID_COLLISION})

# why a frame is refused while signing is on (the keys of `Link.rejected`)
UNSIGNED = "unsigned"
BAD_SIGNATURE = "bad signature"
REPLAY = "replay"  # a timestamp at or below the stream's last one, or a new stream more than 1 min behind ours


def sign_frame(frame: bytes, crc_extra: int, key: bytes, link_id: int, timestamp: int) -> bytes:
    """The unsigned MAVLink 2 `frame` signed: incompat flag SIGNED set and the CRC redone over the new header, then
    link id, 48-bit timestamp and signature = first 6 bytes of SHA-256(key + header + payload + CRC + link id +
    timestamp) (mavlink-devguide "Signature"); byte-identical to pymavlink's signed `pack`."""
    buf = bytearray(frame)
    buf[2] |= IFLAG_SIGNED
    buf[-2:] = crc16(bytes((crc_extra,)), crc16(memoryview(buf)[1:-2])).to_bytes(2, "little")
    buf += struct.pack("<BQ", link_id, timestamp)[:7]
    buf += hashlib.sha256(key + buf).digest()[:6]
    return bytes(buf)


def refusal_text(reason: str) -> str:
    """The STATUSTEXT of a SETUP_SIGNING refused for `reason`."""
    return f"SETUP_SIGNING refused: {reason}"


@dataclass(frozen=True)
class SetupOutcome:
    """What a SETUP_SIGNING did: `changed` (key provisioned, changed or removed) and the STATUSTEXT to send."""

    changed: bool
    text: str


class SigningKey:
    """The vehicle's signing key (None: signing off) and timestamp, persisted in `path` (None: memory only);
    `clock`: Unix time (s).

    Loading: a key file with a non-zero key turns signing on, its timestamp then starts at max(now, stored +
    RESTART_MARGIN_TICKS) and is saved at once; no file (or an unreadable one, as PX4) leaves signing off."""

    def __init__(self, path: Path | None, clock: Callable[[], float] = time.time) -> None:
        self.path = path
        self._clock = clock
        self.key: bytes | None = None
        self.timestamp = 0
        self._saved_s = clock()
        if path is None:
            log.info("signing: no vehicle storage (no parameters file): a key provisioned is kept in memory only")
        else:
            self._load(path)

    def now(self) -> int:
        """The signing timestamp of the clock now."""
        return signing_timestamp(self._clock())

    def _load(self, path: Path) -> None:
        try:
            key, stored = unpack_key_file(path.read_bytes())
        except FileNotFoundError:
            log.info("signing off: no key file %s", path)
            return
        except (OSError, ValueError) as e:
            log.error("signing key file %s unreadable (%s): signing off", path, e)
            return
        if not any(key):
            log.warning("signing key file %s holds an all-zero key: signing off", path)
            return
        self.key = key
        self.timestamp = min(max(self.now(), stored + RESTART_MARGIN_TICKS), MAX_TIMESTAMP)
        self.save()
        log.info("signing on: key from %s, timestamp %d (stored %d)", path, self.timestamp, stored)

    def setup(self, key: bytes, initial_timestamp: int, signed: bool, armed: bool) -> SetupOutcome:
        """Apply a SETUP_SIGNING addressed to us (PX4 message_signing.md): refused while `armed`; without a key a
        non-zero key turns signing on; with one, only a `signed` (with the current key) message changes the key, or
        with an all-zero key and timestamp turns signing off (key file removed). The new timestamp is the largest of
        `initial_timestamp`, the clock and the current one."""
        blank = not any(key)
        reason = ""
        if armed:
            reason = "armed"
        elif self.key is not None and not signed:
            reason = UNSIGNED
        elif len(key) != KEY_BYTES:
            reason = f"key of {len(key)} bytes"
        elif initial_timestamp > MAX_TIMESTAMP:
            reason = f"timestamp {initial_timestamp} beyond 48 bits"
        elif blank and initial_timestamp != 0:
            reason = "all-zero key"
        elif blank and self.key is None:
            reason = "signing is off already"
        if reason:
            return SetupOutcome(False, refusal_text(reason))
        if blank:
            self.key, self.timestamp = None, 0
            if self.path is not None:
                self.path.unlink(missing_ok=True)
            log.info("signing off: key removed%s", f" ({self.path})" if self.path is not None else "")
            return SetupOutcome(True, "Signing off")
        text = "Signing key changed" if self.key is not None else "Signing on"
        self.key = bytes(key)
        self.timestamp = max(initial_timestamp, self.now(), self.timestamp)
        self.save()
        log.info("%s: timestamp %d, key %s", text, self.timestamp,
                 self.path if self.path is not None else "in memory only (no vehicle storage)")
        return SetupOutcome(True, text)

    def advance(self, timestamp: int) -> None:
        """Take the links' newest timestamp `timestamp`; save every SAVE_PERIOD_S (wall, or when the clock went
        back)."""
        self.timestamp = max(self.timestamp, timestamp)
        now = self._clock()
        if not 0.0 <= now - self._saved_s < SAVE_PERIOD_S:
            self.save()

    def save(self) -> None:
        """Write key and timestamp to the key file (atomic, mode 0600); a failure is logged and kept in memory."""
        self._saved_s = self._clock()
        if self.key is None or self.path is None:
            return
        try:
            atomic_write_bytes(self.path, pack_key_file(self.key, self.timestamp), KEY_FILE_MODE)
        except OSError as e:
            log.error("signing key file %s not written (%s): the timestamp is kept in memory", self.path, e)


class LinkSigning:
    """One link's signing: the signing state of its pymavlink parser `mav` (key, link id, timestamp, streams).

    Frames pymavlink refuses (unsigned, bad signature, replay; not on UNSIGNED_ALLOWED) are counted in `rejected`
    by reason and queued in `refused` as (reason, message id) until the dispatcher takes them. pymavlink records a
    stream's timestamp before it compares the signature: here a frame that fails leaves the stream's timestamp as
    it was, so a forged frame with a future timestamp cannot lock the real sender out."""

    def __init__(self, mav: Any, link_id: int, rejected: Counter[str], name: str) -> None:
        self.mav, self.link_id, self.rejected, self.name = mav, link_id, rejected, name
        self.refused: list[tuple[str, int]] = []
        self._failure: str | None = None  # why the last signature check failed, for `_accept_unsigned`
        self._pymavlink_check = mav.check_signature
        mav.check_signature = self._check_signature

    @property
    def enabled(self) -> bool:
        return self.mav.signing.secret_key is not None

    def set_key(self, key: bytes | None, timestamp: int) -> None:
        """Sign with `key` from `timestamp` on and accept only frames signed with it (None: signing off)."""
        s = self.mav.signing
        s.stream_timestamps.clear()  # streams of another key are not ours to continue
        s.secret_key, s.sign_outgoing = key, key is not None
        s.allow_unsigned_callback = self._accept_unsigned if key is not None else None
        s.link_id, s.timestamp = self.link_id, timestamp if key is not None else 0

    def advance(self, timestamp: int) -> int:
        """Bring the link's timestamp up to `timestamp` (the clock) if behind; returns the link's timestamp."""
        s = self.mav.signing
        s.timestamp = max(s.timestamp, timestamp)
        return s.timestamp

    def sign(self, frame: bytes, crc_extra: int) -> bytes:
        """`frame` (unsigned MAVLink 2) signed with the link's key, id and next timestamp (`sign_frame`)."""
        s = self.mav.signing
        signed = sign_frame(frame, crc_extra, s.secret_key, self.link_id, s.timestamp)
        s.timestamp += 1  # as pymavlink's MAVLink_message.sign_packet
        return signed

    def _check_signature(self, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        ok, replay = check_keeping_streams(self._pymavlink_check, self.mav.signing.stream_timestamps, msgbuf,
                                           src_system, src_component)
        if not ok:
            self._failure = REPLAY if replay else BAD_SIGNATURE
        return ok

    def _accept_unsigned(self, _mav: Any, msgid: int) -> bool:
        """pymavlink's `allow_unsigned_callback`: called for unsigned frames and for failed signature checks."""
        reason, self._failure = self._failure or UNSIGNED, None
        if msgid in UNSIGNED_ALLOWED:
            return True
        if not self.rejected[reason]:
            log.warning("link %s: dropped a frame (message id %d): %s (further ones are counted)", self.name, msgid,
                        reason)
        self.rejected[reason] += 1
        self.refused.append((reason, msgid))
        return False

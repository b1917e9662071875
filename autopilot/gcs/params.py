"""Parameter protocol: PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET → PARAM_VALUE (docs/mavlink.md §4).

Integers are encoded bytewise (PX4 claim). PARAM_SET is decoded by the *stored* type; a REAL32-typed
set of an integer parameter (a C-cast client) is taken as the plain number. An accepted set is echoed
on every link (other GCSes keep their caches); a refused one answers the stored value with a
STATUSTEXT naming the parameter. Unknown names get PARAM_ERROR. MAVFTP requests are NAKed
(FileNotFound), which makes MAVProxy fall back to PARAM_REQUEST_LIST at once.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable

from autopilot.gcs.dispatcher import addressed_to_us
from autopilot.params.store import ParamStore, ParamType, decode_wire, encode_wire
from mav_bridge import dialect

log = logging.getLogger(__name__)

mavlink = dialect.load()
LIST_BURST = 20  # PARAM_VALUEs per link and step while answering PARAM_REQUEST_LIST
FTP_NAK, FTP_ERR_FILE_NOT_FOUND = 129, 10  # MAVFTP opcode and error code (payload protocol: no dialect enum)


def _name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


class ParamService:
    """Serves a `ParamStore` over MAVLink."""

    def __init__(self, sysid: int, store: ParamStore, send: Callable[[str, object], None],
                 broadcast: Callable[[object], None], statustext: Callable[[int, str], None],
                 on_change: Callable[[str, float], None] | None = None) -> None:
        self.sysid = sysid
        self.store = store
        self._send, self._broadcast, self._statustext = send, broadcast, statustext
        self._on_change = on_change
        self._queues: dict[str, deque[int]] = {}

    def _for_us(self, msg) -> bool:
        return addressed_to_us(msg, self.sysid)

    def value_message(self, name: str):
        spec = self.store.spec(name)
        return mavlink.MAVLink_param_value_message(
            name.encode(), encode_wire(self.store.get(name), spec.type), int(spec.type), len(self.store),
            self.store.index_of(name))

    def handle_request_list(self, msg, link: str) -> None:
        if self._for_us(msg):
            self._queues[link] = deque(range(len(self.store)))

    def handle_request_read(self, msg, link: str) -> None:
        if not self._for_us(msg):
            return
        name = self.store.name_at(msg.param_index) if msg.param_index >= 0 else _name(msg.param_id)
        if name is None or name not in self.store:
            self._error(msg, link, _name(msg.param_id), msg.param_index)
            return
        self._send(link, self.value_message(name))

    def handle_set(self, msg, link: str) -> None:
        if not self._for_us(msg):
            return
        name = _name(msg.param_id)
        if name not in self.store:
            self._error(msg, link, name, -1)
            return
        stored_type = self.store.spec(name).type
        if stored_type != ParamType.REAL32 and msg.param_type == ParamType.REAL32:
            value = float(msg.param_value)  # C-cast client
        else:
            value = decode_wire(msg.param_value, stored_type)
        result = self.store.set(name, value)
        if result.ok:
            log.info("parameter %s = %g", name, result.value)
            self._broadcast(self.value_message(name))
            if self._on_change is not None:
                self._on_change(name, result.value)
        else:
            self._send(link, self.value_message(name))
            text = f"param {result.reason}" if name in result.reason else f"param {name}: {result.reason}"
            self._statustext(mavlink.MAV_SEVERITY_WARNING, text)

    def handle_ftp(self, msg, link: str) -> None:
        """NAK every MAVFTP request with FileNotFound (we implement no FTP)."""
        if msg.target_system not in (self.sysid, 0):
            return
        p = bytes(msg.payload)
        seq = int.from_bytes(p[0:2], "little")
        session, opcode = p[2], p[3]
        reply = bytearray(251)
        reply[0:2] = ((seq + 1) & 0xFFFF).to_bytes(2, "little")
        reply[2], reply[3], reply[4], reply[5] = session, FTP_NAK, 1, opcode
        reply[12] = FTP_ERR_FILE_NOT_FOUND
        self._send(link, mavlink.MAVLink_file_transfer_protocol_message(
            0, msg.get_srcSystem(), msg.get_srcComponent(), list(reply)))

    def step(self) -> None:
        """Drain the PARAM_REQUEST_LIST answers a burst at a time."""
        for link, queue in list(self._queues.items()):
            for _ in range(min(LIST_BURST, len(queue))):
                self._send(link, self.value_message(self.store.name_at(queue.popleft())))
            if not queue:
                del self._queues[link]

    def _error(self, msg, link: str, name: str, index: int) -> None:
        log.info("parameter %r (index %d) does not exist", name, index)
        self._send(link, mavlink.MAVLink_param_error_message(
            msg.get_srcSystem(), msg.get_srcComponent(), name.encode()[:16], index,
            mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST))

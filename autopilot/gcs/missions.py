"""Mission protocol (INT only, docs/mavlink.md §3): upload, download, clear, set current, progress.

Upload: MISSION_COUNT → MISSION_REQUEST_INT(i) ↔ MISSION_ITEM_INT(i) … → MISSION_ACK. An item out of
sequence (a hole, or a duplicate) is ignored and the expected one requested again; a silent GCS gets
the request again every 0.5 s (wall clock: the GCS's protocol timers run on its wall clock), and after
`MAX_RETRIES` the transfer is cancelled. The stored mission changes only when every item arrived and
validated. Download is stateless: each MISSION_REQUEST_INT is answered from the store. While a mission
runs, MISSION_ITEM_REACHED and MISSION_CURRENT follow the snapshot's progress fields.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot.gcs.dispatcher import addressed_to_us
from autopilot.mission.store import MAX_ITEMS, MissionItem, MissionResult, MissionStore, validate_item
from autopilot.vehicle_api import Result, VehicleCommander, VehicleSnapshot
from mav_bridge import dialect
from mav_bridge.frames import xy_scale

log = logging.getLogger(__name__)

RETRY_S = 0.5
MAX_RETRIES = 5
mavlink = dialect.load()
MISSION_TYPES = (mavlink.MAV_MISSION_TYPE_MISSION, mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY)
MISSION_TYPE_ALL = mavlink.MAV_MISSION_TYPE_ALL


@dataclass
class _Upload:
    link: str
    peer: tuple[int, int]
    mission_type: int
    count: int
    last_request_wall_s: float
    items: list[MissionItem] = field(default_factory=list)
    retries: int = 0


class MissionService:
    """Serves a `MissionStore` over the INT mission protocol."""

    def __init__(self, sysid: int, store: MissionStore, commander: VehicleCommander,
                 send: Callable[[str, object], None], broadcast: Callable[[object], None],
                 statustext: Callable[[int, str], None]) -> None:
        self.sysid = sysid
        self.store = store
        self.commander = commander
        self._send, self._broadcast, self._statustext = send, broadcast, statustext
        self._upload: _Upload | None = None
        self._last_reached = -1
        self._last_current: int | None = None

    def _for_us(self, msg) -> bool:
        return addressed_to_us(msg, self.sysid)

    def _ack(self, link: str, peer: tuple[int, int], result: MissionResult, mission_type: int) -> None:
        self._send(link, mavlink.MAVLink_mission_ack_message(*peer, int(result), mission_type))

    @staticmethod
    def _peer(msg) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    # -- upload --------------------------------------------------------------------------------------
    def handle_count(self, msg, link: str, wall_s: float) -> None:
        if not self._for_us(msg):
            return
        peer, mtype = self._peer(msg), msg.mission_type
        if mtype not in MISSION_TYPES:
            self._ack(link, peer, MissionResult.UNSUPPORTED, mtype)
            return
        if self._upload is not None and self._upload.peer != peer:
            self._ack(link, peer, MissionResult.DENIED, mtype)  # busy with another GCS
            return
        if msg.count > MAX_ITEMS:
            self._ack(link, peer, MissionResult.NO_SPACE, mtype)
            return
        if msg.count == 0:
            self._upload = None
            self.store.clear(mtype)
            self._ack(link, peer, MissionResult.ACCEPTED, mtype)
            return
        self._upload = _Upload(link, peer, mtype, msg.count, wall_s)
        self._request(self._upload)

    def _request(self, up: _Upload) -> None:
        request = mavlink.MAVLink_mission_request_int_message(*up.peer, len(up.items), up.mission_type)
        self._send(up.link, request)

    def handle_item(self, msg, link: str, wall_s: float) -> None:
        """MISSION_ITEM_INT (or a float MISSION_ITEM, converted) during an upload."""
        up = self._upload
        if up is None or not self._for_us(msg) or self._peer(msg) != up.peer:
            return
        expected = len(up.items)
        if msg.seq != expected:
            log.warning("mission upload: got item %d, expected %d: requesting %d again", msg.seq, expected, expected)
            self._request(up)
            return
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM" and not (math.isfinite(x) and math.isfinite(y)):
            result = MissionResult.INVALID_PARAM5_X if not math.isfinite(x) else MissionResult.INVALID_PARAM6_Y
            reason = f"item {msg.seq}: x {x}, y {y} must be finite"
        else:
            if msg.get_type() == "MISSION_ITEM":
                x, y = round(msg.x * xy_scale(msg.frame)), round(msg.y * xy_scale(msg.frame))
            item = MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue, msg.param1, msg.param2,
                               msg.param3, msg.param4, int(x), int(y), msg.z, up.mission_type)
            result, reason = validate_item(item)
        if result != MissionResult.ACCEPTED:
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"mission upload refused: {reason}")
            self._ack(link, up.peer, result, up.mission_type)
            self._upload = None
            return
        up.items.append(item)
        up.retries, up.last_request_wall_s = 0, wall_s
        if len(up.items) == up.count:
            self.store.replace(up.items, up.mission_type)
            self._upload = None
            log.info("mission type %d: %d items stored", up.mission_type, up.count)
            self._ack(link, up.peer, MissionResult.ACCEPTED, up.mission_type)
        else:
            self._request(up)

    # -- download, clear, set current ------------------------------------------------------------------
    def handle_request_list(self, msg, link: str) -> None:
        if self._for_us(msg):
            count = self.store.count(msg.mission_type) if msg.mission_type in MISSION_TYPES else 0
            self._send(link, mavlink.MAVLink_mission_count_message(*self._peer(msg), count, msg.mission_type))

    def handle_request_item(self, msg, link: str, snap: VehicleSnapshot) -> None:
        """MISSION_REQUEST_INT (answered with MISSION_ITEM_INT) or MISSION_REQUEST (MISSION_ITEM)."""
        if not self._for_us(msg):
            return
        items = self.store.items(msg.mission_type) if msg.mission_type in MISSION_TYPES else []
        if not 0 <= msg.seq < len(items):
            self._ack(link, self._peer(msg), MissionResult.INVALID_SEQUENCE, msg.mission_type)
            return
        it = items[msg.seq]
        current = int(msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION and it.seq == snap.mission_current_seq)
        if msg.get_type() == "MISSION_REQUEST_INT":
            out = mavlink.MAVLink_mission_item_int_message(*self._peer(msg), it.seq, it.frame, it.command, current,
                                                           it.autocontinue, it.param1, it.param2, it.param3,
                                                           it.param4, it.x, it.y, it.z, it.mission_type)
        else:
            s = xy_scale(it.frame)
            out = mavlink.MAVLink_mission_item_message(*self._peer(msg), it.seq, it.frame, it.command, current,
                                                       it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                       it.x / s, it.y / s, it.z, it.mission_type)
        self._send(link, out)

    def handle_clear_all(self, msg, link: str) -> None:
        if not self._for_us(msg):
            return
        types = MISSION_TYPES if msg.mission_type == MISSION_TYPE_ALL else (msg.mission_type,)
        if not set(types) <= set(MISSION_TYPES):
            self._ack(link, self._peer(msg), MissionResult.UNSUPPORTED, msg.mission_type)
            return
        for t in types:
            self.store.clear(t)
        self._ack(link, self._peer(msg), MissionResult.ACCEPTED, msg.mission_type)

    def handle_set_current(self, msg, link: str, snap: VehicleSnapshot) -> None:
        if not self._for_us(msg):
            return
        n = self.store.count()
        if not 0 <= msg.seq < n:
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"MISSION_SET_CURRENT: seq {msg.seq} beyond the {n} items")
        else:
            outcome = self.commander.set_mission_current(msg.seq)
            if outcome.result != Result.ACCEPTED:
                self._statustext(mavlink.MAV_SEVERITY_WARNING, f"MISSION_SET_CURRENT: {outcome.reason}")
            else:
                self._send(link, mavlink.MAVLink_mission_current_message(msg.seq, n, int(snap.mission_state), 0))
                return
        self._send(link, self.current_message(snap))

    def current_message(self, snap: VehicleSnapshot):
        return mavlink.MAVLink_mission_current_message(snap.mission_current_seq, self.store.count(),
                                                              int(snap.mission_state), 0)

    # -- per step ------------------------------------------------------------------------------------
    def step(self, snap: VehicleSnapshot, wall_s: float) -> None:
        up = self._upload
        if up is not None and wall_s - up.last_request_wall_s >= RETRY_S:
            if up.retries >= MAX_RETRIES:
                log.warning("mission upload from %s: item %d never came, cancelled", up.peer, len(up.items))
                self._statustext(mavlink.MAV_SEVERITY_WARNING,
                                 f"mission upload cancelled: item {len(up.items)} not received")
                self._ack(up.link, up.peer, MissionResult.OPERATION_CANCELLED, up.mission_type)
                self._upload = None
            else:
                up.retries += 1
                up.last_request_wall_s = wall_s
                self._request(up)
        if snap.mission_reached_seq != self._last_reached:
            self._last_reached = snap.mission_reached_seq
            if snap.mission_reached_seq >= 0:
                self._broadcast(mavlink.MAVLink_mission_item_reached_message(snap.mission_reached_seq))
        if snap.mission_current_seq != self._last_current:
            self._last_current = snap.mission_current_seq
            self._broadcast(self.current_message(snap))

"""The MAVLink -> Zenoh bridge process (docs/interfaces.md §5): one session, a publisher per stream, latched status,
a liveliness token per vehicle while its heartbeat is fresh, a queryable answering the latest value of every key.

Works for any MAVLink 2 vehicle: every message goes to `mavlink/<MSGNAME>`; the named streams appear when the
vehicle sends what they are made of. Vehicles on one link are kept apart by sysid. Holds the side effects only:
payloads come from `codec` and `streams`, the admitted frames from `vehicle_input` (whose status the bridge
publishes on `[<ns>/]avvms/bridge/<zid>/input`, docs/zenoh.md §4.1).
"""

from __future__ import annotations

import logging
import select
import threading
import time
from collections import Counter
from collections.abc import Mapping
from typing import Any, Protocol

import zenoh
from zenoh import ext

from mav_bridge.codec import encode_json, message_source, message_to_dict
from mav_bridge.keys import KeySpace
from mav_bridge.streams import VehicleStreams, is_vehicle_heartbeat
from mav_bridge.vehicle_input import VehicleInput

log = logging.getLogger(__name__)

HIGH_RATE_STREAMS = frozenset({"pose", "joints", "ee", "drives"})
LATCHED_STREAMS = {"status": 1, "statustext": 10, "input": 1}  # stream -> cache depth for late joiners
TICK_PERIOD_S = 0.1
STATUS_HEARTBEAT_S = 0.5  # sporadic miss-detection heartbeat of latched streams (rmw_zenoh's TRANSIENT_LOCAL choice)
BRIDGE = "bridge"  # [<ns>/]avvms/bridge/<zid>/input: the input status of the bridge with that Zenoh session id
LOG_EVERY = 100  # log the 1st, 101st, ... bad frame, not every one


class Egress(Protocol):
    """An extra output (the ROS 2 egress) fed with the derived streams and the raw messages."""

    def on_stream(self, sysid: int, stream: str, payload: dict[str, Any]) -> None: ...

    def on_message(self, sysid: int, msg: Any) -> None: ...

    def close(self) -> None: ...


class ZenohBridge:
    """Publishes what `handle` is given; `tick` runs the timers (periodic status, stale heartbeats)."""

    def __init__(self, session: zenoh.Session, keys: KeySpace, enums: Mapping[str, Any], *,
                 heartbeat_timeout_s: float = 3.0, status_period_s: float = 0.5, egress: Egress | None = None) -> None:
        self.session = session
        self.keys = keys
        self.enums = enums
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.status_period_s = status_period_s
        self.egress = egress
        self.vehicles: dict[int, VehicleStreams] = {}
        self.publishers: dict[str, Any] = {}
        self.seq: Counter[str] = Counter()
        self.latest: dict[str, bytes] = {}
        self.latest_raw: dict[str, tuple[Any, int]] = {}  # mavlink/* nobody subscribed to: (message, seq)
        self.tokens: dict[int, zenoh.LivelinessToken] = {}
        self.counts: Counter[str] = Counter()
        self.input_key = f"{keys.base}/{BRIDGE}/{session.zid()}/input"
        self._input_sent: tuple[dict[str, Any] | None, float] = (None, -float("inf"))  # last input status, when
        self._lock = threading.Lock()
        self._queryable = session.declare_queryable(keys.everything(), self._on_query)

    # --- input ----------------------------------------------------------------------------------------
    def handle(self, msg: Any, now: float) -> None:
        """Publish one admitted message (`VehicleInput.read`) and whatever streams it updates; never raises."""
        name = msg.get_type()
        self.counts["received"] += 1
        try:
            sysid = message_source(msg)[0]
            if name.startswith("UNKNOWN_"):
                self.counts["unknown_id"] += 1
                if self.counts["unknown_id"] % LOG_EVERY == 1:
                    log.info("message of unknown id %s from sysid %d (published raw)", name, sysid)
            self._publish_message(self.keys.mavlink(sysid, name), msg)
            vehicle = self.vehicle(sysid)
            for stream, payload in vehicle.ingest(msg, now):
                self._publish(self.keys.stream(sysid, stream), payload, stream=stream)
                if self.egress is not None:
                    self.egress.on_stream(sysid, stream, payload)
            if self.egress is not None:
                self.egress.on_message(sysid, msg)
            if is_vehicle_heartbeat(msg) and sysid not in self.tokens:
                self.tokens[sysid] = self.session.liveliness().declare_token(self.keys.alive(sysid))
                log.info("vehicle %d alive", sysid)
        except Exception:  # a message we cannot turn into JSON must not stop the bridge
            self.counts["errors"] += 1
            log.exception("could not bridge %s", name)

    def vehicle(self, sysid: int) -> VehicleStreams:
        if sysid not in self.vehicles:
            self.vehicles[sysid] = VehicleStreams(sysid, self.enums, self.status_period_s, self.heartbeat_timeout_s)
        return self.vehicles[sysid]

    def tick(self, now: float) -> None:
        """Periodic status of every vehicle; undeclare the liveliness of vehicles whose heartbeat went stale."""
        for sysid, vehicle in list(self.vehicles.items()):
            try:
                status = vehicle.status_due(now)
                if status is not None:
                    self._publish(self.keys.stream(sysid, "status"), status, stream="status")
                if sysid in self.tokens and not vehicle.heartbeat_fresh(now):
                    self.tokens.pop(sysid).undeclare()
                    log.warning("vehicle %d: no heartbeat for %.1f s, liveliness withdrawn", sysid,
                                self.heartbeat_timeout_s)
            except Exception:
                self.counts["errors"] += 1
                log.exception("timer of vehicle %d", sysid)

    def publish_input(self, status: dict[str, Any], now: float) -> None:
        """Publish the input's status (`VehicleInput.status`) when it changed, at most once per status period."""
        last, sent_at = self._input_sent
        if status != last and now - sent_at >= self.status_period_s:
            self._input_sent = (status, now)
            self._publish(self.input_key, dict(status), stream="input")

    # --- output ---------------------------------------------------------------------------------------
    def _publisher(self, key: str, stream: str | None) -> Any:
        pub = self.publishers.get(key)
        if pub is None:
            if stream in LATCHED_STREAMS:
                pub = ext.declare_advanced_publisher(
                    self.session, key, encoding=zenoh.Encoding.APPLICATION_JSON,
                    congestion_control=zenoh.CongestionControl.BLOCK, cache=ext.CacheConfig(LATCHED_STREAMS[stream]),
                    sample_miss_detection=ext.MissDetectionConfig(heartbeat=None,
                                                                  sporadic_heartbeat=STATUS_HEARTBEAT_S),
                    publisher_detection=True)
            else:
                pub = self.session.declare_publisher(
                    key, encoding=zenoh.Encoding.APPLICATION_JSON, congestion_control=zenoh.CongestionControl.DROP,
                    priority=zenoh.Priority.DATA_HIGH if stream in HIGH_RATE_STREAMS else zenoh.Priority.DATA,
                    express=stream in HIGH_RATE_STREAMS)
            self.publishers[key] = pub
        return pub

    def _publish(self, key: str, payload: dict[str, Any], stream: str | None) -> None:
        self.seq[key] += 1
        payload["seq"] = self.seq[key]
        data = encode_json(payload)
        self._publisher(key, stream).put(data)
        with self._lock:
            self.latest[key] = data
        self.counts["published"] += 1

    def _publish_message(self, key: str, msg: Any) -> None:
        """mavlink/<MSGNAME>: encoded only when someone subscribes; else kept raw for the queryable (saves CPU)."""
        self.seq[key] += 1
        pub = self._publisher(key, None)
        if pub.matching_status.matching:
            payload = message_to_dict(msg)
            payload["seq"] = self.seq[key]
            data = encode_json(payload)
            pub.put(data)
            with self._lock:
                self.latest[key] = data
                self.latest_raw.pop(key, None)
            self.counts["published"] += 1
        else:
            with self._lock:
                self.latest_raw[key] = (msg, self.seq[key])

    def _on_query(self, query: zenoh.Query) -> None:
        with self._lock:
            items = list(self.latest.items())
            raw = list(self.latest_raw.items())
        for key, (msg, seq) in raw:
            if query.key_expr.intersects(key):
                items.append((key, encode_json(message_to_dict(msg) | {"seq": seq})))
        for key, data in items:
            if query.key_expr.intersects(key):
                query.reply(key, data, encoding=zenoh.Encoding.APPLICATION_JSON)

    def close(self) -> None:
        for token in self.tokens.values():
            token.undeclare()
        self.tokens.clear()
        self._queryable.undeclare()
        for pub in self.publishers.values():
            pub.undeclare()
        self.publishers.clear()
        if self.egress is not None:
            self.egress.close()


def run(vehicle_input: VehicleInput, bridge: ZenohBridge, stop: threading.Event) -> None:
    """Read the vehicle's link until `stop` is set, feeding the bridge and the timers (the input's binding, the
    vehicles' status and the input status)."""
    next_tick = 0.0
    while not stop.is_set():
        # a stream link may hold parsed-ahead bytes select cannot see; a read takes a bounded number of datagrams,
        # so a flood cannot starve the timers
        ready, _, _ = select.select([vehicle_input], [], [], 0.0 if vehicle_input.pending() else TICK_PERIOD_S)
        if ready or vehicle_input.pending():
            now = time.monotonic()
            for msg in vehicle_input.read(now):
                bridge.handle(msg, now)
        now = time.monotonic()
        if now >= next_tick:
            vehicle_input.expire(now)
            bridge.tick(now)
            bridge.publish_input(vehicle_input.status(), now)
            next_tick = now + TICK_PERIOD_S

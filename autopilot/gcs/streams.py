"""Telemetry streams: the msgid → builder table and per-link stream schedules in vehicle time.

`StreamService` keeps, per link, the interval of each streamed message (defaults after docs/mavlink.md §5, overridable
per link, changed by SET_MESSAGE_INTERVAL on that link) and answers REQUEST_MESSAGE for any message it can build (the
builders are in `telemetry`).
"""

from __future__ import annotations

import dataclasses
import heapq
import logging
import math
import struct
from collections.abc import Callable

from autopilot.gcs.telemetry import (
    StreamContext,
    attitude,
    attitude_quaternion,
    autopilot_version,
    available_modes,
    available_modes_monitor,
    battery_status,
    current_mode,
    domain_status,
    drive_state,
    end_effector,
    estimator_status,
    extended_sys_state,
    global_position_int,
    gps_global_origin,
    gps_raw_int,
    home_position,
    joint_state,
    local_position_ned,
    mission_current,
    odometry,
    sys_status,
    vfr_hud,
)
from autopilot.vehicle_api import VehicleSnapshot
from mav_bridge import dialect

log = logging.getLogger(__name__)

mavlink = dialect.load()
Builder = Callable[[VehicleSnapshot, StreamContext], object]
# msgid → (name, builder, default rate Hz; 0 = only on request). The order is the send order within a step:
# ESTIMATOR_STATUS before SYS_STATUS, so a client sees the filter converge before the health bits it sets.
MESSAGES: dict[int, tuple[str, Builder, float]] = {
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: ("ESTIMATOR_STATUS", estimator_status, 1.0),
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: ("SYS_STATUS", sys_status, 1.0),
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: ("GPS_RAW_INT", gps_raw_int, 1.0),
    mavlink.MAVLINK_MSG_ID_ATTITUDE: ("ATTITUDE", attitude, 10.0),
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: ("ATTITUDE_QUATERNION", attitude_quaternion, 10.0),
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: ("LOCAL_POSITION_NED", local_position_ned, 10.0),
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: ("GLOBAL_POSITION_INT", global_position_int, 10.0),
    mavlink.MAVLINK_MSG_ID_ODOMETRY: ("ODOMETRY", odometry, 10.0),
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: ("MISSION_CURRENT", mission_current, 1.0),
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: ("GPS_GLOBAL_ORIGIN", gps_global_origin, 0.0),
    mavlink.MAVLINK_MSG_ID_VFR_HUD: ("VFR_HUD", vfr_hud, 2.0),
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: ("BATTERY_STATUS", battery_status, 1.0),
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: ("AUTOPILOT_VERSION", autopilot_version, 0.0),
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: ("HOME_POSITION", home_position, 0.5),
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: ("EXTENDED_SYS_STATE", extended_sys_state, 1.0),
    mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES: ("AVAILABLE_MODES", available_modes, 0.0),
    mavlink.MAVLINK_MSG_ID_CURRENT_MODE: ("CURRENT_MODE", current_mode, 0.5),
    mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES_MONITOR: ("AVAILABLE_MODES_MONITOR", available_modes_monitor, 0.3),
    mavlink.MAVLINK_MSG_ID_AVVMS_JOINT_STATE: ("AVVMS_JOINT_STATE", joint_state, 10.0),
    mavlink.MAVLINK_MSG_ID_AVVMS_DRIVE_STATE: ("AVVMS_DRIVE_STATE", drive_state, 10.0),
    mavlink.MAVLINK_MSG_ID_AVVMS_END_EFFECTOR: ("AVVMS_END_EFFECTOR", end_effector, 10.0),
    mavlink.MAVLINK_MSG_ID_AVVMS_DOMAIN_STATUS: ("AVVMS_DOMAIN_STATUS", domain_status, 2.0),
}
_ID_BY_NAME = {name: mid for mid, (name, _b, _r) in MESSAGES.items()}
MAX_RATE_HZ = 1000.0  # the server steps once per control period, so the control rate caps any stream
TIME_TOLERANCE_S = 1e-6  # vehicle times are whole microseconds: a stream at the control rate is due every step
# sent at once (then on their schedule again) when the filter converges or diverges or a health bit changes, so a
# client learns it from them before the position streams that start or stop in the same step (docs/mavlink.md §7)
ON_HEALTH_CHANGE = (mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS, mavlink.MAVLINK_MSG_ID_SYS_STATUS)


def health_key(snap: VehicleSnapshot) -> tuple:
    """What a change of triggers ON_HEALTH_CHANGE: convergence and the health bits (not the pre-arm text)."""
    health = snap.health
    return snap.estimator.converged, health if not health.prearm_reason else dataclasses.replace(health,
                                                                                                  prearm_reason="")


class _Schedule:
    """One link's streamed messages in send order as (msgid, period s), with a heap of their "due from" times.

    A message with due time t is not due while t - period <= now < t - tol. Once every message has a due time
    and now >= max(t - period) (`lo_max`; time did not jump back), the due ones are exactly those with
    t - tol <= now: the heap's head, so a step touches only the messages it sends. Otherwise (`valid` False,
    or a jump back in time) the caller checks every message and calls `rebuild`."""

    def __init__(self, rates: dict[int, float]) -> None:
        self.entries = [(mid, 1.0 / hz) for mid, hz in rates.items()
                        if hz > 0 and mid != mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES]
        self.valid = False
        self.lo_max = math.inf
        self.heap: list[tuple[float, int]] = []  # (t - tol, index into entries)

    def rebuild(self, nxt: dict[int, float]) -> None:
        self.lo_max = max((nxt[mid] - period for mid, period in self.entries), default=-math.inf)
        self.heap = [(nxt[mid] - TIME_TOLERANCE_S, i) for i, (mid, _p) in enumerate(self.entries)]
        heapq.heapify(self.heap)
        self.valid = True

    def pop_due(self, now: float) -> list[int]:
        """Indices (send order) of the entries due at `now`, taken off the heap (`push` them back)."""
        heap, due = self.heap, []
        while heap and heap[0][0] <= now:
            due.append(heapq.heappop(heap)[1])
        due.sort()
        return due

    def push(self, index: int, t: float, period: float) -> None:
        self.lo_max = max(self.lo_max, t - period)
        heapq.heappush(self.heap, (t - TIME_TOLERANCE_S, index))


class StreamService:
    """Per-link intervals (vehicle seconds) and due times; builds what is due.

    Each link's schedule keeps its due times in a heap, so a step costs one comparison per link plus the messages
    it sends; the health key is computed once per snapshot, not per link."""

    def __init__(self, link_names: list[str], overrides: dict[str, dict[str, float] | None] | None = None) -> None:
        self._defaults: dict[str, dict[int, float]] = {}
        for name in link_names:
            rates = {mid: hz for mid, (_n, _b, hz) in MESSAGES.items()}
            for msg_name, hz in ((overrides or {}).get(name) or {}).items():
                rates[_ID_BY_NAME[msg_name]] = hz
            self._defaults[name] = rates
        self._rates = {name: dict(r) for name, r in self._defaults.items()}
        self._next: dict[str, dict[int, float]] = {name: {} for name in link_names}
        self._schedules = {name: _Schedule(r) for name, r in self._rates.items()}
        self._health: dict[str, tuple] = {}
        self._key_snap: VehicleSnapshot | None = None  # the snapshot `_key` was computed for
        self._key: tuple | None = None
        self._key_health: object | None = None  # the `SensorHealth` `_key` was computed from
        self.context = StreamContext()
        self.mission_total = 0
        self._warned: set[str] = set()

    def rate_hz(self, link: str, msgid: int) -> float:
        return self._rates[link].get(msgid, 0.0)

    def set_interval(self, link: str, msgid: int, interval_us: float) -> str:
        """SET_MESSAGE_INTERVAL on `link`: -1 stop, 0 default, > 0 µs. Empty string or why refused."""
        if msgid not in MESSAGES:
            return f"message {msgid} is not streamed"
        if interval_us == -1:
            self._rates[link][msgid] = 0.0
        elif interval_us == 0:
            self._rates[link][msgid] = self._defaults[link][msgid]
        elif interval_us > 0 and math.isfinite(interval_us):
            self._rates[link][msgid] = min(MAX_RATE_HZ, 1e6 / interval_us)
        else:
            return f"interval {interval_us} µs invalid"
        self._next[link].pop(msgid, None)
        self._schedules[link] = _Schedule(self._rates[link])
        return ""

    def build(self, msgid: int, snap: VehicleSnapshot, index: int = 0) -> list | None:
        """The message(s) for REQUEST_MESSAGE(msgid, index), None if we cannot build it."""
        entry = MESSAGES.get(msgid)
        if entry is None:
            return None
        name, builder, _hz = entry
        try:
            if msgid == mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES:
                return available_modes(snap, self.context, index)
            if msgid == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
                return [mission_current(snap, self.context, self.mission_total)]
            out = builder(snap, self.context)
        except (ValueError, OverflowError, TypeError, struct.error) as e:  # NaN/inf or out-of-range state
            if name not in self._warned:
                self._warned.add(name)
                log.warning("%s not sent: snapshot value cannot be encoded (%s)", name, e)
            return []
        return out if isinstance(out, list) else [out]

    def _health_key(self, snap: VehicleSnapshot) -> tuple:
        """`health_key(snap)`, once per snapshot; an unchanged key is the previous step's object (an identity
        test then suffices per link)."""
        if snap is not self._key_snap:
            self._key_snap = snap
            if self._key is None or snap.health is not self._key_health or snap.estimator.converged != self._key[0]:
                key = health_key(snap)  # else: the same health object and convergence, the same key
                self._key = self._key if key == self._key else key
                self._key_health = snap.health
        return self._key

    def due(self, link: str, snap: VehicleSnapshot, cache: dict[int, list]) -> list:
        """Messages due on `link` at `snap.time_s`; `cache` shares built messages between links in one step."""
        nxt = self._next[link]
        schedule = self._schedules[link]
        key = self._health_key(snap)
        last = self._health.get(link)
        if last is not key:
            if last is not None and last != key:
                for msgid in ON_HEALTH_CHANGE:
                    nxt.pop(msgid, None)
                schedule.valid = False
            self._health[link] = key
        now = snap.time_s
        due: list[int] = []
        if schedule.valid and now >= schedule.lo_max:
            heap = schedule.heap
            if not heap or heap[0][0] > now:
                return []  # nothing due on this link (most steps of a link without control-rate streams)
            for i in schedule.pop_due(now):
                msgid, period = schedule.entries[i]
                t = nxt[msgid]  # due: t - period <= now (lo_max) and t - tol <= now (the heap)
                nxt[msgid] = t = now + period if now - t > period else t + period
                schedule.push(i, t, period)
                due.append(msgid)
        else:
            for msgid, period in schedule.entries:
                t = nxt.get(msgid)
                if t is not None and t - period <= now < t - TIME_TOLERANCE_S:
                    continue  # not due yet (a jump back in time falls through and restarts the schedule)
                late = t is None or now - t > period or now < t - period
                nxt[msgid] = now + period if late else t + period
                due.append(msgid)
            schedule.rebuild(nxt)
        out: list = []
        for msgid in due:
            built = cache.get(msgid)
            if built is None:
                built = cache[msgid] = self.build(msgid, snap) or []
            out += built
        return out

"""`GcsServer`: owns the dispatcher and the GCS services; `step(snapshot)` runs them once per control step.

The loop calls `step` with the snapshot of the current control step (vehicle time). Order inside a step:
receive and dispatch everything pending (commands are ACKed within this step), advance long commands and
transfers, evaluate the failsafes (vehicle time), then send what is due: HEARTBEAT, streams, STATUSTEXT.
The server also owns the signing key's lifecycle (SETUP_SIGNING, timestamp saves; docs/mavlink.md §8).
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from autopilot.gcs.command_handlers import HANDLERS, HandlerContext
from autopilot.gcs.commands import CommandService
from autopilot.gcs.dispatcher import Dispatcher, Link, LinkSpec, addressed_to_us
from autopilot.gcs.failure import FailureService
from autopilot.gcs.heartbeat import HeartbeatService
from autopilot.gcs.manual import ManualService
from autopilot.gcs.missions import MissionService
from autopilot.gcs.offboard import OffboardService
from autopilot.gcs.params import ParamService
from autopilot.gcs.signing import SigningKey, refusal_text
from autopilot.gcs.streams import StreamService
from autopilot.gcs.tlog import TlogWriter
from autopilot.mission.store import MissionStore
from autopilot.modes.failsafe import (
    FailsafeAction,
    FailsafeEvent,
    FailsafeInputs,
    FailsafeMonitor,
    failed_parts,
    failsafe_settings,
)
from autopilot.modes.navigation import HOLD, Domain, MainMode
from autopilot.params.store import ParamStore, default_specs
from autopilot.vehicle_api import Outcome, Result, VehicleCommander, VehicleSnapshot
from mav_bridge import dialect
from mav_bridge.hil import FaultInjection
from mav_bridge.signing_key import KEY_FILE_NAME

log = logging.getLogger(__name__)

mavlink = dialect.load()
STATUSTEXT_CHUNK = 50
SEVERITY_WARNING, SEVERITY_INFO = mavlink.MAV_SEVERITY_WARNING, mavlink.MAV_SEVERITY_INFO
SEVERITY_CRITICAL = mavlink.MAV_SEVERITY_CRITICAL
REFUSAL_TEXT_PERIOD_S = 1.0  # the same SETUP_SIGNING refusal is announced at most this often (wall s); all counted


class GcsServer:
    """The autopilot's MAVLink side for ground stations (docs/interfaces.md §1, §3; docs/mavlink.md).

    `storage_dir`: the vehicle's storage (the parameters file's directory), where the signing key file is kept;
    None: a key provisioned is kept in memory only."""

    def __init__(self, commander: VehicleCommander, links: list[LinkSpec], params: ParamStore | None = None,
                 missions: MissionStore | None = None, sysid: int = 1,
                 wall_clock: Callable[[], float] = time.monotonic,
                 on_param_change: Callable[[str, float], None] | None = None,
                 tlog: TlogWriter | None = None, storage_dir: Path | None = None,
                 forward_fault: Callable[[FaultInjection], None] | None = None) -> None:
        self.sysid = sysid
        self.commander = commander
        self.params = params if params is not None else ParamStore(default_specs())
        self.missions = missions if missions is not None else MissionStore()
        self._wall = wall_clock
        self.dispatcher = Dispatcher(links, sysid, 1, tlog)
        self.signing = SigningKey(storage_dir / KEY_FILE_NAME if storage_dir is not None else None)
        if self.signing.key is not None:
            self.dispatcher.set_signing(self.signing.key, self.signing.timestamp)
        self._refusal_wall_s: dict[str, float] = {}  # wall time each refusal text was last sent
        self._refusals_unsent: Counter[str] = Counter()  # refusals not announced since (REFUSAL_TEXT_PERIOD_S)
        self.streams = StreamService([s.name for s in links], {s.name: s.stream_rates_hz for s in links})
        self.heartbeat = HeartbeatService()
        self.offboard = OffboardService(sysid, commander, lambda: self.params.get("COM_OF_LOSS_T"))
        self.manual = ManualService(sysid, commander)
        ctx = HandlerContext(commander, self.params, self.streams, self.missions, self.offboard.ready,
                             FailureService(self.params, forward_fault))
        self.commands = CommandService(sysid, HANDLERS, ctx, self._send_to, self.statustext)
        self.param_service = ParamService(sysid, self.params, self._send_to, self.dispatcher.broadcast, self.statustext,
                                          on_param_change)
        self.mission_service = MissionService(sysid, self.missions, commander, self._send_to,
                                              self.dispatcher.broadcast, self.statustext)
        self.failsafe = FailsafeMonitor()
        self.last_gcs_heartbeat_s: float | None = None
        self._snap: VehicleSnapshot | None = None
        self._wall_s = 0.0
        self._domain: Domain | None = None
        self._last_mode_key: tuple | None = None
        self._last_home = None
        self._statustext_id = 0
        # parameters read once per change (ParamStore.version), not at every step: the stream context's battery
        # thresholds at the start of a step, the failsafe settings after its PARAM_SETs (as read at each use)
        self._context_version: int | None = None
        self._failsafe_version: int | None = None
        self._failsafe_settings = failsafe_settings(self.params)
        self._register()

    # -- wiring --------------------------------------------------------------------------------------
    def _register(self) -> None:
        d = self.dispatcher
        d.on_new_peer(lambda link, _sys, _comp: self.heartbeat.request_on(link.name))
        d.register("HEARTBEAT", self._on_heartbeat)
        for kind in ("COMMAND_LONG", "COMMAND_INT"):
            d.register(kind, lambda m, link: self.commands.handle(m, link.name, self._snap, self._wall_s))
        d.register("PARAM_REQUEST_LIST", lambda m, link: self.param_service.handle_request_list(m, link.name))
        d.register("PARAM_REQUEST_READ", lambda m, link: self.param_service.handle_request_read(m, link.name))
        d.register("PARAM_SET", lambda m, link: self.param_service.handle_set(m, link.name))
        d.register("FILE_TRANSFER_PROTOCOL", lambda m, link: self.param_service.handle_ftp(m, link.name))
        ms = self.mission_service
        d.register("MISSION_COUNT", lambda m, link: ms.handle_count(m, link.name, self._wall_s))
        for kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            d.register(kind, lambda m, link: ms.handle_item(m, link.name, self._wall_s))
        d.register("MISSION_REQUEST_LIST", lambda m, link: ms.handle_request_list(m, link.name))
        for kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            d.register(kind, lambda m, link: ms.handle_request_item(m, link.name, self._snap))
        d.register("MISSION_CLEAR_ALL", lambda m, link: ms.handle_clear_all(m, link.name))
        d.register("MISSION_SET_CURRENT", lambda m, link: ms.handle_set_current(m, link.name, self._snap))
        for kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET"):
            d.register(kind, lambda m, link: self.offboard.handle(m, self._snap))
        d.register("MANUAL_CONTROL", lambda m, link: self.manual.handle(m, self._snap))
        d.register("PING", self._on_ping)
        d.register("SETUP_SIGNING", self._on_setup_signing)
        d.on_refused(self._on_refused)

    def _link(self, name: str) -> Link:
        return next(link for link in self.dispatcher.links if link.name == name)

    def _send_to(self, link_name: str, msg) -> None:
        self._link(link_name).send(msg)

    def _on_heartbeat(self, msg, _link: Link) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS:
            self.last_gcs_heartbeat_s = self._snap.time_s

    def _on_ping(self, msg, link: Link) -> None:
        if msg.target_system == 0 and msg.target_component == 0:
            link.send(mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))

    def _on_setup_signing(self, msg, link: Link) -> None:
        """SETUP_SIGNING addressed to us (`SigningKey.setup`, PX4's rules): a change applies to every link at once
        (the announcement already goes out with the new key, or unsigned after a removal)."""
        if not addressed_to_us(msg, self.sysid):
            return
        outcome = self.signing.setup(bytes(msg.secret_key), msg.initial_timestamp, msg.get_signed(),
                                     self._snap.armed)
        if not outcome.changed:
            self._refuse(outcome.text, link)
            return
        self.dispatcher.set_signing(self.signing.key, self.signing.timestamp)
        self.statustext(SEVERITY_INFO, f"{outcome.text} (from link {link.name})")

    def _on_refused(self, link: Link, reason: str, msgid: int) -> None:
        """A frame dropped for its signature: a SETUP_SIGNING among them is a refused key change."""
        if msgid == mavlink.MAVLINK_MSG_ID_SETUP_SIGNING:
            self._refuse(refusal_text(reason), link)

    def _advance_signing(self) -> bool:
        """With signing on: the links' timestamps brought up to the clock and the newest one kept (saved when due:
        `SigningKey.advance`); returns whether signing is on."""
        if self.signing.key is None:
            return False
        self.signing.advance(self.dispatcher.advance_signing(self.signing.now()))
        return True

    def _refuse(self, text: str, link: Link) -> None:
        """Announce a SETUP_SIGNING refusal (STATUSTEXT and log line), the same text once per REFUSAL_TEXT_PERIOD_S
        (a flood is counted, and the count goes with the next announcement)."""
        last = self._refusal_wall_s.get(text)
        if last is not None and 0.0 <= self._wall_s - last < REFUSAL_TEXT_PERIOD_S:
            self._refusals_unsent[text] += 1
            return
        self._refusal_wall_s[text] = self._wall_s
        more = self._refusals_unsent.pop(text, 0)
        self.statustext(SEVERITY_WARNING, f"{text} (link {link.name}{f', +{more} more' if more else ''})")

    # -- public --------------------------------------------------------------------------------------
    def statustext(self, severity: int, text: str) -> None:
        """Announce `text` on every link (MAVLink 2 chunks of 50 characters when longer)."""
        log.log(logging.WARNING if severity <= SEVERITY_WARNING else logging.INFO, "STATUSTEXT: %s", text)
        data = text.encode("utf-8", "replace")
        if len(data) <= STATUSTEXT_CHUNK:
            self.dispatcher.broadcast(mavlink.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self._statustext_id = self._statustext_id % 65535 + 1
        chunks = [data[i:i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)]
        if len(chunks[-1]) == STATUSTEXT_CHUNK:
            chunks.append(b"")  # a full last chunk needs an empty terminator
        for seq, chunk in enumerate(chunks):
            self.dispatcher.broadcast(mavlink.MAVLink_statustext_message(severity, chunk, self._statustext_id, seq))

    def step(self, snap: VehicleSnapshot) -> None:
        """One control step: receive, advance, failsafes, send; what a step sends leaves at its end, one datagram
        per link (`Dispatcher.hold`)."""
        self.dispatcher.hold()
        try:
            self._step(snap)
        finally:
            self.dispatcher.release()

    def _step(self, snap: VehicleSnapshot) -> None:
        self._snap, self._wall_s = snap, self._wall()
        domain_changed = self._domain is not None and snap.domain != self._domain
        if domain_changed:
            self.streams.context.modes_seq += 1
        self._domain = snap.domain
        self.streams.mission_total = self.missions.count()
        if self.params.version != self._context_version:
            self._context_version = self.params.version
            self.streams.context.battery_low = self.params.get("BAT_LOW_THR")
            self.streams.context.battery_critical = self.params.get("BAT_CRIT_THR")
        self.dispatcher.poll()
        self._advance_signing()
        self.commands.step(snap, self._wall_s)
        self.mission_service.step(snap, self._wall_s)
        self.param_service.step()
        if self.params.version != self._failsafe_version:
            self._failsafe_version = self.params.version
            self._failsafe_settings = failsafe_settings(self.params)
        for event in self.failsafe.update(self._failsafe_inputs(snap), self._failsafe_settings):
            self._apply_failsafe(event, snap)
        self._send_events(snap, domain_changed)
        self._send_due(snap)

    def close(self) -> None:
        """Save the signing timestamp (when signing is on), then close the links."""
        if self._advance_signing():
            self.signing.save()
        self.dispatcher.close()

    def __enter__(self) -> GcsServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- internals -----------------------------------------------------------------------------------
    def _failsafe_inputs(self, snap: VehicleSnapshot) -> FailsafeInputs:
        return FailsafeInputs(snap.time_s, snap.armed, self.last_gcs_heartbeat_s,
                              snap.nav_mode.main == MainMode.OFFBOARD, self.offboard.last_setpoint_s,
                              snap.battery.remaining, *failed_parts(snap.estimator.failures, snap.domain))

    def _apply_failsafe(self, event: FailsafeEvent, snap: VehicleSnapshot) -> None:
        """Act first, then announce (a client reading the STATUSTEXT sees the new mode already)."""
        if event.cleared or event.action == FailsafeAction.WARN or not snap.armed:
            self.statustext(SEVERITY_INFO if event.cleared else SEVERITY_CRITICAL, event.text)
            return
        outcome = self._failsafe_action(event, snap)
        self.statustext(SEVERITY_CRITICAL, event.text)
        if outcome.result not in (Result.ACCEPTED, Result.IN_PROGRESS):
            self.statustext(SEVERITY_CRITICAL, f"Failsafe action {event.action.name} refused: {outcome.reason}")

    def _failsafe_action(self, event: FailsafeEvent, snap: VehicleSnapshot) -> Outcome:
        c = self.commander
        if event.action == FailsafeAction.RTL:
            return c.rtl()
        if event.action == FailsafeAction.LAND and snap.domain == Domain.FLY:
            return c.land()
        return c.set_mode(HOLD, None)  # HOLD, or LAND outside FLY: stop where we are

    def _send_events(self, snap: VehicleSnapshot, domain_changed: bool) -> None:
        """Messages sent on change as well as periodically: CURRENT_MODE, the modes monitor, HOME_POSITION."""
        mode_key = (snap.nav_mode, snap.domain, snap.intended_nav_mode)
        if self._last_mode_key is not None and mode_key != self._last_mode_key:
            monitor = mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES_MONITOR
            for msgid in (mavlink.MAVLINK_MSG_ID_CURRENT_MODE,) + ((monitor,) if domain_changed else ()):
                for msg in self.streams.build(msgid, snap) or []:
                    self.dispatcher.broadcast(msg)
        self._last_mode_key = mode_key
        if self._last_home is not None and snap.home is not self._last_home and snap.home != self._last_home:
            for msg in self.streams.build(mavlink.MAVLINK_MSG_ID_HOME_POSITION, snap) or []:
                self.dispatcher.broadcast(msg)
        self._last_home = snap.home

    def _send_due(self, snap: VehicleSnapshot) -> None:
        """HEARTBEAT and the streams due on each link; a message object sent on several links is packed once (the
        other links redo its sequence number and checksum: `Link.send` with the first link's frame)."""
        hb, broadcast, hb_links = self.heartbeat.due(snap, self._wall_s, bool(self.failsafe.active))
        cache: dict[int, list] = {}
        frames: dict[int, bytes] = {}  # id(message) -> its frame as sent on the first link
        for link in self.dispatcher.links:
            due = self.streams.due(link.name, snap, cache)
            if hb is not None and (broadcast or link.name in hb_links):
                due.insert(0, hb)
            for msg in due:
                key = id(msg)
                frame = link.send(msg, frames.get(key))
                if frame is not None and key not in frames:
                    frames[key] = frame

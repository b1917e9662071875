"""Property tests (hypothesis) of the GCS message handlers, no sockets: arbitrary field values in, never an
exception out, always an answer (COMMAND_ACK, PARAM_VALUE / PARAM_ERROR / STATUSTEXT, MISSION_*), the parameter
store always finite and within its bounds. The inputs `python -m avvms.fuzz` found are pinned as regressions
(docs/fuzzing.md §5)."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from autopilot.gcs.command_handlers import HANDLERS
from autopilot.gcs.missions import MissionService
from autopilot.gcs.offboard import OffboardService
from autopilot.gcs.params import ParamService
from autopilot.mission.store import MissionStore
from autopilot.modes import navigation as nav
from autopilot.params.store import ParamStore, default_specs
from mav_bridge import dialect
from tests.unit.autopilot.gcs.test_command_service import GCS, FakeCommander, Harness, snapshot

mavlink = dialect.load()
SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
floats = st.floats(width=32)  # NaN, inf and every float32 a frame can carry
uint8, uint16 = st.integers(0, 255), st.integers(0, 65535)
int32 = st.integers(-2**31, 2**31 - 1)
commands = st.one_of(st.sampled_from(sorted(HANDLERS)), uint16)


def decoded(msg):
    """`msg` packed by the GCS and parsed back, as a link hands it to a handler."""
    sender = mavlink.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    (out,) = mavlink.MAVLink(None).parse_buffer(bytes(msg.pack(sender)))
    return out


# -- commands ------------------------------------------------------------------------------------------
@SETTINGS
@given(command=commands, params=st.lists(floats, min_size=7, max_size=7), confirmation=uint8,
       armed=st.booleans(), domain=st.sampled_from(list(nav.Domain)))
def test_any_command_long_gets_one_ack_and_never_raises(command, params, confirmation, armed, domain):
    h = Harness()
    msg = decoded(mavlink.MAVLink_command_long_message(1, 1, command, confirmation, *params))
    h.handle(msg, snapshot(armed=armed, domain=domain))
    acks = h.acks()
    assert len(acks) == 1 and acks[0].command == command


@SETTINGS
@given(command=commands, frame=uint8, params=st.lists(floats, min_size=4, max_size=4), x=int32, y=int32, z=floats)
def test_any_command_int_gets_one_ack_and_never_raises(command, frame, params, x, y, z):
    h = Harness()
    h.handle(decoded(mavlink.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *params, x, y, z)))
    acks = h.acks()
    assert len(acks) == 1 and acks[0].command == command


# -- parameters ----------------------------------------------------------------------------------------
NAMES = [s.name for s in default_specs()]
param_names = st.one_of(st.sampled_from(NAMES), st.binary(max_size=16))


class ParamHarness:
    def __init__(self) -> None:
        self.store = ParamStore(default_specs())
        self.sent: list = []
        self.texts: list = []
        self.service = ParamService(1, self.store, lambda _link, m: self.sent.append(m), self.sent.append,
                                    lambda _sev, text: self.texts.append(text))

    def bounded(self) -> bool:
        return all(math.isfinite(self.store.get(s.name)) and s.minimum <= self.store.get(s.name) <= s.maximum
                   for s in default_specs())


@SETTINGS
@given(name=param_names, value=floats, ptype=uint8)
def test_any_param_set_is_answered_and_keeps_the_store_bounded(name, value, ptype):
    h = ParamHarness()
    raw = name.encode() if isinstance(name, str) else name
    h.service.handle_set(decoded(mavlink.MAVLink_param_set_message(1, 1, raw, value, ptype)), "gcs")
    assert h.sent or h.texts
    assert h.bounded()


@SETTINGS
@given(name=param_names, index=st.integers(-2**15, 2**15 - 1))
def test_any_param_read_is_answered(name, index):
    h = ParamHarness()
    raw = name.encode() if isinstance(name, str) else name
    h.service.handle_request_read(decoded(mavlink.MAVLink_param_request_read_message(1, 1, raw, index)), "gcs")
    assert len(h.sent) == 1 and h.sent[0].get_type() in ("PARAM_VALUE", "PARAM_ERROR")


# -- missions ------------------------------------------------------------------------------------------
def _item(seq, frame, command, x, y, z, params, mission_type, integer: bool):
    if integer:
        return mavlink.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, *params, x, y, z,
                                                        mission_type)
    return mavlink.MAVLink_mission_item_message(1, 1, seq, frame, command, 0, 1, *params, x, y, z, mission_type)


steps = st.one_of(
    st.tuples(st.just("count"), uint16, uint8),
    st.tuples(st.just("item"), uint16, uint8, uint16, st.one_of(int32, floats), st.one_of(int32, floats), floats,
              st.lists(floats, min_size=4, max_size=4), uint8, st.booleans()),
    st.tuples(st.just("request"), uint16, uint8),
    st.tuples(st.just("list"), uint8),
    st.tuples(st.just("clear"), uint8),
    st.tuples(st.just("current"), uint16),
    st.tuples(st.just("step"), st.floats(0, 100)),
)


class MissionHarness:
    def __init__(self) -> None:
        self.store = MissionStore()
        self.sent: list = []
        self.texts: list = []
        self.service = MissionService(1, self.store, FakeCommander(), lambda _link, m: self.sent.append(m),
                                      self.sent.append, lambda _sev, text: self.texts.append(text))

    def run(self, step, wall_s: float) -> None:
        s, snap = self.service, snapshot(armed=False)
        kind, *a = step
        if kind == "count":
            s.handle_count(decoded(mavlink.MAVLink_mission_count_message(1, 1, a[0], a[1])), "gcs", wall_s)
        elif kind == "item":
            seq, frame, command, x, y, z, params, mtype, integer = a
            if integer:
                x, y = (v if isinstance(v, int) else 0 for v in (x, y))
            else:
                x, y = (float(v) for v in (x, y))
            s.handle_item(decoded(_item(seq, frame, command, x, y, z, params, mtype, integer)), "gcs", wall_s)
        elif kind == "request":
            s.handle_request_item(decoded(mavlink.MAVLink_mission_request_int_message(1, 1, a[0], a[1])), "gcs",
                                  snap)
        elif kind == "list":
            s.handle_request_list(decoded(mavlink.MAVLink_mission_request_list_message(1, 1, a[0])), "gcs")
        elif kind == "clear":
            s.handle_clear_all(decoded(mavlink.MAVLink_mission_clear_all_message(1, 1, a[0])), "gcs")
        elif kind == "current":
            s.handle_set_current(decoded(mavlink.MAVLink_mission_set_current_message(1, 1, a[0])), "gcs", snap)
        else:
            s.step(snap, wall_s + a[0])


@SETTINGS
@given(st.lists(steps, max_size=12))
@example([("count", 1, 0), ("item", 0, 0, 16, math.nan, 0.0, 0.0, [0.0] * 4, 0, False)])  # fuzz: float NaN x
@example([("count", 1, 0), ("item", 0, 0, 16, math.inf, 0.0, 0.0, [0.0] * 4, 0, False)])
def test_any_mission_exchange_never_raises(exchange):
    h = MissionHarness()
    for i, step in enumerate(exchange):
        h.run(step, float(i))
    assert h.store.count() <= 65535


# -- offboard ------------------------------------------------------------------------------------------
@SETTINGS
@given(mask=uint8, q=st.lists(floats, min_size=4, max_size=4), rates=st.lists(floats, min_size=3, max_size=3),
       thrust=floats)
@example(mask=32, q=[1.0, 0.0, 0.0, 0.0], rates=[0.0] * 3, thrust=0.0)  # fuzz: the thrust_body bit, no such field
def test_any_attitude_target_never_raises(mask, q, rates, thrust):
    service = OffboardService(1, FakeCommander(), lambda: 1.0)
    msg = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust)
    service.handle(decoded(msg), snapshot(nav_mode=nav.OFFBOARD))


@SETTINGS
@given(frame=uint8, mask=uint16, values=st.lists(floats, min_size=11, max_size=11), lat=int32, lon=int32)
def test_any_position_target_never_raises(frame, mask, values, lat, lon):
    service = OffboardService(1, FakeCommander(), lambda: 1.0)
    snap = snapshot()
    local = mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, *values)
    service.handle(decoded(local), snap)
    glob = mavlink.MAVLink_set_position_target_global_int_message(0, 1, 1, frame, mask, lat, lon, *values[2:])
    service.handle(decoded(glob), snap)

"""CommandService and the command handlers without sockets: decoded COMMAND_LONG / COMMAND_INT messages in, a fake
commander behind, the ACKs and STATUSTEXTs it sends recorded."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from autopilot.gcs.command_handlers import HANDLERS, HandlerContext
from autopilot.gcs.commands import INT32_MAX, PENDING_TIMEOUT_S, PROGRESS_RESEND_S, CommandService
from autopilot.gcs.streams import StreamService
from autopilot.mission.store import MissionStore
from autopilot.modes import navigation as nav
from autopilot.params.store import ParamStore, default_specs
from autopilot.vehicle_api import (
    DomainTransition,
    GeoPoint,
    Home,
    LandedState,
    Outcome,
    Result,
    TransitionState,
    VehicleSnapshot,
    ned_to_geo,
)
from mav_bridge import dialect

mavlink = dialect.load()
ORIGIN = GeoPoint(47.397742, 8.545594, 488.0)
GCS = (245, 190)
NAN = math.nan


def snapshot(t: float = 10.0, **kw) -> VehicleSnapshot:
    base = dict(time_s=t, position_ned_m=(1.0, 2.0, -3.0), velocity_ned_m_s=(0.0, 0.0, 0.0),
                q_wxyz=(1.0, 0.0, 0.0, 0.0), angular_velocity_frd_rad_s=(0.0, 0.0, 0.0), armed=True,
                domain=nav.Domain.FLY, nav_mode=nav.HOLD, landed_state=LandedState.IN_AIR, ground_contact=False,
                submerged_fraction=0.0, home=Home(ORIGIN, (0.0, 0.0, -1.0)))
    base.update(kw)
    return VehicleSnapshot(**base)


DRIVING = snapshot(domain=nav.Domain.DRIVE, landed_state=LandedState.ON_GROUND, ground_contact=True, armed=False)


class FakeCommander:
    """Records every call; answers `self.answer` (ACCEPTED unless a test changes it)."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.answer = Outcome.accepted()

    def __getattr__(self, name: str):
        def call(*args):
            self.calls.append((name, *args))
            if isinstance(self.answer, Exception):
                raise self.answer
            return self.answer
        return call


def decoded(msg):
    """`msg` as a receiver sees it: packed by the GCS (245/190) and parsed back."""
    sender = mavlink.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    return mavlink.MAVLink(None).parse_buffer(bytes(msg.pack(sender)))[0]


def command_long(command: int, *params: float, target=(1, 1)):
    p = list(params) + [0.0] * (7 - len(params))
    return decoded(mavlink.MAVLink_command_long_message(*target, command, 0, *p))


def command_int(command: int, frame: int, x: int, y: int, z: float, *params: float):
    p = list(params) + [0.0] * (4 - len(params))
    return decoded(mavlink.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *p, x, y, z))


class Harness:
    def __init__(self) -> None:
        self.commander = FakeCommander()
        self.params = ParamStore(default_specs())
        self.ready = True
        ctx = HandlerContext(self.commander, self.params, StreamService(["gcs"]), MissionStore(),
                             lambda _t: self.ready)
        self.sent: list[tuple[str, object]] = []
        self.texts: list[tuple[int, str]] = []
        self.service = CommandService(1, HANDLERS, ctx, lambda link, m: self.sent.append((link, m)),
                                      lambda sev, text: self.texts.append((sev, text)))

    def handle(self, msg, snap: VehicleSnapshot | None = None, wall_s: float = 0.0) -> None:
        self.service.handle(msg, "gcs", snap or snapshot(), wall_s)

    def acks(self) -> list:
        return [m for _link, m in self.sent if m.get_type() == "COMMAND_ACK"]


@pytest.fixture
def h() -> Harness:
    return Harness()


def test_ack_goes_to_the_requester_on_its_link(h):
    h.handle(command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    (ack,) = h.acks()
    assert (ack.command, ack.result) == (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_RESULT_ACCEPTED)
    assert (ack.target_system, ack.target_component) == GCS and h.sent[0][0] == "gcs"
    assert h.commander.calls == [("arm", False)]


def test_component_zero_accepted_other_targets_ignored(h):
    h.handle(command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(0, 0)))
    h.handle(command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(2, 1)))
    h.handle(command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(1, 42)))
    assert len(h.acks()) == 1 and len(h.commander.calls) == 1


def test_unknown_command_unsupported(h):
    h.handle(command_long(31000, 1))
    assert h.acks()[0].result == mavlink.MAV_RESULT_UNSUPPORTED and not h.texts


def test_bad_parameter_denied_with_statustext(h):
    h.handle(command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, math.inf))
    assert h.acks()[0].result == mavlink.MAV_RESULT_DENIED
    assert h.texts == [(mavlink.MAV_SEVERITY_WARNING, "DO_CHANGE_SPEED: param2 (speed) is infinite")]
    assert not h.commander.calls


def test_refusal_reason_prefixed_with_the_command_name(h):
    h.commander.answer = Outcome(Result.TEMPORARILY_REJECTED, "busy")
    h.handle(command_long(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    assert h.acks()[0].result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert h.texts == [(mavlink.MAV_SEVERITY_WARNING, "NAV_RETURN_TO_LAUNCH: busy")]


def test_handler_exception_is_failed(h):
    h.commander.answer = RuntimeError("commander broke")
    h.handle(command_long(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    assert h.acks()[0].result == mavlink.MAV_RESULT_FAILED
    assert h.texts == [(mavlink.MAV_SEVERITY_WARNING, "NAV_RETURN_TO_LAUNCH: internal error")]


def test_long_action_in_progress_resent_then_final(h):
    done: list[Outcome | None] = [None]
    h.commander.answer = Outcome(Result.IN_PROGRESS, poll=lambda _s: done[0])
    mode = command_long(mavlink.MAV_CMD_DO_SET_MODE, 1, nav.HOLD.main, nav.HOLD.sub, int(nav.Domain.FLY))
    h.handle(mode, DRIVING, wall_s=0.0)
    running = replace(DRIVING, transition=DomainTransition(nav.Domain.FLY, TransitionState.IN_PROGRESS, 0.4))
    assert [a.result for a in h.acks()] == [mavlink.MAV_RESULT_IN_PROGRESS]
    h.service.step(running, wall_s=PROGRESS_RESEND_S / 2)  # not yet
    h.service.step(running, wall_s=PROGRESS_RESEND_S)
    assert [(a.result, a.progress) for a in h.acks()][-1] == (mavlink.MAV_RESULT_IN_PROGRESS, 40)
    h.handle(mode, running, wall_s=PROGRESS_RESEND_S)  # a retransmission: IN_PROGRESS again, no second call
    assert len(h.acks()) == 3 and len(h.commander.calls) == 1
    done[0] = Outcome.accepted()
    h.service.step(running, wall_s=2 * PROGRESS_RESEND_S)
    assert h.acks()[-1].result == mavlink.MAV_RESULT_ACCEPTED
    h.service.step(running, wall_s=10.0)
    assert len(h.acks()) == 4


def test_long_action_times_out_in_vehicle_time(h):
    h.commander.answer = Outcome(Result.IN_PROGRESS, poll=lambda _s: None)
    h.handle(command_long(mavlink.MAV_CMD_DO_SET_MODE, 1, nav.HOLD.main, nav.HOLD.sub, int(nav.Domain.FLY)), DRIVING)
    h.service.step(replace(DRIVING, time_s=DRIVING.time_s + PENDING_TIMEOUT_S + 0.1), wall_s=0.1)
    assert h.acks()[-1].result == mavlink.MAV_RESULT_FAILED
    assert "DO_SET_MODE: timed out" in h.texts[-1][1]


def test_request_message_sends_the_message_after_the_ack(h):
    h.handle(command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION))
    assert [m.get_type() for _l, m in h.sent] == ["COMMAND_ACK", "HOME_POSITION"]


def test_reposition_command_int_relative_alt_nan_axes_keep_position(h):
    snap = snapshot()
    target_lat = ned_to_geo(ORIGIN, (7.0, 0.0, 0.0)).lat_deg
    h.handle(command_int(mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                         round(target_lat * 1e7), INT32_MAX, 5.0, -1, 1, 0, NAN), snap)
    (name, target), = h.commander.calls
    home_alt = snap.home.geo.alt_m
    assert name == "reposition"
    assert target.position_ned_m == pytest.approx((7.0, 2.0, ORIGIN.alt_m - (home_alt + 5.0)), abs=0.01)


def test_reposition_local_ned_and_unsupported_frame(h):
    h.handle(command_int(mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_FRAME_LOCAL_NED, 40000, 0, NAN, -1, 1, 0, NAN))
    assert h.commander.calls[0][1].position_ned_m == (4.0, 0.0, -3.0)
    h.handle(command_int(mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_FRAME_BODY_NED, 0, 0, 0.0, -1, 1, 0, NAN))
    assert h.acks()[-1].result == mavlink.MAV_RESULT_DENIED and len(h.commander.calls) == 1


def test_set_home_altitude_by_frame(h):
    snap = snapshot()
    h.handle(command_long(mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 47.4, 8.5, 500.0), snap)
    h.handle(command_int(mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 474000000,
                         85000000, 2.0, 0), snap)
    assert [c[1].alt_m for c in h.commander.calls] == [500.0, pytest.approx(snap.home.geo.alt_m + 2.0)]


def test_offboard_needs_a_setpoint_first(h):
    h.ready = False
    h.handle(command_long(mavlink.MAV_CMD_DO_SET_MODE, 1, nav.OFFBOARD.main, 0))
    assert h.acks()[0].result == mavlink.MAV_RESULT_DENIED and "OFFBOARD needs a recent setpoint" in h.texts[0][1]


def test_handler_table_names_are_the_dialects():
    for command, spec in HANDLERS.items():
        assert mavlink.enums["MAV_CMD"][command].name == f"MAV_CMD_{spec.name}"

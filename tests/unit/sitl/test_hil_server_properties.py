"""Property tests (hypothesis) of the plant's side of the HIL link, no sockets: the codec's parse of arbitrary
bytes, and the HIL server's controls / torque validation fed arbitrary frames and garbage (docs/hil.md §3,
docs/fuzzing.md §5). The server is driven through its receive path (`_received` on a connection without a socket,
then `_maybe_step`), with a stepper that records what it is asked to do."""

from __future__ import annotations

import math
from collections.abc import Sequence

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from avvms.fuzz.targets import RESYNC
from mav_bridge import dialect
from mav_bridge.hil import (
    LOCKSTEP_FLAG,
    HilCodec,
    actuator_controls_from_msg,
    fault_injection_from_msg,
    joint_torque_from_msg,
)
from sitl.hil_server import HilServer, ServerConfig, _Connection

mavlink = dialect.load()
SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
STEP_USEC = 8000
LIMITS = (10.0, 10.0, 8.0, 5.0, 3.0, 2.0)  # N m per joint
floats = st.floats(width=32)
DECODERS = {"HIL_ACTUATOR_CONTROLS": actuator_controls_from_msg, "AVVMS_JOINT_TORQUE_COMMAND": joint_torque_from_msg,
            "AVVMS_FAULT_INJECT": fault_injection_from_msg}


@SETTINGS
@given(st.lists(st.binary(max_size=400), max_size=8))
def test_parse_hil_of_any_bytes_never_raises_and_decodes(chunks):
    codec = HilCodec()
    for chunk in chunks:
        for msg in codec.parse_hil(chunk):
            decode = DECODERS.get(msg.get_type())
            if decode is not None:
                decode(msg)


@SETTINGS
@given(garbage=st.binary(max_size=300), time_usec=st.integers(0, 2**63))
def test_a_valid_answer_after_garbage_and_resync_is_read(garbage, time_usec):
    """What the fuzzer's lockstep client relies on: garbage, then 280 zero bytes, then a frame: the frame is read."""
    codec = HilCodec()
    answer = HilCodec(src_system=1, src_component=1).pack_step_answer(time_usec, [0.1] * 6, [0.2] * 6)
    kinds = [m for m in codec.parse_hil(garbage + RESYNC + answer) if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert kinds and int(kinds[-1].time_usec) == time_usec


class RecordingStepper:
    """A `Stepper` that records the commands it is asked to step with (and steps 8 ms each time)."""

    def __init__(self) -> None:
        self.time_usec = STEP_USEC * 10
        self.frame_bytes = b""
        self.calls: list[tuple[list[float], list[float], list[float]]] = []

    def advance(self, motor: Sequence[float], bevel_rad: Sequence[float], joint_torque: Sequence[float]) -> bool:
        self.calls.append((list(motor), list(bevel_rad), list(joint_torque)))
        self.time_usec += STEP_USEC
        return True

    def finish_step(self) -> None:
        pass


class Plant:
    """A `HilServer` around a `RecordingStepper`, one connection without a socket; `feed` runs the receive path."""

    def __init__(self) -> None:
        self.stepper = RecordingStepper()
        self.server = HilServer(self.stepper, ServerConfig("127.0.0.1", 0, torque_limits_n_m=LIMITS))
        self.conn = _Connection(None, "property-test")
        self.server._client = self.conn
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def feed(self, data: bytes) -> None:
        for i in range(0, len(data), len(self.conn.rx)):
            chunk = data[i:i + len(self.conn.rx)]
            self.conn.rx[:len(chunk)] = chunk
            self.server._received(self.conn, len(chunk))
            self.server._maybe_step()
            self.server._frame_queued = True  # the next frame "sent" (no socket here)

    def pack(self, msg) -> bytes:
        return bytes(msg.pack(self.mav))


frames = st.one_of(
    st.tuples(st.just("controls"), st.booleans(), st.lists(floats, min_size=16, max_size=16), st.integers(0, 255)),
    st.tuples(st.just("torque"), st.booleans(), st.lists(floats, min_size=6, max_size=6), st.integers(0, 255)),
    st.tuples(st.just("garbage"), st.binary(max_size=120)),
)


@SETTINGS
@given(st.lists(frames, max_size=25))
def test_the_plant_steps_only_on_finite_clamped_commands(sequence):
    plant = Plant()
    for kind, *a in sequence:
        now = plant.stepper.time_usec
        if kind == "garbage":
            plant.feed(a[0] + RESYNC)
            continue
        current, values, flags = a
        t = now if current else now + STEP_USEC
        if kind == "controls":
            msg = mavlink.MAVLink_hil_actuator_controls_message(t, values, 0, flags)
        else:
            msg = mavlink.MAVLink_avvms_joint_torque_command_message(t, values, flags)
        steps = len(plant.stepper.calls)
        plant.feed(plant.pack(msg))
        stepped = len(plant.stepper.calls) > steps
        if kind == "controls" and stepped:  # only a finite, flagged answer of the current step steps the plant
            assert current and flags & LOCKSTEP_FLAG and all(map(math.isfinite, values[:12]))
        if kind == "controls" and current and flags & LOCKSTEP_FLAG and all(map(math.isfinite, values[:12])):
            assert stepped or plant.conn.torque_lockstep  # waits for the step's torque once the client sends them
    for motor, bevel, torque in plant.stepper.calls:
        assert all(math.isfinite(x) and abs(x) <= 1.0 for x in motor)
        assert all(math.isfinite(x) and abs(x) <= math.pi for x in bevel)
        assert all(math.isfinite(x) and abs(x) <= lim for x, lim in zip(torque, LIMITS, strict=True))

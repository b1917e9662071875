"""The ports under fuzz (docs/fuzzing.md §1): what is sent to each and how, paced at a frame rate, bounded in count
and wall time. 127.0.0.1 only.

- `UdpPeer`: a UDP socket bound where the autopilot sends (its GCS or API `udpout://` endpoint); it receives the
  vehicle's stream (LOCAL_POSITION_NED, HEARTBEAT, COMMAND_ACK: the `VehicleWatch`) and sends hostile datagrams back
  to the autopilot's source address, as a ground station does.
- `fuzz_udp`: hostile datagrams to one UDP address (a `UdpPeer`'s autopilot, or the bridge's `udpin://` input).
- `fuzz_hil_second_client`: TCP connections to the plant while the autopilot holds its HIL link, each carrying a
  burst of hostile frames (the plant must refuse them and keep stepping).
- `fuzz_hil_lockstep`: the fuzzer as the lockstep client of a plant of its own: hostile frames between valid answers.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field

from avvms.fuzz.frames import Frame, FrameFactory, mavlink
from avvms.ports import LOOPBACK
from mav_bridge.hil import LOCKSTEP_FLAG, GeodeticOrigin, HilCodec, SensorFrameAssembler

RESYNC = bytes(280)  # after hostile TCP bytes: zeros complete any partial frame (<= 280 bytes) and start none
_RECV_BYTES = 65536
PEER_RCVBUF = 4 << 20  # bytes asked for (the kernel caps it at net.core.rmem_max): the vehicle's stream and ACKs
# must not be dropped while the fuzzer's sending thread holds the GIL


@dataclass
class SendStats:
    """What one target sent: frames by kind, datagrams or chunks written, send errors, wall time (s)."""

    kinds: Counter[str] = field(default_factory=Counter)
    writes: int = 0
    errors: int = 0
    wall_s: float = 0.0

    @property
    def frames(self) -> int:
        return sum(self.kinds.values())


class Pacer:
    """Paces `rate_hz` items per second (0: as fast as possible) until `count` items or `seconds` of wall time."""

    def __init__(self, count: int, seconds: float, rate_hz: float) -> None:
        self.count, self.seconds, self.rate_hz = count, seconds, rate_hz
        self.start = time.monotonic()
        self.done = 0

    def next(self, n: int = 1) -> bool:
        """Account `n` items about to be sent; sleeps to keep the rate; False when the budget is spent."""
        now = time.monotonic()
        if self.done >= self.count or now - self.start >= self.seconds:
            return False
        if self.rate_hz > 0:
            due = self.start + self.done / self.rate_hz
            if due > now:
                time.sleep(due - now)
        self.done += n
        return True

    def elapsed(self) -> float:
        return time.monotonic() - self.start


@dataclass
class Sample:
    """One LOCAL_POSITION_NED heard: wall time (time.monotonic, s), vehicle time (s), position NED (m)."""

    wall_s: float
    vehicle_s: float
    ned: tuple[float, float, float]


class VehicleWatch:
    """What the vehicle streams on one link: its positions, heartbeats (base mode, custom mode) and COMMAND_ACKs."""

    def __init__(self) -> None:
        self.samples: list[Sample] = []
        self.modes: Counter[tuple[int, int]] = Counter()
        self.acks: Counter[int] = Counter()  # COMMAND_ACK by result
        self.lock = threading.Lock()

    def add(self, msg, now: float) -> None:
        kind = msg.get_type()
        with self.lock:
            if kind == "LOCAL_POSITION_NED":
                self.samples.append(Sample(now, msg.time_boot_ms / 1e3, (msg.x, msg.y, msg.z)))
            elif kind == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
                self.modes[(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, msg.custom_mode)] += 1
            elif kind == "COMMAND_ACK":
                self.acks[msg.result] += 1

    def window(self, start_s: float, end_s: float) -> list[Sample]:
        with self.lock:
            return [s for s in self.samples if start_s <= s.wall_s <= end_s]


class UdpPeer:
    """A UDP socket on 127.0.0.1 (port 0: a free one) that the autopilot sends to; a thread reads what it sends."""

    def __init__(self, name: str, port: int = 0) -> None:
        self.name = name
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, PEER_RCVBUF)
        self.sock.bind((LOOPBACK, port))
        self.sock.settimeout(0.2)
        self.port: int = self.sock.getsockname()[1]
        self.vehicle: tuple[str, int] | None = None  # the autopilot's source address, once heard
        self.watch = VehicleWatch()
        self._mav = mavlink.MAVLink(None)
        self._mav.robust_parsing = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name=f"fuzz-{name}", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(_RECV_BYTES)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            self.vehicle = addr
            now = time.monotonic()
            try:
                msgs = self._mav.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - the vehicle's own stream; a bad datagram is not ours to judge here
                msgs = []
            self._mav.buf, self._mav.buf_index, self._mav.expected_length = bytearray(), 0, 8
            for msg in msgs:
                self.watch.add(msg, now)

    def wait_vehicle(self, timeout_s: float) -> tuple[str, int]:
        """The autopilot's source address, once it has sent something here (TimeoutError otherwise)."""
        deadline = time.monotonic() + timeout_s
        while self.vehicle is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f"nothing from the autopilot on the {self.name} port {self.port}")
            time.sleep(0.05)
        return self.vehicle

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()


def fuzz_udp(sock: socket.socket, address: tuple[str, int], frames: Iterator[Frame], pacer: Pacer) -> SendStats:
    """Send each hostile frame of `frames` as one datagram from `sock` to `address`, paced by `pacer`."""
    stats = SendStats()
    for item in frames:
        if not pacer.next():
            break
        stats.kinds[item.kind] += 1
        try:
            sock.sendto(item.data, address)
            stats.writes += 1
        except OSError:  # e.g. ECONNREFUSED after an ICMP error, ENOBUFS under the flood: counted, go on
            stats.errors += 1
    stats.wall_s = pacer.elapsed()
    return stats


def fuzz_hil_second_client(port: int, factory: FrameFactory, msgids: tuple[int, ...], pacer: Pacer,
                           busy_text: str) -> tuple[SendStats, int]:
    """Connect to the plant's HIL port again and again while it serves its autopilot, each time writing a burst of
    1..200 hostile frames; returns what was sent and how many connections were refused with `busy_text`."""
    stats, refused = SendStats(), 0
    while True:
        burst = factory.rng.randint(1, 200)
        if not pacer.next(burst):
            break
        items = [factory.hostile(msgids) for _ in range(burst)]
        stats.kinds.update(item.kind for item in items)
        try:
            with socket.create_connection((LOOPBACK, port), timeout=2.0) as sock:
                try:
                    sock.sendall(b"".join(item.data for item in items))
                    stats.writes += 1
                except OSError:  # the plant closed first (refused before the burst was written)
                    stats.errors += 1
                reply = _read_until_closed(sock, 2.0)
        except OSError:
            stats.errors += 1
            continue
        refused += busy_text.encode() in reply
    stats.wall_s = pacer.elapsed()
    return stats, refused


def _read_until_closed(sock: socket.socket, timeout_s: float) -> bytes:
    """What the peer sends until it closes (or `timeout_s`, or a reset)."""
    out = bytearray()
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            sock.settimeout(max(0.01, deadline - time.monotonic()))
            data = sock.recv(_RECV_BYTES)
            if not data:
                break
            out += data
    except OSError:
        pass
    return bytes(out)


@dataclass
class LockstepStats:
    """The lockstep client's run: what was sent, steps answered and taken, the time between consecutive steps (us:
    count; one period only when every answer took one step), the truth positions (NED, m), the longest wait for a
    step (wall s), answers re-sent because the plant re-sent a step."""

    sent: SendStats
    answers: int = 0
    steps: int = 0
    step_usec: Counter[int] = field(default_factory=Counter)
    resent: int = 0
    max_wait_s: float = 0.0
    truth: list[tuple[float, float, float]] = field(default_factory=list)
    truth_origin: list[GeodeticOrigin] = field(default_factory=list)  # the first truth position heard


HIL_CLIENT_MSGIDS = (mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS, mavlink.MAVLINK_MSG_ID_AVVMS_JOINT_TORQUE_COMMAND,
                     mavlink.MAVLINK_MSG_ID_AVVMS_FAULT_INJECT, mavlink.MAVLINK_MSG_ID_HEARTBEAT)
"""What the plant's HIL server handles from its client (sitl/hil_server.py `_handle`)."""


def fuzz_hil_lockstep(port: int, factory: FrameFactory, pacer: Pacer, warmup_steps: int = 25,
                      timeout_s: float = 20.0) -> LockstepStats:
    """Be the plant's lockstep client: answer every step with a valid hold answer (motors 0, bevels 0, torques 0),
    each answer preceded by 1..20 hostile frames and `RESYNC`. Hostile HIL_ACTUATOR_CONTROLS /
    AVVMS_JOINT_TORQUE_COMMAND for the step being answered carry non-finite values only (a finite one would be a
    valid answer); the first `warmup_steps` steps are answered without hostile frames."""
    codec = HilCodec(src_system=1, src_component=1)
    assembler = SensorFrameAssembler()
    stats = LockstepStats(SendStats())
    zeros = [0.0] * 6
    last_answer, last_usec = b"", -1
    with socket.create_connection((LOOPBACK, port), timeout=timeout_s) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        waited = time.monotonic()
        running = True
        while running:
            data = sock.recv(_RECV_BYTES)
            if not data:
                raise ConnectionError("the plant closed the HIL connection")
            for msg in codec.parse(data):
                frame = assembler.add(msg)
                if frame is None:
                    continue
                if frame.time_usec <= last_usec:  # a re-send: the answer did not reach a step
                    if frame.time_usec == last_usec:
                        stats.resent += 1
                        sock.sendall(RESYNC + last_answer)
                    continue
                now = time.monotonic()
                stats.max_wait_s = max(stats.max_wait_s, now - waited) if stats.answers > warmup_steps else 0.0
                if stats.answers:
                    stats.steps += 1
                    stats.step_usec[frame.time_usec - last_usec] += 1
                last_usec = frame.time_usec
                if frame.truth is not None:
                    stats.truth.append(_ned(frame.truth, stats.truth_origin))
                hostile = b""
                if stats.answers >= warmup_steps:
                    burst = factory.rng.randint(1, 20)
                    if not pacer.next(burst):
                        running = False
                        break
                    items = [_lockstep_hostile(factory, frame.time_usec) for _ in range(burst)]
                    stats.sent.kinds.update(item.kind for item in items)
                    hostile = b"".join(item.data for item in items) + RESYNC
                last_answer = codec.pack_step_answer(frame.time_usec, zeros, zeros, zeros)
                sock.sendall(hostile + last_answer)
                stats.sent.writes += 1
                stats.answers += 1
                waited = time.monotonic()
    stats.sent.wall_s = pacer.elapsed()
    return stats


def _ned(truth, origin: list[GeodeticOrigin]) -> tuple[float, float, float]:
    """Ground-truth position (HIL_STATE_QUATERNION, geodetic) as NED metres from the first one heard (`origin`)."""
    if not origin:
        origin.append(GeodeticOrigin(truth.lat_deg, truth.lon_deg, truth.alt_m))
    return tuple(map(float, origin[0].to_ned(truth.lat_deg, truth.lon_deg, truth.alt_m)))


def _lockstep_hostile(factory: FrameFactory, time_usec: int) -> Frame:
    """A hostile frame for the plant's lockstep client stream at step `time_usec`."""
    r = factory.rng
    if r.random() < 0.2:
        msgid = r.choice(HIL_CLIENT_MSGIDS[:2])
        return Frame("non-finite answer", factory.message(msgid, finite=False, time_usec=time_usec,
                                                          flags=r.choice((LOCKSTEP_FLAG, 0))))
    item = factory.hostile(HIL_CLIENT_MSGIDS)
    if _answers(item.data, time_usec):  # a random frame that happens to be a finite answer of this step
        return Frame("random bytes", factory.random_bytes())
    return item


def _answers(data: bytes, time_usec: int) -> bool:
    """True if `data` holds this step's time_usec as a little-endian u64 (a hostile frame that may answer the step)."""
    return time_usec.to_bytes(8, "little") in data


def drift_m(points: list[tuple[float, float, float]]) -> float:
    """The largest distance (m) of `points` from the first one (0 for fewer than two)."""
    if len(points) < 2:
        return 0.0
    x0 = points[0]
    return max(math.dist(x0, p) for p in points)


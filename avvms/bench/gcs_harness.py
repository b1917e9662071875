"""GCS loopback harness: a `GcsServer` driven by the kinematic stand-in vehicle in a thread, with the scenarios'
`GcsClient` as the ground station on its GCS link (127.0.0.1). Used by the GCS loopback tests and `avvms.bench.gcs`."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from autopilot.gcs.dispatcher import LinkSpec
from autopilot.gcs.server import GcsServer
from autopilot.mission.store import MissionStore
from autopilot.params.store import ParamStore, default_specs
from avvms.bench.kinematic_vehicle import KinematicVehicle
from avvms.ports import free_udp_port
from avvms.scenarios.gcs_client import GcsClient

WALL_LIMIT_S = 60.0  # safety net of a vehicle-time wait (wall s): the vehicle thread stalled


class Harness:
    """Server + vehicle stepping at `wall_dt` with vehicle step `wall_dt * speed`; a GCS client on the link."""

    def __init__(self, tmp_path, speed: float = 1.0, wall_dt: float = 0.005, params_path=None, mission_path=None,
                 second_link: bool = False, **server_kwargs):
        self.gcs = GcsClient()  # udpin on a free port: the server's GCS link sends there
        self.client, self.port = self.gcs.conn, self.gcs.port
        self.second_port = free_udp_port() if second_link else None  # for another client (MAVSDK, MAVProxy)
        self.params = ParamStore(default_specs(), params_path)
        self.missions = MissionStore(mission_path)
        self.vehicle = KinematicVehicle(self.params, self.missions)
        links = [LinkSpec("gcs", f"udpout://127.0.0.1:{self.port}")]
        if self.second_port is not None:
            links.append(LinkSpec("api", f"udpout://127.0.0.1:{self.second_port}"))
        self.server = GcsServer(self.vehicle, links, self.params, self.missions, **server_kwargs)
        self.speed, self.wall_dt = speed, wall_dt
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.snap = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        self.wait("HEARTBEAT")

    def _run(self) -> None:
        while not self._stop.is_set():
            with self.lock:
                self.snap = self.vehicle.step(self.wall_dt * self.speed)
                self.server.step(self.snap)
            time.sleep(self.wall_dt)

    @property
    def mav(self):
        return self.gcs.mav

    def vehicle_time_s(self) -> float:
        """The kinematic vehicle's clock (s), which the server's `time_boot_ms` carries."""
        with self.lock:
            return 0.0 if self.snap is None else self.snap.time_s

    def vehicle_timer(self, vehicle_s: float, wall_limit_s: float = WALL_LIMIT_S) -> Callable[[], bool]:
        """A predicate that turns true once `vehicle_s` of vehicle time have passed from now; `wall_limit_s` of
        wall clock is only a safety net against a stalled vehicle thread."""
        end_vehicle, end_wall = self.vehicle_time_s() + vehicle_s, time.monotonic() + wall_limit_s
        return lambda: self.vehicle_time_s() >= end_vehicle or time.monotonic() >= end_wall

    def wait(self, kind: str, cond=lambda m: True, timeout: float = 3.0, vehicle_timeout_s: float | None = None):
        """The first `kind` message satisfying `cond` within `timeout` wall seconds or, if given, within
        `vehicle_timeout_s` of vehicle time (None otherwise)."""
        if vehicle_timeout_s is None:
            return self.gcs.wait(kind, cond, timeout_s=timeout)
        expired = self.vehicle_timer(vehicle_timeout_s)
        while not expired():
            m = self.gcs.recv(kind, 0.1)
            if m is not None and cond(m):
                return m
        return None

    def statustext(self, timeout: float = 3.0, vehicle_timeout_s: float | None = None) -> str | None:
        """The next STATUSTEXT (within `timeout` wall or `vehicle_timeout_s` vehicle seconds), with MAVLink 2
        chunks (same id) joined."""
        first = self.wait("STATUSTEXT", timeout=timeout, vehicle_timeout_s=vehicle_timeout_s)
        if first is None or first.id == 0 or len(first.text) < 50:
            return None if first is None else first.text
        parts = [first.text]
        while (m := self.wait("STATUSTEXT", lambda m: m.id == first.id, timeout)) is not None:
            parts.append(m.text)
            if len(m.text) < 50:
                break
        return "".join(parts)

    def drain(self) -> None:
        self.gcs.drain()

    def command(self, cmd: int, *params, target=(1, 1), timeout=1.0):
        """COMMAND_LONG with params p1..p7 (missing → NaN); returns (final ACK or None, wall seconds to it)."""
        t0 = time.monotonic()
        ack = self.gcs.command_ack(cmd, *params, target=target, timeout_s=timeout)
        return ack, time.monotonic() - t0

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=5)
        self.server.close()
        self.gcs.close()

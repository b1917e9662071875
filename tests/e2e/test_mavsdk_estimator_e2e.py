"""MAVSDK-Python 4.1 against the real sitl + autopilot with the EKF (issue 9): `health.is_local_position_ok` and
`is_armable` turn true only after ESTIMATOR_STATUS reports convergence, and arming before that is denied with a
STATUSTEXT saying why (docs/mavlink.md §7). MAVSDK talks on the API port; the test reads ESTIMATOR_STATUS,
SYS_STATUS and STATUSTEXT on the GCS port, in vehicle time."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe  # noqa: E402
from mavsdk.plugins.action import Action, ActionError, ActionResult  # noqa: E402
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

from mav_bridge.streams import estimator_converged
from tests.e2e.conftest import Stack, start_stack
from tests.support.vehicle_time import VehicleClock

POSITION_HEALTHY = 0x20 | 0x80  # SYS_STATUS GPS or VISION_POSITION healthy: MAVSDK's local position ok
READ_LAG_S = 0.5  # wall-clock slack between a message's arrival on the two ports and this test reading it


@pytest.fixture(scope="module")
def ekf_stack(tmp_path_factory) -> Iterator[Stack]:
    # 1/20 of real time: the EKF converges about 0.1 s of vehicle time after its first ESTIMATOR_STATUS (seen at
    # 0.096 s, converged at 0.192 s), so the arm attempt has ~2 s of wall clock to reach the vehicle before that;
    # at half real time the window was 0.2 s, and a loaded CI machine missed it (the arm was accepted)
    stack = start_stack(tmp_path_factory.mktemp("ekf"), speed="0.05", autopilot_args=("--estimator", "ekf"))
    try:
        yield stack
    finally:
        stack.stop()


def test_health_and_arming_wait_for_the_filter(ekf_stack):
    clock = VehicleClock.listen(ekf_stack.gcs_port)
    seen: list[tuple[float, str, object]] = []  # (wall time read, kind, value) on the GCS port, in order

    def on_message(_conn, m) -> None:
        kind = m.get_type()
        if kind == "ESTIMATOR_STATUS":
            seen.append((time.monotonic(), kind, estimator_converged(m.flags)))
        elif kind == "SYS_STATUS":
            seen.append((time.monotonic(), kind, bool(m.onboard_control_sensors_health & POSITION_HEALTHY)))
        elif kind == "STATUSTEXT":
            seen.append((time.monotonic(), kind, m.text))

    clock.conn.message_hooks.append(on_message)
    health: list[tuple[float, bool, bool]] = []  # MAVSDK's (wall time, local position ok, armable)
    lock = threading.Lock()

    def on_health(h, _ud) -> None:
        with lock:
            health.append((time.monotonic(), h.is_local_position_ok, h.is_armable))

    log_subscribe(lambda *_: True)
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{ekf_stack.api_port}")
        system = sdk.first_autopilot(60.0)
        assert system is not None, ekf_stack.autopilot_log()[-3000:]
        tel, act = Telemetry(system), Action(system)
        tel.subscribe_health(on_health)
        assert clock.until(lambda: any(k == "ESTIMATOR_STATUS" for _w, k, _v in seen), 5.0)
        first_status = next(v for _w, k, v in seen if k == "ESTIMATOR_STATUS")
        assert not first_status, "the EKF converged before the test could try to arm: nothing to check"

        with pytest.raises(ActionError) as refused:  # before convergence
            act.arm()
        assert refused.value.result == ActionResult.COMMAND_DENIED
        assert not any(k == "ESTIMATOR_STATUS" and v for _w, k, v in seen), "converged during the arm attempt"

        assert clock.until(lambda: any(k == "ESTIMATOR_STATUS" and v for _w, k, v in seen), 60.0), \
            ekf_stack.autopilot_log()[-3000:]
        assert clock.until(lambda: tel.health().is_local_position_ok and tel.health().is_armable, 5.0)
        order = [(k, v) for _w, k, v in seen if k in ("ESTIMATOR_STATUS", "SYS_STATUS")]
        first_converged = order.index(("ESTIMATOR_STATUS", True))
        first_healthy = order.index(("SYS_STATUS", True))
        assert first_healthy > first_converged  # the position bits follow the filter, on the wire
        t_converged = next(w for w, k, v in seen if k == "ESTIMATOR_STATUS" and v)
        with lock:
            early = [h for h in health if (h[1] or h[2]) and h[0] < t_converged - READ_LAG_S]
        assert not early, early  # MAVSDK never called the position ok / the vehicle armable before that

        act.arm()
        assert clock.until(tel.armed, 5.0)
        act.disarm()
        assert clock.until(lambda: not tel.armed(), 5.0)
        text = "".join(v for _w, k, v in seen if k == "STATUSTEXT")  # chunks of 50 characters, in order
        assert "Preflight Fail: EKF not converged (pos sigma" in text, text  # why the first arm was refused
    finally:
        sdk.destroy()
        clock.close()

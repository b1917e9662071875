"""HilClient over a real TCP socket: answers each new sensor step once, re-sends for a repeated one, and returns
to check `stop()` while the plant is silent (kernel socket timeouts, `set_io_timeouts`)."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np

from autopilot.hil_client import HilClient
from mav_bridge.hil import HilCodec, ImuBaro, SensorFrame


def _frame(time_usec: int) -> SensorFrame:
    imu = ImuBaro(np.array([0.1, -0.2, -9.8]), np.array([0.01, 0.02, 0.03]), np.array([0.2, 0.0, 0.4]), 101325.0,
                  0.0, 20.0)
    return SensorFrame(time_usec, imu, None, None, None, None, None)


def test_hil_client_answers_steps_and_returns_on_stop_while_the_plant_is_silent():
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    plant = HilCodec()
    received: list[bytes] = []

    def serve() -> None:
        conn, _ = server.accept()
        with conn:
            conn.settimeout(2.0)
            received.append(conn.recv(65536))  # the client's HEARTBEAT
            for t in (8000, 16000, 16000):  # the last one is a re-send
                conn.sendall(plant.pack_sensor_frame(_frame(t)))
                received.append(conn.recv(65536))
            time.sleep(1.5)  # silent: the client must still see `stop()`

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    client = HilClient(f"tcp://127.0.0.1:{port}")
    commands = iter([(np.full(6, 0.1 * k), np.full(6, 0.2 * k), np.full(6, 0.3 * k)) for k in (1, 2)])
    steps: list[int] = []

    def step(frame: SensorFrame):
        steps.append(frame.time_usec)
        np.testing.assert_allclose(frame.imu.accel_frd, [0.1, -0.2, -9.8], rtol=1e-6)  # float32 on the wire
        return next(commands)

    deadline = time.monotonic() + 1.0
    start = time.monotonic()
    client.run(step, lambda: time.monotonic() > deadline)
    assert time.monotonic() - start < 1.0 + 0.5 + 0.3  # returned within one receive timeout of `stop()`
    thread.join(timeout=3.0)
    server.close()
    assert steps == [8000, 16000] and client.frames == 2
    answers = [HilCodec().parse_hil(data) for data in received[1:]]
    assert [[m.get_type() for m in a] for a in answers] == [["AVVMS_JOINT_TORQUE_COMMAND", "HIL_ACTUATOR_CONTROLS"]] * 3
    assert received[3] == received[2]  # the re-send is answered with the same bytes
    assert [a[1].time_usec for a in answers] == [8000, 16000, 16000]
    np.testing.assert_allclose(answers[1][1].controls[:6], np.full(6, 0.2), rtol=1e-6)


def test_hil_client_spins_on_the_socket_before_it_blocks():
    """With `spin_s` the client polls (busy: its thread's CPU time grows with the plant's pauses) and answers every
    step; a pause longer than the spin falls back to the blocking receive."""
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    plant = HilCodec()
    pauses_s = (0.02, 0.02, 0.02, 0.02, 0.3)  # before each frame; the last is longer than the spin
    received: list[bytes] = []

    def serve() -> None:
        conn, _ = server.accept()
        with conn:
            conn.settimeout(2.0)
            conn.recv(65536)  # the client's HEARTBEAT
            for k, pause_s in enumerate(pauses_s):
                time.sleep(pause_s)
                conn.sendall(plant.pack_sensor_frame(_frame(8000 * (k + 1))))
                received.append(conn.recv(65536))

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    client = HilClient(f"tcp://127.0.0.1:{port}", spin_s=0.05)
    zero = (np.zeros(6), np.zeros(6), np.zeros(6))
    cpu0 = time.thread_time()
    client.run(lambda frame: zero, lambda: client.frames == len(pauses_s))
    cpu_s = time.thread_time() - cpu0
    thread.join(timeout=3.0)
    server.close()
    assert [HilCodec().parse_hil(data)[1].time_usec for data in received] == [8000 * (k + 1) for k in range(5)]
    spun_s = sum(min(pause_s, 0.05) for pause_s in pauses_s)  # 0.13 s of polling
    assert cpu_s > 0.3 * spun_s  # 0.13 s measured, a blocking client ~3 ms; loaded cores can halve it

"""Bridge benchmark: MAVLink-in -> Zenoh-out latency (median, p99) and bridge CPU at the control rate.

`python -m avvms.bench.bridge [--rate 250] [--duration 10] [--ros2 ros2dds]` starts the real `avvms bridge` as a
subprocess on free loopback ports, sends a vehicle's telemetry mix with pymavlink over UDP (pose, position, joints and
end effector at --rate, drives at 50 Hz, heartbeat and SYS_STATUS at 1 Hz) and subscribes with a Zenoh client
session in this process. Latency = sample callback time - time just before the UDP send (both CLOCK_MONOTONIC),
so it includes the UDP hop, decoding, Zenoh and the subscriber's callback dispatch. CPU = the bridge's user+system
time over the measurement window, from /proc/<pid>/stat. Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import zenoh
from pymavlink import mavutil

from avvms.launcher import BRIDGE_READY
from avvms.ports import free_tcp_port, free_udp_port
from mav_bridge import dialect

REPO = Path(__file__).resolve().parents[2]


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def _percentiles(latencies_ms: list[float]) -> str:
    if not latencies_ms:
        return "no samples"
    a = np.asarray(latencies_ms)
    return (f"median {np.median(a):.3f} ms, p99 {np.percentile(a, 99):.3f} ms, max {a.max():.3f} ms "
            f"(n = {a.size})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m avvms.bench.bridge", description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=250.0, help="control-rate streams, Hz (default 250)")
    parser.add_argument("--duration", type=float, default=10.0, help="measurement window, s (default 10)")
    parser.add_argument("--ros2", choices=("ros2dds", "rmw_zenoh"), default=None, help="also run the ROS 2 egress")
    args = parser.parse_args(argv)

    module = dialect.use_in_mavutil()
    udp_port, endpoint = free_udp_port(), f"tcp/127.0.0.1:{free_tcp_port()}"
    cmd = [sys.executable, "-m", "avvms", "bridge", "--mavlink", f"udpin://127.0.0.1:{udp_port}",
           "--zenoh-listen", endpoint, "--log-level", "warning"] + (["--ros2", args.ros2] if args.ros2 else [])
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("ZENOH_CONFIG", None)
    bridge = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, text=True)
    sent: dict[tuple[str, int], int] = {}
    received: dict[tuple[str, int], int] = {}
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        now = time.monotonic_ns()
        key = str(sample.key_expr).rsplit("/", 1)[1]
        t = json.loads(sample.payload.to_bytes())["t"]
        if t is None:  # status before the first timed message
            return
        with lock:
            received.setdefault((key, round(t * 1e6)), now)

    try:
        if BRIDGE_READY not in bridge.stdout.readline():
            print("bridge did not start", file=sys.stderr)
            return 1
        config = zenoh.Config()
        config.insert_json5("mode", '"client"')
        config.insert_json5("connect/endpoints", json.dumps([endpoint]))
        config.insert_json5("scouting/multicast/enabled", "false")
        session = zenoh.open(config)
        sub = session.declare_subscriber("avvms/1/*", on_sample)
        conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{udp_port}", source_system=1, source_component=1)
        mav = module.MAVLink(conn, srcSystem=1, srcComponent=1)
        period = 1.0 / args.rate
        warmup = int(args.rate)  # 1 s to let routes and publishers settle; not measured
        n = warmup + int(args.duration * args.rate)
        start = time.perf_counter()
        cpu0 = None
        for i in range(n):
            if i == warmup:
                cpu0, wall0 = _cpu_seconds(bridge.pid), time.monotonic()
            t_us = 1_000_000 + round(i * period * 1e6)
            t_ms = t_us // 1000
            if i % int(args.rate) == 0:
                mav.heartbeat_send(13, 12, 129, 4 << 24 | 4 << 16 | 2 << 8, 4)
                mav.sys_status_send(0, 0, 0, 200, 16000, 1000, 80, 0, 0, 0, 0, 0, 0)
            measured = i >= warmup
            if measured:
                sent[("pose", t_ms * 1000)] = time.monotonic_ns()
            mav.attitude_quaternion_send(t_ms, 1.0, 0.0, 0.0, 0.0, 0.01, 0.02, 0.03)
            mav.local_position_ned_send(t_ms, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3)
            if measured:
                sent[("joints", t_us)] = time.monotonic_ns()
            mav.avvms_joint_state_send(t_us, [0.1] * 6, [0.0] * 6, [1.0] * 6)
            mav.avvms_end_effector_send(t_us, [0.5, 0.0, -1.0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])
            if i % max(1, int(args.rate / 50)) == 0:
                mav.avvms_drive_state_send(t_us, [0.0] * 6, [100.0] * 6, [5.0] * 6, [1] * 6)
            time.sleep(max(0.0, start + (i + 1) * period - time.perf_counter()))
        cpu1, wall1 = _cpu_seconds(bridge.pid), time.monotonic()
        time.sleep(0.5)  # let the last samples arrive
        sub.undeclare()
        session.close()
        conn.close()
    finally:
        bridge.terminate()
        bridge.wait(timeout=10)

    print(f"bridge benchmark: {args.rate:g} Hz for {args.duration:g} s; in per control period ATTITUDE_QUATERNION, "
          f"LOCAL_POSITION_NED, AVVMS_JOINT_STATE, AVVMS_END_EFFECTOR; AVVMS_DRIVE_STATE at 50 Hz; HEARTBEAT and "
          f"SYS_STATUS at 1 Hz{'; ROS 2 egress ' + args.ros2 if args.ros2 else ''}")
    for stream in ("pose", "joints"):
        keys = [k for k in sent if k[0] == stream]
        latencies = [(received[k] - sent[k]) / 1e6 for k in keys if k in received]
        print(f"  {stream:<6} MAVLink-in -> Zenoh-out latency: {_percentiles(latencies)}; "
              f"received {len(latencies)}/{len(keys)}")
    print(f"  bridge CPU: {100 * (cpu1 - cpu0) / (wall1 - wall0):.1f} % of one core "
          f"(user+system over {wall1 - wall0:.1f} s; os.cpu_count() = {os.cpu_count()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

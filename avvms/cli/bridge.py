"""`avvms bridge`: MAVLink (any URL) -> Zenoh key space of docs/interfaces.md §5, optionally mirrored to ROS 2 CDR.

Also the entry for a companion computer running the bridge alone. Prints `avvms bridge: MAVLink in URL; ...`
on stdout once the Zenoh session is open and the MAVLink input bound.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from pathlib import Path

from avvms.cli.flags import add_flags
from avvms.launcher import BRIDGE_READY

log = logging.getLogger("mav_bridge.bridge")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_flags(parser, "mavlink", "zenoh-config", "zenoh-listen", "zenoh-connect", "instance", "log-dir")
    parser.add_argument("--namespace", default="", metavar="NS",
                        help="key prefix for fleets: keys become NS/avvms/<sysid>/... (default: none)")
    parser.add_argument("--heartbeat-timeout", type=float, default=3.0, metavar="S",
                        help="liveliness of a vehicle ends this long (wall clock) after its last heartbeat")
    parser.add_argument("--status-period", type=float, default=0.5, metavar="S",
                        help="status is published on change and at least this often (default 0.5 s = 2 Hz)")
    parser.add_argument("--ros2", choices=("ros2dds", "rmw_zenoh"), default=None,
                        help="also publish ROS 2 CDR (PoseStamped, Imu, JointState, NavSatFix; ENU/FLU) on the keys "
                             "of zenoh-bridge-ros2dds or rmw_zenoh")
    parser.add_argument("--ros2-domain", type=int, default=0, metavar="N", help="ROS_DOMAIN_ID for --ros2 rmw_zenoh")
    parser.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))


def _setup_logging(level: str, log_dir: str | None) -> None:
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if log_dir:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(Path(log_dir) / "bridge.log"))
    logging.basicConfig(level=level.upper(), handlers=handlers, force=True,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def main(args: argparse.Namespace) -> int:
    _setup_logging(args.log_level, args.log_dir)
    from pymavlink import mavutil

    from mav_bridge import dialect, links, zenoh_config
    from mav_bridge.keys import KeySpace
    from mav_bridge.zenoh_bridge import ZenohBridge, run

    try:
        url = links.instance_url(args.mavlink, args.instance)
        keys = KeySpace(args.namespace)
        config = zenoh_config.build_config(args.zenoh_config, args.zenoh_listen, args.zenoh_connect, mode="peer",
                                           default_listen=[zenoh_config.default_endpoint(args.instance)],
                                           default_extra=zenoh_config.PUBLISHER_DROP_WAIT)
        if args.heartbeat_timeout <= 0 or args.status_period <= 0:
            raise ValueError("--heartbeat-timeout and --status-period must be > 0")
    except ValueError as exc:
        print(f"avvms bridge: error: {exc}", file=sys.stderr)
        return 2
    module = dialect.use_in_mavutil()
    try:
        session = zenoh_config.open_session(config)
    except ValueError as exc:
        print(f"avvms bridge: error: {exc}", file=sys.stderr)
        return 2
    try:
        connection = mavutil.mavlink_connection(url.mavutil_device(), robust_parsing=True)
    except OSError as exc:
        session.close()
        print(f"avvms bridge: error: MAVLink input {url}: {exc}", file=sys.stderr)
        return 2
    egress = None
    if args.ros2:
        from mav_bridge.ros2 import Ros2Egress

        egress = Ros2Egress(session, args.ros2, namespace=args.namespace, domain=args.ros2_domain)
    bridge = ZenohBridge(session, keys, module.enums, heartbeat_timeout_s=args.heartbeat_timeout,
                         status_period_s=args.status_period, egress=egress)
    stop = threading.Event()

    def on_signal(*_: object) -> None:  # first signal: clean stop; second: give up (e.g. blocked on a full pipe)
        if stop.is_set():
            raise SystemExit(1)
        stop.set()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    print(f"{BRIDGE_READY} {url}; Zenoh {zenoh_config.describe(config)}; keys {keys.everything()}"
          + (f"; ROS 2 egress {args.ros2}" if args.ros2 else ""), flush=True)
    try:
        run(connection, bridge, stop)
    finally:
        bridge.close()
        session.close()
        connection.close()
        counts = dict(bridge.counts)
        log.info("stopped: %s", ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "nothing received")
        logging.shutdown()
    return 0


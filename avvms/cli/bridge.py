"""`avvms bridge`: MAVLink (any URL) -> Zenoh key space of docs/interfaces.md §5, optionally mirrored to ROS 2 CDR.

Also the entry for a companion computer running the bridge alone. Prints `avvms bridge: MAVLink in URL (...)`
on stdout once the Zenoh session is open and the MAVLink input socket bound. The input admits only the vehicle's
frames (source binding, `--trust-sysid`, `--signing-key`: docs/zenoh.md §4.1).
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
    parser.add_argument("--vehicle-source", default=None, metavar="HOST:PORT",
                        help="accept MAVLink only from this UDP source (default: bind to the source of the first "
                             "vehicle heartbeat heard)")
    parser.add_argument("--trust-sysid", type=int, default=None, metavar="N",
                        help="accept only frames of system id N (and bind only to its heartbeat)")
    parser.add_argument("--source-timeout", type=float, default=5.0, metavar="S",
                        help="release an automatic source binding after S s without vehicle heartbeat (default 5)")
    parser.add_argument("--signing-key", default=None, metavar="FILE",
                        help="accept only frames signed with this MAVLink 2 key: the vehicle's "
                             "mavlink-signing-key.bin (32-byte key + 8-byte timestamp) or 64 hex characters")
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
    from mav_bridge.vehicle_input import VehicleInput, parse_source, read_signing_key
    from mav_bridge.zenoh_bridge import ZenohBridge, run

    try:
        url = links.instance_url(args.mavlink, args.instance)
        keys = KeySpace(args.namespace)
        config = zenoh_config.build_config(args.zenoh_config, args.zenoh_listen, args.zenoh_connect, mode="peer",
                                           default_listen=[zenoh_config.default_endpoint(args.instance)],
                                           default_extra=zenoh_config.PUBLISHER_DROP_WAIT)
        if args.heartbeat_timeout <= 0 or args.status_period <= 0 or args.source_timeout <= 0:
            raise ValueError("--heartbeat-timeout, --status-period and --source-timeout must be > 0")
        if args.trust_sysid is not None and not 1 <= args.trust_sysid <= 255:
            raise ValueError(f"--trust-sysid {args.trust_sysid}: a MAVLink system id is 1..255")
        vehicle_source = parse_source(args.vehicle_source) if args.vehicle_source else None
        signing_key = read_signing_key(args.signing_key) if args.signing_key else None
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
    try:
        vehicle_input = VehicleInput(connection, vehicle_source=vehicle_source, trust_sysid=args.trust_sysid,
                                     release_after_s=args.source_timeout, signing_key=signing_key)
    except ValueError as exc:
        connection.close()
        session.close()
        print(f"avvms bridge: error: {exc}", file=sys.stderr)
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
    admits = ("signed frames" if signing_key else "frames") + (
        f" of sysid {args.trust_sysid}" if args.trust_sysid is not None else "")
    source = args.vehicle_source or ("the first vehicle heartbeat's source" if vehicle_input.datagrams
                                     else "the TCP peer")
    print(f"{BRIDGE_READY} {url} ({admits} from {source}); Zenoh {zenoh_config.describe(config)}; "
          f"keys {keys.everything()}; input status {bridge.input_key}"
          + (f"; ROS 2 egress {args.ros2}" if args.ros2 else ""), flush=True)
    try:
        run(vehicle_input, bridge, stop)
    finally:
        bridge.close()
        session.close()
        connection.close()
        counts = ", ".join(f"{k} {v}" for k, v in sorted(bridge.counts.items())) or "nothing received"
        dropped = ", ".join(f"{k} {v}" for k, v in sorted(vehicle_input.dropped.items())) or "none"
        log.info("stopped: %s; dropped: %s", counts, dropped)
        logging.shutdown()
    return 0


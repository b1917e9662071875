"""`avvms telemetry`: live table of the avvms Zenoh streams (rate, age, latest value), or JSON lines."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from avvms.cli.flags import add_flags


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_flags(parser, "zenoh-config", "zenoh-listen", "zenoh-connect", "instance")
    parser.add_argument("--namespace", default="", metavar="NS", help="key prefix the bridge uses (default: none)")
    parser.add_argument("--key", default=None, metavar="EXPR",
                        help="key expression to subscribe (default: [NS/]avvms/*/* , the named streams; "
                             "'avvms/**' adds mavlink/<MSGNAME>)")
    parser.add_argument("--json", action="store_true", help="one JSON line per sample on stdout instead of the table")
    parser.add_argument("--record", default=None, metavar="FILE", help="also append every sample as a JSON line")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="exit after S seconds")


def main(args: argparse.Namespace) -> int:
    from mav_bridge import telemetry, zenoh_config
    from mav_bridge.keys import ALIVE, KeySpace

    try:
        keys = KeySpace(args.namespace)
        # A peer that listens on a free loopback port: gossip then meshes it with every bridge of a fleet.
        config = zenoh_config.build_config(args.zenoh_config, args.zenoh_listen, args.zenoh_connect, mode="peer",
                                           default_listen=["tcp/127.0.0.1:0"],
                                           default_connect=[zenoh_config.default_endpoint(args.instance)])
        session = zenoh_config.open_session(config)
    except ValueError as exc:
        print(f"avvms telemetry: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(*_: object) -> None:  # raise, not just flag: a write blocked on a full stdout pipe must end too
        stop.set()
        raise SystemExit(0)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    key_expr = args.key or f"{keys.base}/*/*"
    print(f"avvms telemetry: {key_expr} via Zenoh {zenoh_config.describe(config)}", file=sys.stderr, flush=True)
    record = open(args.record, "a") if args.record else None  # noqa: SIM115 (closed below)
    try:
        telemetry.run(session, key_expr, f"{keys.base}/*/{ALIVE}", json_out=sys.stdout if args.json else None,
                      record=record, table_out=None if args.json else sys.stdout, stop=stop,
                      duration_s=args.duration, clear_screen=sys.stdout.isatty())
    except (BrokenPipeError, SystemExit):  # `avvms telemetry --json | head`; SIGINT / SIGTERM
        pass
    finally:
        if record is not None:
            record.close()
        session.close()
    return 0


"""`avvms router`: a Zenoh router as a Python session (the `zenohd` binary is not on PyPI), e.g. with the TLS,
user/password and ACL set-up of examples/zenoh/router.json5 (docs/zenoh.md §4).

Prints `avvms router: Zenoh ...` on stdout once the session is open; runs until SIGINT / SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from avvms.cli.flags import add_flags

ROUTER_READY = "avvms router: Zenoh"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_flags(parser, "zenoh-config", "zenoh-listen", "zenoh-connect", "instance")


def main(args: argparse.Namespace) -> int:
    from mav_bridge import zenoh_config

    try:
        config = zenoh_config.build_config(args.zenoh_config, args.zenoh_listen, args.zenoh_connect, mode="router",
                                           default_listen=[zenoh_config.default_endpoint(args.instance)])
        session = zenoh_config.open_session(config)
    except ValueError as exc:
        print(f"avvms router: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(f"{ROUTER_READY} {zenoh_config.describe(config)}", flush=True)
    try:
        while not stop.wait(1.0):
            pass
    finally:
        session.close()
    return 0

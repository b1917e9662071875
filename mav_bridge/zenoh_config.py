"""Zenoh session configuration for the bridge and the telemetry tools (docs/zenoh.md §1, §2, §4).

Precedence: a JSON5 file (`--zenoh-config`) or else `$ZENOH_CONFIG` (router, client, TLS, user/password and ACL
set-ups live there), else a loopback default; `--zenoh-listen` / `--zenoh-connect` then replace the endpoint lists.
Multicast scouting is off in the default: everything is explicit endpoints.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping, Sequence

import zenoh

log = logging.getLogger(__name__)

DEFAULT_PORT = 7447
DEFAULT_HOST = "127.0.0.1"
# How long a put with CongestionControl.DROP may wait for a free batch before dropping (Zenoh default 1000 us).
# On a busy 2-core machine the TX thread can be descheduled for 100 ms and more: with 1 or 20 ms, a 250 Hz stream
# then lost blocks of samples with the loopback link idle (measured). Once a drop happened Zenoh drops at once
# until the queue drains, so a long wait costs one stall per real congestion episode, not one per sample.
PUBLISHER_DROP_WAIT = {"transport/link/tx/queue/congestion_control/drop/wait_before_drop": "250000"}


def default_endpoint(instance: int = 0) -> str:
    """The bridge's default listen endpoint, `tcp/127.0.0.1:7447` + instance."""
    return f"tcp/{DEFAULT_HOST}:{DEFAULT_PORT + instance}"


def build_config(config_file: str | None = None, listen: Sequence[str] | None = None,
                 connect: Sequence[str] | None = None, *, mode: str = "peer",
                 default_listen: Sequence[str] = (), default_connect: Sequence[str] = (),
                 default_extra: Mapping[str, str] | None = None) -> zenoh.Config:
    """A Zenoh config; raises ValueError naming the bad file, variable or endpoint.

    `mode`, `default_listen`, `default_connect` and `default_extra` (key -> JSON5 value) only shape the built-in
    default (no file, no $ZENOH_CONFIG);
    `listen` / `connect` (from the flags) override the endpoints of any config.
    """
    try:
        if config_file:
            config = zenoh.Config.from_file(config_file)
        elif os.environ.get("ZENOH_CONFIG"):
            config = zenoh.Config.from_env()
        else:
            config = zenoh.Config()
            config.insert_json5("mode", json.dumps(mode))
            config.insert_json5("listen/endpoints", json.dumps(list(default_listen)))
            config.insert_json5("connect/endpoints", json.dumps(list(default_connect)))
            config.insert_json5("scouting/multicast/enabled", "false")
            for key, value in (default_extra or {}).items():
                config.insert_json5(key, value)
    except zenoh.ZError as exc:
        source = config_file or f"$ZENOH_CONFIG={os.environ.get('ZENOH_CONFIG')}"
        raise ValueError(f"Zenoh configuration {source}: {exc}") from None
    for name, endpoints in (("listen", listen), ("connect", connect)):
        if endpoints is not None:
            try:
                config.insert_json5(f"{name}/endpoints", json.dumps(list(endpoints)))
            except zenoh.ZError as exc:
                raise ValueError(f"--zenoh-{name} {list(endpoints)}: {exc}") from None
    return config


def describe(config: zenoh.Config) -> str:
    """One line naming the mode and endpoints of a config, for start-up banners."""
    def get(key: str) -> str:
        try:
            return config.get_json(key)
        except zenoh.ZError:
            return "?"
    return f"mode {get('mode')} listen {get('listen/endpoints')} connect {get('connect/endpoints')}"


def open_session(config: zenoh.Config) -> zenoh.Session:
    """`zenoh.open`, turning its error (e.g. a client whose router is down) into a ValueError with the set-up."""
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        raise ValueError(f"cannot open Zenoh session ({describe(config)}): {exc}") from None

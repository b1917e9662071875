"""The shared flags of docs/interfaces.md §2: same names, defaults and meaning in every subcommand."""

from __future__ import annotations

import argparse

from autopilot.estimation.factory import ESTIMATOR_KINDS
from autopilot.vehicle.domains import DOMAIN_KEYS, Domain
from autopilot.vehicle.worlds import DEFAULT_WORLD
from avvms.launcher import CPU_LAYOUTS
from mav_bridge import links
from mav_bridge.defaults import DEFAULT_HOME


def _home(text: str) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--home {text!r}: expected LAT,LON,ALT") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"--home {text!r}: latitude or longitude out of range")
    return lat, lon, alt


def _speed(text: str) -> float:
    value = float(text)
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"--speed {text!r}: must be a finite number >= 0 (0 = free-run)")
    return value


_FLAGS: dict[str, tuple[tuple, dict]] = {
    "hil": (("--hil",), dict(default=links.DEFAULT_HIL, metavar="URL", help="HIL link (sitl listens)")),
    "gcs": (("--gcs",), dict(default=links.DEFAULT_GCS, metavar="URL", help="GCS MAVLink endpoint")),
    "api": (("--api",), dict(default=links.DEFAULT_API, metavar="URL", help="API (MAVSDK) MAVLink endpoint")),
    "bridge-out": (("--bridge-out",), dict(default=links.DEFAULT_BRIDGE_OUT, metavar="URL",
                                           help="MAVLink endpoint feeding mav_bridge")),
    "mavlink-out": (("--mavlink-out",), dict(action="append", default=[], metavar="URL",
                                             help="additional MAVLink endpoint (repeatable)")),
    "mavlink": (("--mavlink",), dict(default=links.DEFAULT_BRIDGE_IN, metavar="URL", help="bridge's MAVLink input")),
    "zenoh-config": (("--zenoh-config",), dict(default=None, metavar="FILE", help="Zenoh JSON5 configuration")),
    "zenoh-listen": (("--zenoh-listen",), dict(action="append", default=None, metavar="EP",
                                               help="Zenoh listen endpoint (default tcp/127.0.0.1:7447)")),
    "zenoh-connect": (("--zenoh-connect",), dict(action="append", default=None, metavar="EP",
                                                 help="Zenoh endpoint to connect to")),
    "sysid": (("--sysid",), dict(type=int, default=1, help="MAVLink system id (default 1; +instance)")),
    "instance": (("--instance",), dict(type=int, default=0, help="instance number: offsets every port and the sysid")),
    "seed": (("--seed",), dict(type=int, default=1, help="plant randomness seed")),
    "speed": (("--speed",), dict(type=_speed, default=1.0, help="pacing: 1 = real time, 0 = free-run")),
    "domain": (("--domain",), dict(choices=DOMAIN_KEYS, default=Domain.DRIVE.key, help="initial domain")),
    "world": (("--world",), dict(default=DEFAULT_WORLD, help="world name")),
    "vehicle": (("--vehicle",), dict(default=None, metavar="FILE", help="vehicle description TOML")),
    "params": (("--params",), dict(default=None, metavar="FILE", help="parameter file")),
    "home": (("--home",), dict(type=_home, default=DEFAULT_HOME, metavar="LAT,LON,ALT",
                               help="geodetic origin of the world NED frame")),
    "estimator": (("--estimator",), dict(choices=ESTIMATOR_KINDS, default="ekf",
                                         help="state estimator: ekf fuses the HIL sensors; truth reads the plant's "
                                              "ground truth, sent only by `avvms sitl --truth-link` (sim and "
                                              "scenarios start the plant so) (default: %(default)s)")),
    "log-dir": (("--log-dir",), dict(default=None, metavar="DIR", help="where logs and the .tlog go")),
    "cpu-layout": (("--cpu-layout",), dict(choices=CPU_LAYOUTS, default="shared",
                                           help="where each vehicle's plant and autopilot run: shared = both on "
                                                "one CPU (vehicle i on the i-th; they alternate in lockstep), "
                                                "split = a CPU each, spinning on the lockstep link (fastest; needs "
                                                "two free CPUs per vehicle), free = unpinned (default: shared)")),
}


def add_flags(parser: argparse.ArgumentParser, *names: str) -> None:
    """Add the named shared flags (keys of docs/interfaces.md §2, e.g. "hil", "seed", "log-dir")."""
    for name in names:
        flag_args, kwargs = _FLAGS[name]
        parser.add_argument(*flag_args, **kwargs)

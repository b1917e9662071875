"""`avvms` command line: one entry point, one module per subcommand (imported only when used).

Each subcommand module exposes `add_arguments(parser)` and `main(args) -> int`.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("avvms.sim", "launch sitl + autopilot + bridge (a fleet with --instances N), print endpoints, supervise"),
    "sitl": ("sitl.cli", "run the SITL plant (HIL TCP server, clock master)"),
    "autopilot": ("autopilot.cli", "run the autopilot (HIL client, controller, ground-station MAVLink)"),
    "scenario": ("autopilot.scenarios.cli", "run a scripted scenario end to end (report.json, CSV, plots)"),
    "bridge": ("mav_bridge.bridge_cli", "MAVLink -> Zenoh telemetry bridge (avvms/<sysid>/**)"),
    "telemetry": ("mav_bridge.telemetry_cli", "Zenoh subscriber: live table of the avvms streams, --json, --record"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="avvms", description="AVVMS amphibious vehicle-manipulator stack")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        module = importlib.import_module(module_name)
        module.add_arguments(sp)
        sp.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args._module.main(args) or 0)


if __name__ == "__main__":
    sys.exit(main())

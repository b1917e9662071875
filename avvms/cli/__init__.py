"""`avvms` command line: one entry point, one module per subcommand (`avvms.cli.<name>`).

Each subcommand module exposes `add_arguments(parser)` and `main(args) -> int`; it turns the parsed flags into
the package's own configuration dataclass and calls a plain constructor. argparse lives only here.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("avvms.cli.sim",
            "launch sitl + autopilot + bridge (a fleet with --instances N), print endpoints, supervise"),
    "sitl": ("avvms.cli.sitl", "run the SITL plant (HIL TCP server, clock master)"),
    "autopilot": ("avvms.cli.autopilot", "run the autopilot (HIL client, controller, ground-station MAVLink)"),
    "scenario": ("avvms.cli.scenario", "run a scripted scenario end to end (report.json, CSV, plots)"),
    "campaign": ("avvms.cli.campaign", "run a scenario for many seeds x controllers, locally or on Ray"),
    "bridge": ("avvms.cli.bridge", "MAVLink -> Zenoh telemetry bridge (avvms/<sysid>/**)"),
    "router": ("avvms.cli.router", "Zenoh router (TLS, user/password, ACL from --zenoh-config; no zenohd needed)"),
    "telemetry": ("avvms.cli.telemetry", "Zenoh subscriber: live table of the avvms streams, --json, --record"),
    "kernels": ("avvms.cli.kernels", "compile the numba kernels now (first run after an install: ~1 min)"),
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The `avvms` parser. With `command` (a name of `SUBCOMMANDS`) only that subcommand's module is imported and
    its arguments added (the others keep their name and help): every module imports its package for its defaults,
    and a plant or an autopilot importing all of them paid 0.3-0.4 s of CPU at each start."""
    parser = argparse.ArgumentParser(prog="avvms", description="AVVMS amphibious vehicle-manipulator stack")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if command is None or name == command:
            module = importlib.import_module(module_name)
            module.add_arguments(sp)
            sp.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = next((a for a in argv if not a.startswith("-")), None)  # the parser's only positional
    args = build_parser(command if command in SUBCOMMANDS else None).parse_args(argv)
    return int(args._module.main(args) or 0)

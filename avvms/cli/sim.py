"""`avvms sim`: the whole stack — sitl, autopilot and bridge as supervised child processes.

Each flag goes to the process it belongs to (docs/interfaces.md §2). A child that dies is named, the others are
stopped and the exit status is non-zero; SIGINT / SIGTERM stop every child in stages (bridges, autopilots, plants:
`avvms.launcher.ProcessGroup.stop`; logs flushed by the children's own SIGTERM handlers) and the exit status is 0
when every child exited 0 (docs/crash_safety.md §4). `--estimator` goes to every autopilot; `truth` also starts
every plant with `--truth-link`. `--instances N` runs a fleet: instance i offsets every port by i, its sysid is
sysid + i (so its Zenoh keys are avvms/<sysid + i>/...), and bridge i > 0 joins bridge 0's Zenoh peer, so one
subscriber on the first endpoint sees the whole fleet. `--scenario NAME` runs that scenario and exits with
its report instead. `--param NAME=VALUE` (repeatable, checked before anything starts) goes to every autopilot.
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from autopilot.control.kinds import CONTROLLER_KINDS
from avvms.cli.flags import add_flags
from avvms.launcher import ProcessGroup, VehicleLaunch, place_vehicle, start_vehicle
from avvms.param_overrides import add_param_flag, autopilot_param_args, check_run_params, params_of
from mav_bridge.links import instance_url

DEFAULT_ZENOH_LISTEN = "tcp/127.0.0.1:7447"
_ENDPOINT_PORT = re.compile(r":(\d+)(?=$|[?#])")  # the port of a Zenoh locator, e.g. tcp/127.0.0.1:7447?iface=lo

STOP_TIMEOUT_S, STOP_TIMEOUT_PER_VEHICLE_S = 5.0, 2.0
"""How long each stop stage waits after its SIGTERM before it SIGKILLs (s): a stage's children stop at once and
share the CPUs, so a fleet gets more (10 vehicles on 2 busy cores: 5 s was too short for the autopilots)."""

SITL_FLAGS = ("seed", "speed", "domain", "world", "vehicle", "home")
AUTOPILOT_FLAGS = ("domain", "world", "vehicle", "params", "home", "sysid")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_flags(parser, "hil", "gcs", "api", "bridge-out", "mavlink-out", "zenoh-config", "zenoh-listen",
              "zenoh-connect", "sysid", "seed", "speed", "domain", "world", "vehicle", "params", "home", "estimator",
              "log-dir", "cpu-layout")
    parser.add_argument("--instances", type=int, default=1, help="number of vehicles (fleet), default 1")
    parser.add_argument("--controller", choices=CONTROLLER_KINDS, default="smc", help="dynamic controller")
    parser.add_argument("--control-rate", type=float, default=None, metavar="HZ",
                        help="lockstep control rate of sitl and autopilot (default theirs, 125 Hz)")
    parser.add_argument("--current", default=None, metavar="N,E,D", help="water current for the plant (m/s, NED)")
    parser.add_argument("--wind", default=None, metavar="N,E,D", help="wind for the plant (m/s, NED)")
    parser.add_argument("--no-bridge", action="store_true", help="do not start the Zenoh bridge")
    parser.add_argument("--scenario", default=None, metavar="NAME", help="run a scenario and exit with its report")
    parser.add_argument("--out", default=None, metavar="DIR", help="scenario output directory (with --scenario)")
    add_param_flag(parser, "in every autopilot (and for --scenario's run)")


def _flag_args(args: argparse.Namespace, names: tuple[str, ...]) -> list[str]:
    out: list[str] = []
    for name in names:
        value = getattr(args, name.replace("-", "_"))
        if value is None:
            continue
        if name == "home":
            value = ",".join(str(v) for v in value)
        out += [f"--{name}", str(value)]
    return out


def zenoh_endpoint(endpoint: str, instance: int) -> str:
    """A Zenoh endpoint with its port offset by `instance` (port 0, "any free port", stays 0)."""
    match = _ENDPOINT_PORT.search(endpoint)
    if match is None or instance == 0 or int(match.group(1)) == 0:
        return endpoint
    return f"{endpoint[:match.start(1)]}{int(match.group(1)) + instance}{endpoint[match.end(1):]}"


def zenoh_listen(args: argparse.Namespace, i: int) -> list[str] | None:
    """Bridge i's listen endpoints: the flags' (default tcp/127.0.0.1:7447), every port + i; None with a config
    file and no flag (the file decides)."""
    if args.zenoh_listen:
        return [zenoh_endpoint(ep, i) for ep in args.zenoh_listen]
    return None if args.zenoh_config else [zenoh_endpoint(DEFAULT_ZENOH_LISTEN, i)]


def vehicle_launch(args: argparse.Namespace, i: int, run_dir: Path) -> VehicleLaunch:
    """Vehicle i of the fleet: each flag to the process it belongs to; logs in <run_dir>/vehicle<i>."""
    rate = () if args.control_rate is None else ("--control-rate", str(args.control_rate))
    sitl = [*rate, *_flag_args(args, SITL_FLAGS)]
    for name in ("current", "wind"):
        if getattr(args, name):
            sitl.append(f"--{name}={getattr(args, name)}")  # '=' so that a leading minus parses
    autopilot = ["--controller", args.controller, *rate, *_flag_args(args, AUTOPILOT_FLAGS),
                 *autopilot_param_args(params_of(args.param))]
    for url in args.mavlink_out:
        autopilot += ["--mavlink-out", url]
    bridge: list[str] | None = None
    if not args.no_bridge:
        bridge = ["--mavlink", args.bridge_out.replace("udpout://", "udpin://", 1)]
        if args.zenoh_config:
            bridge += ["--zenoh-config", args.zenoh_config]
        for ep in zenoh_listen(args, i) or ():
            bridge += ["--zenoh-listen", ep]
        connect = list(args.zenoh_connect or ())
        first = zenoh_listen(args, 0)
        if i > 0 and first:  # the fleet meshes through bridge 0 (gossip then connects the peers directly)
            connect.append(first[0].replace("0.0.0.0", "127.0.0.1", 1))
        for ep in connect:
            bridge += ["--zenoh-connect", ep]
    return VehicleLaunch(run_dir / f"vehicle{i}", hil=args.hil, instance=i, gcs=args.gcs, api=args.api,
                         bridge_out=args.bridge_out, sitl_args=tuple(sitl), autopilot_args=tuple(autopilot),
                         bridge_args=None if bridge is None else tuple(bridge), suffix=str(i),
                         estimator=args.estimator, placement=place_vehicle(i, args.cpu_layout, args.instances))


def _endpoints(args: argparse.Namespace, i: int) -> list[str]:
    gcs, api = instance_url(args.gcs, i), instance_url(args.api, i)
    lines = [f"vehicle {i}: sysid {args.sysid + i}, estimator {args.estimator}",
             f"  HIL (plant)     {instance_url(args.hil, i)}",
             f"  GCS (QGC/MAVProxy)  udp {gcs.host}:{gcs.port}   e.g. mavproxy.py --master=udpin:{gcs.host}:{gcs.port}",
             f"  API (MAVSDK)    udpin://{api.host}:{api.port}   e.g. System().connect('udpin://{api.host}:{api.port}')"]
    if not args.no_bridge:
        listen = zenoh_listen(args, i)
        where = " ".join(listen) if listen else f"as in {args.zenoh_config}"
        hint = f"e.g. avvms telemetry --zenoh-connect {listen[0].replace('0.0.0.0', '127.0.0.1', 1)}" if listen else ""
        lines.append(f"  Zenoh           {where}   keys avvms/{args.sysid + i}/**   {hint}".rstrip())
    return lines


def _run_scenario(args: argparse.Namespace) -> int:
    """`avvms scenario run NAME` with the sim's controller, estimator, seed, speed (the sim's default 1 becomes
    free-run) and --out; parsed by the scenario command's own parser, so its defaults (e.g. the mission file) apply."""
    from avvms.cli import scenario as scenario_cli

    parser = argparse.ArgumentParser(prog="avvms sim --scenario")
    scenario_cli.add_arguments(parser)
    speed = args.speed if args.speed != 1.0 else 0.0
    ns = parser.parse_args(["run", args.scenario, "--controller", args.controller, "--estimator", args.estimator,
                            "--seed", str(args.seed), "--speed", str(speed), "--out", args.out or "scenario-out",
                            "--cpu-layout", args.cpu_layout, *autopilot_param_args(params_of(args.param))])
    return scenario_cli.main(ns)


def main(args: argparse.Namespace) -> int:
    if args.scenario:
        return _run_scenario(args)
    if args.instances < 1:
        print("avvms sim: --instances must be >= 1", file=sys.stderr)
        return 2
    try:
        place_vehicle(0, args.cpu_layout, args.instances)
        check_run_params(params_of(args.param))  # CTRL_TYPE: the sim's --controller decides
    except ValueError as exc:  # e.g. a split layout without two CPUs per vehicle, CTRL_TYPE in --param
        print(f"avvms sim: {exc}", file=sys.stderr)
        return 2
    run_dir = Path(args.log_dir or Path("runs") / datetime.now(UTC).strftime("%Y%m%d-%H%M%S"))
    stopping = {"signal": None}

    def _stop(signum, _frame):
        stopping["signal"] = signum

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    with ProcessGroup(run_dir) as group:
        try:
            for i in range(args.instances):
                if stopping["signal"] is not None:  # stopped while starting: leave the with-block, stop the children
                    print(f"avvms sim: signal {stopping['signal']} while starting: stopping", flush=True)
                    return 0
                start_vehicle(group, vehicle_launch(args, i, run_dir))
        except (RuntimeError, TimeoutError) as exc:
            print(f"avvms sim: {exc}", file=sys.stderr)
            return 1
        print(f"avvms sim: running {args.instances} vehicle(s); logs in {run_dir}", flush=True)
        for i in range(args.instances):
            print("\n".join(_endpoints(args, i)), flush=True)
        print("avvms sim: Ctrl-C to stop", flush=True)
        while stopping["signal"] is None:
            dead = group.first_dead()
            if dead is not None:
                print(f"avvms sim: {dead.name} exited with code {dead.process.returncode}; stopping the others\n"
                      f"{group.tail(dead.name)}", file=sys.stderr, flush=True)
                return 1
            time.sleep(0.2)
        print(f"avvms sim: signal {stopping['signal']}: stopping", flush=True)
        codes = group.stop(timeout_s=STOP_TIMEOUT_S + STOP_TIMEOUT_PER_VEHICLE_S * args.instances)
    unclean = {name: code for name, code in codes.items() if code != 0}
    if unclean:
        print(f"avvms sim: children that did not stop cleanly (exit codes): {unclean}", file=sys.stderr, flush=True)
        return 1
    print(f"avvms sim: stopped; all {len(codes)} children exited 0", flush=True)
    return 0

"""`avvms autopilot`: the controller process (connects to the plant's HIL server, serves ground stations).

The flags become an `autopilot.loop.AutopilotConfig` (and, with `--script paper`, the paper's script); `--estimator`
(default ekf) picks the state estimator and `--world` tells it the world (water surface); `--lockstep-spin-us`
sets the HIL client's spin before each blocking receive (`HilClient.spin_s`); `--param NAME=VALUE` (repeatable,
`avvms.param_overrides`) stores a parameter in the parameter file before the autopilot is built, as a PARAM_SET would;
prints `autopilot: connecting to URL ...` on stdout once built.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from autopilot.control.kinds import CONTROLLER_KINDS
from avvms.cli.flags import add_flags
from avvms.launcher import AUTOPILOT_READY
from avvms.param_overrides import add_param_flag, params_of
from mav_bridge.defaults import DEFAULT_CONTROL_RATE_HZ

if TYPE_CHECKING:
    from autopilot.loop import AutopilotConfig

SCRIPTS = ("paper",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_flags(parser, "hil", "gcs", "api", "bridge-out", "mavlink-out", "sysid", "instance", "domain", "world",
              "vehicle", "params", "home", "estimator", "log-dir")
    parser.add_argument("--controller", choices=CONTROLLER_KINDS, default=None,
                        help="dynamic controller (default: the CTRL_TYPE parameter, 0 SMC)")
    parser.add_argument("--mission", default=None, metavar="FILE",
                        help="where the uploaded mission is kept (default: mission.json in --log-dir, else memory)")
    parser.add_argument("--no-gcs", action="store_true", help="no ground-station links (HIL only)")
    parser.add_argument("--control-rate", type=float, default=DEFAULT_CONTROL_RATE_HZ,
                        help="control loop rate (Hz); the plant sets the step, this must match its --control-rate")
    parser.add_argument("--ik", choices=("wpi+exact", "wpi", "qp+exact", "qp"), default="wpi+exact",
                        help="inverse kinematics: weighted pseudo-inverse or OSQP QP, with or without the exact stage")
    parser.add_argument("--script", choices=SCRIPTS, default=None, help="run a scripted scenario sequence")
    parser.add_argument("--record", default=None, metavar="CSV", help="write the per-step time series here")
    parser.add_argument("--exit-when-done", action="store_true", help="exit when the script has finished")
    parser.add_argument("--lockstep-spin-us", type=float, default=0.0, metavar="US",
                        help="poll the HIL socket this long (us) before each blocking receive (for an autopilot on a "
                             "CPU of its own; default 0: block at once)")
    add_param_flag(parser, "in the parameter file (--params, else params.json in --log-dir) before the start")


def params_path(args: argparse.Namespace) -> Path | None:
    """The parameter file: --params, else params.json in --log-dir, else none (parameters in memory)."""
    if args.params:
        return Path(args.params)
    return Path(args.log_dir) / "params.json" if args.log_dir else None


def store_param_flags(args: argparse.Namespace) -> bool:
    """Store the `--param` values in the parameter file before the autopilot reads it (each logged); False (logged)
    when there are values but no file to put them in."""
    params = params_of(args.param)
    if not params:
        return True
    path = params_path(args)
    if path is None:
        logging.error("--param needs a parameter file: give --params FILE or --log-dir DIR")
        return False
    from autopilot.params.store import ParamStore, default_specs

    store = ParamStore(default_specs(), path)
    for name, value in params.items():
        store.set(name, value)  # checked by params_of: stored and persisted
        logging.info("parameter %s = %s (--param, stored in %s)", name, value, path)
    return True


def autopilot_config(args: argparse.Namespace) -> AutopilotConfig:
    """The autopilot's configuration from the parsed flags (instance offsets applied; files default into
    --log-dir; no --controller: the CTRL_TYPE parameter decides)."""
    from autopilot.gcs.dispatcher import default_link_specs
    from autopilot.loop import AutopilotConfig
    from autopilot.modes.navigation import Domain
    from mav_bridge.links import instance_url

    log_dir = Path(args.log_dir) if args.log_dir else None
    params = params_path(args)
    controller = args.controller
    if controller is None:
        from autopilot.params.store import ParamStore, default_specs

        controller = ("smc", "pid")[int(ParamStore(default_specs(), params).get("CTRL_TYPE"))]
    links = [] if args.no_gcs else default_link_specs(args.gcs, args.api, args.bridge_out,
                                                      tuple(args.mavlink_out or ()), args.instance,
                                                      control_rate_hz=args.control_rate)
    mission = Path(args.mission) if args.mission else (log_dir / "mission.json" if log_dir else None)
    return AutopilotConfig(
        hil_url=str(instance_url(args.hil, args.instance)), sysid=args.sysid + args.instance,
        domain=Domain[args.domain.upper()], controller=controller, estimator=args.estimator, world=args.world,
        control_period_s=1.0 / args.control_rate,
        home=args.home, record_path=Path(args.record) if args.record else None, exit_when_done=args.exit_when_done,
        gcs_links=links, params_path=params, mission_path=mission,
        tlog_path=(log_dir / "autopilot.tlog") if log_dir and links else None,
        lockstep_spin_s=args.lockstep_spin_us * 1e-6)


def _setup_logging(log_dir: str | None) -> None:
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if log_dir:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(Path(log_dir) / "autopilot.log"))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s autopilot %(levelname)s %(name)s: %(message)s",
                        handlers=handlers)


def main(args: argparse.Namespace) -> int:
    from autopilot.loop import AutopilotLoop
    from autopilot.vehicle.loader import DescriptionError, load_description

    _setup_logging(args.log_dir)
    try:
        desc = load_description(args.vehicle)
    except (DescriptionError, OSError) as exc:
        logging.error("%s", exc)
        return 2
    if not args.control_rate > 0:
        logging.error("--control-rate must be > 0")
        return 2
    if not args.lockstep_spin_us >= 0:
        logging.error("--lockstep-spin-us must be >= 0")
        return 2
    if not store_param_flags(args):
        return 2
    config = autopilot_config(args)
    script = None
    if args.script == "paper":
        from autopilot.scenarios.paper import PaperScript

        script = PaperScript(desc, ik_method=args.ik, dt_s=config.control_period_s)
    loop = AutopilotLoop(desc, config, script)
    stopping = {"flag": False}

    def _stop(signum, _frame):
        logging.info("signal %d: stopping", signum)
        stopping["flag"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    gcs_text = ", ".join(f"{spec.name} {spec.url}" for spec in config.gcs_links) or "none"
    print(f"{AUTOPILOT_READY} to {config.hil_url} (sysid {config.sysid}, {config.controller}, estimator "
          f"{loop.estimator.name}, world {config.world}); GCS links: {gcs_text}", flush=True)
    loop.run(lambda: stopping["flag"])
    if loop.finished():
        print("autopilot: script finished", flush=True)
    return 0

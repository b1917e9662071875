"""`avvms scenario run NAME`: run a scenario end to end over the real links; writes report.json, CSV, PNGs.

`--estimator` (default ekf) is the autopilot's estimator (truth: the plant runs with --truth-link); the report
names it and scores every error against the plant's truth log. `--param NAME=VALUE` (repeatable) sets an autopilot
parameter for the run (`avvms.param_overrides`: checked before anything starts; recorded in report.json `params`).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from autopilot.control.kinds import CONTROLLER_HELP, CONTROLLER_KINDS
from avvms.campaign.tasks import parse_controllers
from avvms.cli.flags import add_flags
from avvms.param_overrides import add_param_flag, params_of

# the scripted scenarios (avvms.scenarios.specs.SCRIPTED) and the mission file
SCENARIOS = ("paper", "paper-full", "mission")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    run = sub.add_parser("run", help="run a scenario")
    run.add_argument("name", choices=SCENARIOS)
    run.add_argument("--controller", type=_controllers, default="smc", metavar="NAME[,NAME...]",
                     help="controllers flown at the same time, a comma list of: "
                          + "; ".join(f"{k}: {v}" for k, v in CONTROLLER_HELP.items()) + "; or both: smc,pid")
    add_flags(run, "estimator", "cpu-layout")
    run.add_argument("--out", default="scenario-out", metavar="DIR", help="output directory")
    run.add_argument("--seed", type=int, default=1, help="plant randomness seed")
    run.add_argument("--speed", type=float, default=0.0, help="pacing (0 = free-run, the default)")
    run.add_argument("--mission", default="examples/drive_fly_swim.plan", metavar="FILE",
                     help="scenario `mission`: the QGC .plan or WPL 110 file to fly")
    add_param_flag(run, "for the run (a scripted scenario; CTRL_TYPE is --controller's)")
    sub.add_parser("list", help="list the scenarios")


def summary(report: dict) -> str:
    lines = [f"estimator {report['estimator']}; every error against the plant's truth"]
    for name, ctrl in report["controllers"].items():
        energy = f", {ctrl['energy_wh']:.3g} Wh at {ctrl['mean_power_w']:.4g} W" if "energy_wh" in ctrl else ""
        lines.append(f"{name}: {ctrl['sim_s']:.1f} s sim in {ctrl['wall_s']:.1f} s wall "
                     f"(x{ctrl['real_time_factor']:.1f}){energy}")
        for phase, m in ctrl["phases"].items():
            parts = [f"{k}={v:.4g}" for k, v in m.items() if k.endswith(("_max_m", "_max_deg", "energy_wh"))]
            lines.append(f"  {phase:5s} " + " ".join(parts))
    return "\n".join(lines)


def _controllers(text: str) -> list[str]:
    """`--controller`: a comma list of `CONTROLLER_KINDS` (order kept), or "both" = smc,pid."""
    try:
        return parse_controllers("smc,pid" if text == "both" else text, CONTROLLER_KINDS)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc


def _run_mission(args: argparse.Namespace) -> int:
    """`avvms scenario run mission --mission FILE [--controller C --out DIR --speed X --seed N]`."""
    from autopilot.mission.plan_files import PlanFileError
    from avvms.scenarios.mission import run_mission

    try:
        report = run_mission(args.mission, args.out, args.controller, speed=args.speed, seed=args.seed,
                             estimator=args.estimator, progress=lambda text: print(text, flush=True))
    except (OSError, PlanFileError, RuntimeError, TimeoutError, ValueError) as exc:
        print(f"scenario mission failed: {exc}", file=sys.stderr)
        return 1
    for name, ctrl in report["controllers"].items():
        print(f"{name}: mission complete, {len(ctrl['reached'])}/{report['items']} items in {ctrl['sim_s']:.1f} s sim "
              f"({ctrl['wall_s']:.1f} s wall), final domain {ctrl['final_domain']}")
    print(summary(report))
    print(json.dumps({"report": f"{args.out}/report.json"}))
    return 0


def main(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s scenario %(levelname)s: %(message)s")
    if args.action == "list":
        print("\n".join(SCENARIOS))
        return 0
    if args.name == "mission":
        if args.param:
            print("scenario mission: --param is for the scripted scenarios (a mission's parameters travel in its "
                  "file or over MAVLink)", file=sys.stderr)
            return 2
        return _run_mission(args)
    from avvms.scenarios.runner import run_scenario
    from avvms.scenarios.specs import SCRIPTED

    try:
        report = run_scenario(SCRIPTED[args.name], args.controller, args.out, seed=args.seed,
                              speed=args.speed, progress=lambda text: print(text, flush=True), estimator=args.estimator,
                              cpu_layout=args.cpu_layout, params=params_of(args.param))
    except (RuntimeError, TimeoutError, ValueError) as exc:
        print(f"scenario {args.name} failed: {exc}", file=sys.stderr)
        return 1
    print(summary(report))
    print(json.dumps({"report": f"{args.out}/report.json"}))
    return 0

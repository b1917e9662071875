"""`avvms campaign run SCENARIO --seeds 1-100 --controller smc,pid`: a robustness campaign, every (seed,
controller) run the real processes over the real links as `avvms scenario run` (with the `--param` autopilot
parameters, if any); on a local pool of worker
processes (`--workers N`, default the CPU count) or as Ray tasks (`--ray auto|HOST:PORT`). Writes per-run results,
campaign.json, campaign.csv and plots into `--out` (docs/campaign.md). Exit code 0 when every run finished, 1 when
a run failed (recorded with its reason), 2 on a usage error or no Ray cluster at `--ray`.

`avvms campaign table DIR` prints the comparison table of a finished campaign (DIR/campaign.json) as Markdown,
the README's table. `avvms campaign run-one TASK_JSON RESULT_JSON` is one run as the local pool's worker process
runs it.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from avvms.cli.flags import add_flags
from avvms.param_overrides import add_param_flag, check_run_params, params_of


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from avvms.campaign.executors import available_cpus

    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    run = sub.add_parser("run", help="run a campaign")
    run.add_argument("scenario", help="a scripted scenario (`avvms scenario list`; the campaign flies `paper`)")
    run.add_argument("--seeds", default="1-30", help="plant seeds: a list of integers and ranges, e.g. 1-30 or "
                                                     "1,4,7-9 (default %(default)s)")
    run.add_argument("--controller", default="smc,pid", help="comma list of controllers (default %(default)s)")
    add_flags(run, "estimator")
    run.add_argument("--pin-cpu", action=argparse.BooleanOptionalAction, default=True,
                     help="local pool with no more workers than CPUs: worker i and its run's plant and autopilot on "
                          "the i-th CPU (the shared CPU layout of `avvms scenario run`; default: on)")
    run.add_argument("--out", default="campaign-out", metavar="DIR", help="output directory")
    run.add_argument("--workers", type=int, default=len(available_cpus()),
                     help="local pool: runs at a time (default: the CPU count, %(default)s)")
    run.add_argument("--ray", default=None, metavar="auto|HOST:PORT",
                     help="run each run as a Ray task on this cluster instead of the local pool")
    run.add_argument("--resume", action="store_true", help="keep the ok results in --out, rerun the others")
    run.add_argument("--duration", type=float, default=None, metavar="S",
                     help="fly only the first S s of vehicle time; score the phases completed by then")
    run.add_argument("--timeout", type=float, default=900.0, metavar="S", help="wall-time bound of one flight")
    run.add_argument("--run-plots", action="store_true", help="also write each run's own plots")
    add_param_flag(run, "for every run (CTRL_TYPE is --controller's; recorded in campaign.json `params`)")
    table = sub.add_parser("table", help="print a campaign's comparison table (Markdown)")
    table.add_argument("campaign", type=Path, metavar="DIR", help="a campaign's --out directory (or its campaign.json)")
    one = sub.add_parser("run-one", help="one run (the local pool's worker process)")
    one.add_argument("task", type=Path, help="the RunTask as JSON")
    one.add_argument("result", type=Path, help="where the result JSON goes (written atomically)")


def _run_one(args: argparse.Namespace) -> int:
    from avvms.campaign.tasks import RunTask
    from avvms.campaign.worker import execute, write_json_atomic

    result = execute(RunTask(**json.loads(args.task.read_text())))
    write_json_atomic(args.result, result)
    return 0


def _table(args: argparse.Namespace) -> int:
    from avvms.campaign.table import markdown_table

    path = args.campaign / "campaign.json" if args.campaign.is_dir() else args.campaign
    try:
        campaign = json.loads(path.read_text())
        print(markdown_table(campaign), end="")
    except (OSError, ValueError, KeyError) as exc:
        print(f"campaign: {path}: not a campaign.json ({exc.__class__.__name__}: {exc})", file=sys.stderr)
        return 2
    return 0


def main(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s campaign %(levelname)s: %(message)s")
    if args.action == "run-one":
        return _run_one(args)
    if args.action == "table":
        return _table(args)
    from autopilot.control.gains import CONTROLLER_KINDS
    from avvms.campaign.executors import LocalPool, RayExecutor
    from avvms.campaign.runner import CampaignConfig, run_campaign
    from avvms.campaign.tasks import parse_controllers, parse_seeds
    from avvms.scenarios.specs import SCRIPTED

    try:
        if args.scenario not in SCRIPTED:
            raise ValueError(f"scenario {args.scenario!r}: a campaign flies one of {', '.join(SCRIPTED)}")
        if args.duration is not None and not args.duration > 0:
            raise ValueError("--duration must be > 0")
        config = CampaignConfig(args.scenario, parse_seeds(args.seeds), parse_controllers(args.controller,
                                                                                          CONTROLLER_KINDS),
                                Path(args.out), estimator=args.estimator, duration_s=args.duration,
                                timeout_wall_s=args.timeout, resume=args.resume, pin_cpu=args.pin_cpu,
                                run_plots=args.run_plots, params=check_run_params(params_of(args.param)))
        executor = RayExecutor(args.ray) if args.ray else LocalPool(args.workers)
    except ValueError as exc:
        print(f"campaign: {exc}", file=sys.stderr)
        return 2
    try:
        campaign = run_campaign(config, executor)
    except ConnectionError as exc:  # no Ray cluster at --ray
        print(f"campaign: {exc}", file=sys.stderr)
        return 2
    for name, s in campaign["summary"].items():
        print(f"{name}: {s['ok']}/{s['runs']} runs ok, success rate {s['success_rate']:.0%} (paper bounds)")
    print(json.dumps({"campaign": str(Path(args.out) / "campaign.json"), "csv": str(Path(args.out) / "campaign.csv")}))
    return 0 if all(s["failed"] == 0 for s in campaign["summary"].values()) else 1

"""`python -m avvms.bench`: every stage of a control period and the full stack's real-time factor, in one run.

Prints, with the machine and library versions: per stage (plant per domain, sensors + encode, HIL link alone,
HIL decode, estimator, guidance, IK, control, allocation, GCS, the autopilot's whole water step) median and p99
µs; the bare pinocchio cost of one force evaluation and the plant's ratio to it (Plant.step / (evaluations per
step × bare cost)); the real-time factor of the paper mission over the real HIL link, SMC and PID each alone
(report.json `real_time_factor`); with `--fleet`, the fleet scaling of `avvms.bench.fleet`. The parts are the
benchmark modules of this package (docs/performance.md). A script, not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

AUTOPILOT_ROWS = (  # (label, key in avvms.bench.autopilot's stages)
    ("HIL decode (autopilot)", "hil_decode"),
    ("estimator (EKF)", "estimate"),
    ("guidance: water end-effector sample", "guidance water sample"),
    ("guidance: air path reference", "guidance air reference"),
    ("IK wpi+exact", "ik wpi+exact"),
    ("control: SMC water", "smc water (full 12 DOF)"),
    ("control: SMC air", "smc air (vehicle, arm locked)"),
    ("control: PID water", "pid water"),
    ("allocation swim", "allocation swim"),
    ("allocation fly", "allocation fly"),
    ("allocation swim, energy bevels", "allocation swim, energy bevels"),
    ("allocation fly, energy bevels", "allocation fly, energy bevels"),
    ("bevel optimiser outer step, swim", "bevel optimiser outer step swim"),
    ("bevel optimiser outer step, fly", "bevel optimiser outer step fly"),
    ("in {phase}: GCS server", "in {phase}: gcs server"),
    ("in {phase}: loop overhead", "in {phase}: loop overhead"),
    ("autopilot step, {phase}", "autopilot step [{phase}]"),
)


def _us(samples_s: np.ndarray) -> tuple[float, float]:
    us = np.asarray(samples_s) * 1e6
    return float(np.median(us)), float(np.percentile(us, 99))


def autopilot_stages(calls: int, seed: int, phase: str, max_sim_s: float) -> dict:
    """The stage figures of `avvms.bench.autopilot` (in process, no HIL run; the whole step timed in `phase` of the
    in-process paper run), from its BENCH_JSON line."""
    from avvms.bench import autopilot

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        autopilot.main(["--calls", str(calls), "--seed", str(seed), "--no-scenario", "--step-phase", phase,
                        "--max-sim-s", str(max_sim_s)])
    line = next(x for x in out.getvalue().splitlines() if x.startswith("BENCH_JSON "))
    return json.loads(line[len("BENCH_JSON "):])["stages"]


def paper_real_time_factors(seed: int) -> dict[str, float]:
    """report.json `real_time_factor` of the paper mission over the HIL link, each controller alone, in each CPU
    layout that fits this machine (`avvms.launcher.place_vehicle`); keys "<controller> <layout>"."""
    from autopilot.control.kinds import CONTROLLER_KINDS
    from avvms.launcher import place_vehicle
    from avvms.scenarios.runner import run_scenario
    from avvms.scenarios.specs import PAPER

    layouts = ["shared"]
    try:
        place_vehicle(0, "split")
        layouts.append("split")
    except ValueError:  # one CPU: no split layout here
        pass
    rtf = {}
    for layout in layouts:
        for controller in CONTROLLER_KINDS:
            with tempfile.TemporaryDirectory(prefix="avvms-bench-") as tmp:
                report = run_scenario(PAPER, [controller], Path(tmp), seed=seed, progress=lambda _m: None,
                                      cpu_layout=layout, plots=False)
            rtf[f"{controller} {layout}"] = float(report["controllers"][controller]["real_time_factor"])
    return rtf


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m avvms.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=1500, help="calls per autopilot stage")
    parser.add_argument("--steps", type=int, default=400, help="plant steps per domain")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-scenario", action="store_true", help="skip the paper mission runs")
    parser.add_argument("--step-phase", default="water", help="phase of the autopilot's whole-step figure")
    parser.add_argument("--max-sim-s", type=float, default=400.0, help="end of the in-process paper run (vehicle s)")
    parser.add_argument("--fleet", action="store_true", help="also measure 1, 2 and 4 vehicles at once")
    args = parser.parse_args(argv)
    from avvms.bench.autopilot import header
    from avvms.bench.floor import bare_cost_s
    from avvms.bench.gcs import step_cost_us
    from avvms.bench.sitl import bench_link, plant_costs

    head = header()
    print("AVVMS benchmark  " + "  ".join(f"{k} {v}" for k, v in head.items()), flush=True)
    bare = bare_cost_s()
    rows: list[tuple[str, float, float, str]] = []
    for domain, cost in plant_costs(args.steps, args.seed).items():
        med, p99 = _us(cost["step"])
        ratio = med * 1e-6 / (cost["evaluations"] * bare)
        rows.append((f"plant step, {domain}", med, p99,
                     f"{cost['evaluations']:.1f} evaluations/step; {ratio:.0f}x the bare pinocchio cost"))
        if domain == "swim":
            rows.append(("sensors + encode", *_us(cost["sense"]), "after a swim step"))
    stages = autopilot_stages(args.calls, args.seed, args.step_phase, args.max_sim_s)
    for label, key in AUTOPILOT_ROWS:
        label, key = label.format(phase=args.step_phase), key.format(phase=args.step_phase)
        if key in stages:
            rows.append((label, stages[key]["median_us"], stages[key]["p99_us"], stages[key].get("note", "")[:60]))
    gcs = step_cost_us(3000, bridge_at_control_rate=True)
    rows.append(("GcsServer.step, 3 links", float(np.median(gcs)), float(np.percentile(gcs, 99)),
                 "bridge link at the control rate, as `avvms sim` runs it"))
    print(f"bare pinocchio per force evaluation (fk + jacobians + crba + rnea): {bare * 1e6:.1f} us median")
    width = max(len(r[0]) for r in rows) + 2
    print(f"{'stage':{width}s}  {'median_us':>10s}  {'p99_us':>10s}  note")
    for label, med, p99, note in rows:
        print(f"{label:{width}s}  {med:10.1f}  {p99:10.1f}  {note}")
    print("HIL link alone (stand-in plant without physics; real sensors, codec, server, TCP and HilClient):")
    bench_link(2000)
    figures = {"header": head, "bare_us": bare * 1e6, "stages": {r[0]: {"median_us": r[1], "p99_us": r[2]}
                                                               for r in rows}}
    if not args.no_scenario:
        rtf = paper_real_time_factors(args.seed)
        figures["paper_real_time_factor"] = rtf
        print("paper mission over the HIL link, each controller alone (report.json real_time_factor, controller "
              "and CPU layout): " + ", ".join(f"{k} {v:.2f}" for k, v in rtf.items()))
    if args.fleet:
        from avvms.bench.fleet import main as fleet_main

        fleet_main([])
    print("BENCH_JSON " + json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())

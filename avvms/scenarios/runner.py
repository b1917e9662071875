"""Run a scripted scenario end to end: the real `avvms sitl` and `avvms autopilot` processes over the real HIL
link (started by `avvms.launcher.start_vehicle`), until the autopilot's script has finished.

Each controller gets its own run directory (logs, the autopilot's time-series CSV, the plant's truth log
truth.csv, plots); `report.json` gathers them, every error scored against the plant's truth (docs/paper.md §4)
and the estimator named. `params` (autopilot parameters, `avvms.param_overrides`) are checked before anything
starts, given to every autopilot with `--param` and recorded in report.json `params`.

A shortened run (`duration_s`, vehicle seconds on the plant's clock): the processes are stopped once the
autopilot's time series has passed that time, both logs are cut there (so the scores do not depend on when the
stop landed) and only the phases flown to their end are scored (`avvms.scenarios.report.controller_report`).
"""

from __future__ import annotations

import json
import logging
import signal
import subprocess
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from avvms.launcher import Child, ProcessGroup, VehicleLaunch, place_vehicle, start_vehicle
from avvms.param_overrides import autopilot_param_args, check_run_params
from avvms.scenarios.plots import write_plots
from avvms.scenarios.report import (
    DRAWN_FACTORS_KEY,
    PLANT_SETTINGS_KEY,
    controller_report,
    plant_draw,
    scored_series,
)

log = logging.getLogger(__name__)

STOP_TIMEOUT_WALL_S = 10.0  # a shortened run's autopilot has this long to flush and exit after SIGTERM


@dataclass(frozen=True)
class ScenarioSpec:
    """What a scenario runs: plant flags, autopilot flags, a bound on its vehicle-time length."""

    name: str
    sitl_args: tuple[str, ...]
    autopilot_args: tuple[str, ...]
    timeout_wall_s: float = 900.0
    notes: dict = field(default_factory=dict)


@dataclass
class _Flight:
    """One controller's running sitl + autopilot pair."""

    controller: str
    group: ProcessGroup
    autopilot: Child
    csv_path: Path


def fly_controllers(spec: ScenarioSpec, controllers: list[str], out_dir: Path, seed: int, speed: float,
                    progress: Callable[[str], None] = print, estimator: str = "ekf",
                    cpu_layout: str = "shared", duration_s: float | None = None,
                    params: dict[str, int | float] | None = None) -> dict[str, float]:
    """Run `spec` with every controller at the same time (one sitl + autopilot pair each, started one after the
    other from this thread, watched together) until each script has finished; returns each run's wall time (s).
    A pair steps in lockstep and keeps about one core busy, so two pairs on two cores take the wall time of one;
    each run is seeded and stepped by its plant, so its results do not depend on the other. `cpu_layout` places
    each pair (`place_vehicle`; ValueError before anything starts if the layout does not fit). With `duration_s`
    a run ends once its time series has passed that vehicle time (s). `params` (checked, `check_run_params`) go to every
    autopilot. Logs, time series and the plant's truth log land in `out_dir/<controller>`."""
    walls: dict[str, float] = {}
    placements = [place_vehicle(i, cpu_layout, len(controllers)) for i in range(len(controllers))]
    with ExitStack() as stack:
        flights = []
        for controller, placement in zip(controllers, placements, strict=True):
            run_dir = out_dir / controller
            csv_path = run_dir / "timeseries.csv"
            launch = VehicleLaunch(run_dir, sitl_args=("--seed", str(seed), "--speed", str(speed), *spec.sitl_args),
                                   autopilot_args=("--controller", controller, "--record", str(csv_path),
                                                   "--exit-when-done", *spec.autopilot_args,
                                                   *autopilot_param_args(params or {})),
                                   wait_autopilot=False, estimator=estimator,
                                   placement=placement)
            group = stack.enter_context(ProcessGroup(run_dir))
            flights.append(_Flight(controller, group, start_vehicle(group, launch).autopilot, csv_path))
        last = 0.0
        while len(walls) < len(flights):
            now = time.monotonic()
            for f in flights:
                if f.controller not in walls:
                    _check(spec, f, now, walls, duration_s)
            if now - last > 5.0:
                last = now
                for f in flights:
                    if f.controller not in walls:
                        progress(f"{spec.name}/{f.controller}: {_last_phase(f.csv_path)} "
                                 f"({now - f.autopilot.started_s:.0f} s wall)")
            time.sleep(0.2)
    return walls


def _check(spec: ScenarioSpec, f: _Flight, now: float, walls: dict[str, float], duration_s: float | None) -> None:
    """Record a finished run's wall time (and stop its plant; a shortened run: once its series has passed
    `duration_s`); raise if a process died or the run is too long."""
    code = f.autopilot.process.poll()
    if code is None and duration_s is not None and _last_row(f.csv_path)[0] > duration_s:
        f.autopilot.process.send_signal(signal.SIGTERM)  # the autopilot flushes its series and exits 0
        try:
            code = f.autopilot.process.wait(STOP_TIMEOUT_WALL_S)
        except subprocess.TimeoutExpired:
            raise TimeoutError(f"{spec.name}/{f.controller}: autopilot not stopped {STOP_TIMEOUT_WALL_S} s after "
                               "SIGTERM") from None
    if code is not None:
        if code != 0:
            raise RuntimeError(f"{f.controller}: autopilot exited with {code}:\n{f.group.tail('autopilot')}")
        walls[f.controller] = now - f.autopilot.started_s
        f.group.stop()
        return
    dead = f.group.first_dead()
    if dead is not None and dead.name != "autopilot":
        raise RuntimeError(f"{f.controller}: {dead.name} died (exit {dead.process.returncode}):\n"
                           f"{f.group.tail(dead.name)}")
    if now - f.autopilot.started_s > spec.timeout_wall_s:
        raise TimeoutError(f"{spec.name}/{f.controller}: not finished after {spec.timeout_wall_s} s")


def score_controller(out_dir: Path, controller: str, wall_s: float, duration_s: float | None = None,
                     plots: bool = True) -> dict:
    """The report section of a finished run: scored against the plant's truth log (cut at `duration_s`, vehicle
    seconds, if given), plots written unless `plots` is False."""
    run_dir = out_dir / controller
    series, counts = scored_series(run_dir, run_dir / "timeseries.csv", duration_s)
    if plots:
        write_plots(series, run_dir, controller)
    return controller_report(series, counts, wall_s, duration_s)


def _last_row(csv_path: Path) -> tuple[float, str]:
    """Vehicle time (s) and phase of the last row the autopilot has written (-inf, '' before the first)."""
    try:
        with open(csv_path, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 2000))
            line = f.read().decode(errors="replace").strip().splitlines()[-1].split(",")
        return float(line[0]), line[1]
    except (OSError, IndexError, ValueError):
        return float("-inf"), ""


def _last_phase(csv_path: Path) -> str:
    t, phase = _last_row(csv_path)
    return f"t = {t:.1f} s, phase {phase or '-'}" if t > float("-inf") else "starting"


def run_scenario(spec: ScenarioSpec, controllers: list[str], out_dir: str | Path, seed: int = 1,
                 speed: float = 0.0, progress: Callable[[str], None] = print, estimator: str = "ekf",
                 cpu_layout: str = "shared", duration_s: float | None = None, plots: bool = True,
                 params: dict[str, float] | None = None) -> dict:
    """Run every controller with `estimator` and the autopilot parameters `params` (at the same time:
    `fly_controllers`; shortened to `duration_s` vehicle seconds if given), score each against the plant's truth
    (with plots unless `plots` is False), write `<out_dir>/report.json` and return the report. A bad parameter, or
    CTRL_TYPE (the controllers are `controllers`), is a ValueError before anything starts."""
    checked = check_run_params(params or {})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = {"scenario": spec.name, "seed": seed, "estimator": estimator, "params": checked, "notes": spec.notes,
              "controllers": {}}
    if duration_s is not None:
        report["run_duration_s"] = duration_s
    walls = fly_controllers(spec, controllers, out, seed, speed, progress, estimator, cpu_layout, duration_s,
                            checked)
    draw = plant_draw(out / controllers[0])  # one seed: every controller's plant drew the same
    if draw is not None:
        report[DRAWN_FACTORS_KEY] = draw.pop("factors")
        report[PLANT_SETTINGS_KEY] = draw
    for controller in controllers:
        report["controllers"][controller] = score_controller(out, controller, walls[controller], duration_s, plots)
        (out / "report.json").write_text(json.dumps(report, indent=2))
    return report

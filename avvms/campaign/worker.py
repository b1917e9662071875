"""One campaign run in this process: `execute(task)` flies the task's scenario with its controller and seed through
the real processes (`avvms.scenarios.runner.run_scenario`: the plant and the autopilot are child processes of
this one) and returns the run's result (docs/campaign.md §2): status ok or failed with its reason, wall time,
host, worker process id, every figure of the run's report.json and the plant's drawn factors when reported."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import socket
import time
from pathlib import Path

from avvms.campaign.tasks import RunTask

log = logging.getLogger(__name__)

STATUS_OK = "ok"
STATUS_FAILED = "failed"
REASON_CHARS = 4000  # a failure reason keeps the last this many characters (the child's log tail)
TOTAL_PREFIX = "total"  # figures of the whole run (not of one phase): "total.<figure>"
TOTAL_FIGURES = ("energy_wh", "mean_power_w")  # report.json controller keys the figures carry as "total.<key>"


def flatten(tree: dict, prefix: str = "") -> dict[str, float]:
    """The numbers of a nested dict under dotted keys ("land.vehicle_pos_err_max_m"); a list's items under their
    index, a one-item list under its own name ("body_mass", "link_mass.0"); other leaves are dropped."""
    out: dict[str, float] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, list):
            value = {"": value[0]} if len(value) == 1 else dict(enumerate(value))
            out |= {k.rstrip("."): v for k, v in flatten(value, f"{name}.").items()}
        elif isinstance(value, dict):
            out |= flatten(value, f"{name}.")
        elif isinstance(value, int | float) and not isinstance(value, bool):
            out[name] = float(value)
    return out


def base_result(task: RunTask) -> dict:
    """The fields every result has: the task's settings, where it ran, status failed until it succeeds."""
    return {"key": task.key, **task.settings(), "status": STATUS_FAILED, "reason": None, "wall_s": None,
            "host": socket.gethostname(), "worker_pid": os.getpid(), "run_dir": task.run_dir}


def failed_result(task: RunTask, reason: str, wall_s: float | None = None, **where) -> dict:
    """A failed run's result (`where`: host / worker_pid of the process that ran it, if not this one)."""
    return base_result(task) | {"reason": reason[-REASON_CHARS:], "wall_s": wall_s} | where


def result_of_report(task: RunTask, report: dict, wall_s: float) -> dict:
    """An ok run's result from its report.json: the phase figures under "phase.figure" keys and the whole run's
    energy and mean power under `TOTAL_FIGURES` ("total.energy_wh", when the report has them), the run's own numbers
    (simulated time, real-time factor, truth join), the phases scored and the drawn factors (None if absent)."""
    from avvms.scenarios.report import DRAWN_FACTORS_KEY

    section = report["controllers"][task.controller]
    factors = report.get(DRAWN_FACTORS_KEY)
    return base_result(task) | {
        "status": STATUS_OK, "wall_s": wall_s, "sim_s": section["sim_s"],
        "real_time_factor": section["real_time_factor"], "truth_join": section["truth_join"],
        "phases_scored": list(section["phases"]),
        "figures": flatten(section["phases"]) | flatten({k: section[k] for k in TOTAL_FIGURES if k in section},
                                                        f"{TOTAL_PREFIX}."),
        "factors": flatten(factors) if isinstance(factors, dict) else None}


def execute(task: RunTask) -> dict:
    """Fly `task` here and return its result; a failure (a process died, a timeout, a scoring error) is returned as a
    failed result with its reason, never raised."""
    from avvms.scenarios.runner import run_scenario
    from avvms.scenarios.specs import SCRIPTED

    t0 = time.monotonic()
    try:
        spec = dataclasses.replace(SCRIPTED[task.scenario], timeout_wall_s=task.timeout_wall_s)
        report = run_scenario(spec, [task.controller], task.run_dir, seed=task.seed, progress=log.info,
                              estimator=task.estimator, cpu_layout="shared" if task.pin_cpu else "free",
                              duration_s=task.duration_s, plots=task.plots, params=task.params)
    except Exception as exc:  # noqa: BLE001 - every failure of a run is recorded, none stops the campaign
        return failed_result(task, f"{type(exc).__name__}: {exc}", time.monotonic() - t0)
    return result_of_report(task, report, time.monotonic() - t0)


def write_atomic(path: Path, text: str) -> None:
    """Write `text` to `path` through a temporary file and os.replace: a reader sees the old or the new file, never
    a torn one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_json_atomic(path: Path, data: dict) -> None:
    """`write_atomic` of `data` as indented JSON."""
    write_atomic(path, json.dumps(data, indent=2))

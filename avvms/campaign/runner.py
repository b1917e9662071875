"""`run_campaign`: every (seed, controller) run of a scenario on an executor, each result written atomically to
`<out>/results/<controller>-seed<N>.json` as its run ends, then `campaign.json`, `campaign.csv` and the plots
(docs/campaign.md). `resume` keeps the results of an earlier campaign in `out` that are ok and were flown with
the same settings, and reruns the others."""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

from avvms.campaign.aggregate import campaign_summary, csv_text, run_success
from avvms.campaign.plots import write_campaign_plots
from avvms.campaign.progress import Progress
from avvms.campaign.tasks import SETTING_DEFAULTS, RunTask
from avvms.campaign.worker import STATUS_OK, write_atomic, write_json_atomic
from avvms.scenarios.report import DRAWN_FACTORS_KEY, PAPER_BOUNDS

log = logging.getLogger(__name__)

RESULTS_DIR = "results"
RUNS_DIR = "runs"


@dataclass(frozen=True)
class CampaignConfig:
    """A campaign: `scenario` for every seed x controller with `estimator` and the autopilot parameters `params`
    (checked, `avvms.param_overrides.check_params`), cut at `duration_s` vehicle seconds (None: the whole scenario),
    each flight bounded by `timeout_wall_s`; outputs under `out_dir`."""

    scenario: str
    seeds: list[int]
    controllers: list[str]
    out_dir: Path
    estimator: str = "ekf"
    duration_s: float | None = None
    timeout_wall_s: float = 900.0
    resume: bool = False
    pin_cpu: bool = True
    run_plots: bool = False
    params: dict[str, int | float] = field(default_factory=dict)

    def tasks(self) -> list[RunTask]:
        """The runs, controller-major within each seed (seed 1 of every controller first)."""
        return [RunTask(self.scenario, seed, c, self.estimator, self.duration_s, self.timeout_wall_s,
                        str((self.out_dir / RUNS_DIR / c / f"seed{seed}").resolve()), self.pin_cpu, self.run_plots,
                        dict(self.params))
                for seed in self.seeds for c in self.controllers]


def result_path(out_dir: Path, task: RunTask) -> Path:
    return out_dir / RESULTS_DIR / f"{task.key}.json"


def _reusable(path: Path, task: RunTask) -> dict | None:
    """The earlier result at `path` if it is ok and was flown with `task`'s settings."""
    try:
        result = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    same = all(result.get(k, SETTING_DEFAULTS.get(k)) == v for k, v in task.settings().items())
    return result if same and result.get("status") == STATUS_OK else None


def run_campaign(config: CampaignConfig, executor) -> dict:
    """Run the campaign on `executor` (`LocalPool` or `RayExecutor`); returns campaign.json's content."""
    out = config.out_dir
    out.mkdir(parents=True, exist_ok=True)
    tasks = config.tasks()
    results: dict[str, dict] = {}
    if config.resume:
        for task in tasks:
            earlier = _reusable(result_path(out, task), task)
            if earlier is not None:
                results[task.key] = earlier
    todo = [t for t in tasks if t.key not in results]
    log.info("campaign %s: %d runs, %d done earlier, %d to run on %s", config.scenario, len(tasks), len(results),
             len(todo), executor.name)
    progress = Progress(len(tasks), skipped=len(results))
    t0 = time.monotonic()
    try:
        for result in executor.run(todo):
            result["executor"] = executor.name
            write_json_atomic(result_path(out, _task_of(todo, result["key"])), result)
            results[result["key"]] = result
            progress.update(result)
    finally:
        progress.close()
    ordered = [results[t.key] for t in tasks]
    campaign = {"executor": executor.name, **executor.describe(), "scenario": config.scenario,
                "seeds": config.seeds, "controllers": config.controllers, "estimator": config.estimator,
                "params": config.params,
                "duration_s": config.duration_s, "timeout_wall_s": config.timeout_wall_s,
                "wall_s": time.monotonic() - t0, "bounds": PAPER_BOUNDS, "factors_key": DRAWN_FACTORS_KEY,
                "summary": campaign_summary(ordered, config.controllers),
                "runs": [r | {"success": run_success(r)} for r in ordered]}
    write_json_atomic(out / "campaign.json", campaign)
    write_atomic(out / "campaign.csv", csv_text(ordered))
    write_campaign_plots(ordered, config.controllers, out)
    return campaign


def _task_of(tasks: list[RunTask], key: str) -> RunTask:
    return next(t for t in tasks if t.key == key)

"""A campaign's results gathered (docs/campaign.md §4): per controller and figure the median, 95th percentile
and worst (largest) value over the runs that finished, and the success rate against the paper's bounds
(`avvms.scenarios.report.PAPER_BOUNDS`, docs/paper.md §2) over every run, a failed run counting as a failure;
`campaign.csv` has one row per run."""

from __future__ import annotations

import csv
import io

import numpy as np

from avvms.campaign.worker import STATUS_OK
from avvms.scenarios.report import PAPER_BOUNDS

CSV_RUN_COLUMNS = ("key", "seed", "controller", "estimator", "status", "success", "wall_s", "sim_s", "host",
                   "worker_pid", "reason")
FACTOR_PREFIX = "factor."  # a CSV column of a drawn factor


def bounds_of(phases: list[str]) -> dict[str, float]:
    """The paper's bounds as "phase.figure" -> bound for the phases scored."""
    return {f"{ph}.{fig}": bound for ph in phases for fig, bound in PAPER_BOUNDS.get(ph, {}).items()}


def run_success(result: dict) -> bool:
    """Whether a run finished and every paper bound of the phases it scored holds."""
    if result["status"] != STATUS_OK:
        return False
    figures = result["figures"]
    return all(figures[fig] <= bound for fig, bound in bounds_of(result["phases_scored"]).items())


def figure_stats(values: list[float]) -> dict[str, float]:
    """Median, 95th percentile (linear interpolation) and worst (largest) of a figure's values."""
    v = np.asarray(values, dtype=float)
    return {"n": int(v.size), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "worst": float(np.max(v))}


def controller_summary(results: list[dict]) -> dict:
    """One controller's statistics over its runs' results."""
    ok = [r for r in results if r["status"] == STATUS_OK]
    names = sorted({name for r in ok for name in r["figures"]})
    bounds = bounds_of(sorted({ph for r in ok for ph in r["phases_scored"]}))
    figures = {}
    for name in names:
        stats = figure_stats([r["figures"][name] for r in ok if name in r["figures"]])
        if name in bounds:
            stats |= {"bound": bounds[name],
                      "success_rate": sum(r["figures"].get(name, np.inf) <= bounds[name] for r in ok) / len(results)}
        figures[name] = stats
    return {"runs": len(results), "ok": len(ok), "failed": len(results) - len(ok),
            "success_rate": sum(run_success(r) for r in results) / len(results) if results else 0.0,
            "figures": figures}


def campaign_summary(results: list[dict], controllers: list[str]) -> dict[str, dict]:
    """Per controller (in `controllers` order) its `controller_summary`."""
    return {c: controller_summary([r for r in results if r["controller"] == c]) for c in controllers}


def csv_text(results: list[dict]) -> str:
    """One row per run: the run's columns, every figure ("phase.figure") and every drawn factor ("factor.name")."""
    figures = sorted({name for r in results for name in r.get("figures") or {}})
    factors = sorted({name for r in results for name in r.get("factors") or {}})
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow([*CSV_RUN_COLUMNS, *figures, *(FACTOR_PREFIX + f for f in factors)])
    for r in results:
        row = {**r, "success": int(run_success(r)), "reason": (r.get("reason") or "").strip().splitlines()[:1]}
        row["reason"] = row["reason"][0] if row["reason"] else ""
        writer.writerow([row.get(c, "") if row.get(c) is not None else "" for c in CSV_RUN_COLUMNS]
                        + [(r.get("figures") or {}).get(f, "") for f in figures]
                        + [(r.get("factors") or {}).get(f, "") for f in factors])
    return out.getvalue()


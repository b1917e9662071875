"""The README's comparison table from a campaign (`avvms campaign table DIR`, docs/campaign.md §5): per phase
the max and RMS tracking errors against the plant's truth, effort, time at a thrust bound and chattering, each
cell the median / 95th percentile over the controller's finished runs, then the runs within every paper bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avvms.campaign.worker import TOTAL_PREFIX


@dataclass(frozen=True)
class Row:
    """One table row: a report figure of a phase (report.json key), how to print it, the paper's bound if any."""

    phase: str
    label: str
    figure: str
    unit: str  # "m" (printed in mm below 1 m), "deg", "N", "N m", "N/s", "N m/s", "%", "Wh", "W"

    @property
    def key(self) -> str:
        return f"{self.phase}.{self.figure}"


ERROR_ROWS = (
    Row("land", "vehicle position, max", "vehicle_pos_err_max_m", "m"),
    Row("land", "vehicle position, RMS", "vehicle_pos_err_rms_m", "m"),
    Row("land", "vehicle heading, max", "vehicle_att_err_max_deg", "deg"),
    Row("land", "vehicle heading, RMS", "vehicle_att_err_rms_deg", "deg"),
    Row("air", "vehicle position, max", "vehicle_pos_err_max_m", "m"),
    Row("air", "vehicle position, RMS", "vehicle_pos_err_rms_m", "m"),
    Row("air", "vehicle attitude, max", "vehicle_att_err_max_deg", "deg"),
    Row("air", "vehicle attitude, RMS", "vehicle_att_err_rms_deg", "deg"),
    Row("water", "end-effector position, max", "ee_pos_err_max_m", "m"),
    Row("water", "end-effector position, RMS", "ee_pos_err_rms_m", "m"),
    Row("water", "end-effector attitude, max", "ee_att_err_max_deg", "deg"),
    Row("water", "end-effector attitude, RMS", "ee_att_err_rms_deg", "deg"),
    Row("water", "joints, max", "joint_err_max_deg", "deg"),
    Row("water", "joints, RMS", "joint_err_rms_deg", "deg"),
    Row("water", "vehicle position, max", "vehicle_pos_err_max_m", "m"),
)
EFFORT_ROWS = tuple(
    row for phase in ("land", "air", "water") for row in (
        Row(phase, "force command, RMS", "effort_force_rms_n", "N"),
        Row(phase, "force command, peak", "effort_force_peak_n", "N"),
        Row(phase, "joint torque, RMS", "effort_joint_rms_n_m", "N m"),
        Row(phase, "steps with a unit at its thrust bound", "saturation_frac", "%"),
        Row(phase, "chattering: thrust total variation", "chatter_thrust_n_s", "N/s"),
        Row(phase, "chattering: joint-torque total variation", "chatter_joint_n_m_s", "N m/s"),
        Row(phase, "battery energy (plant)", "energy_wh", "Wh"),
        Row(phase, "mean electrical power (plant)", "mean_power_w", "W"),
    )
) + (Row(TOTAL_PREFIX, "battery energy (plant), whole run", "energy_wh", "Wh"),
     Row(TOTAL_PREFIX, "mean electrical power (plant), whole run", "mean_power_w", "W"))


def format_value(value: float, unit: str) -> str:
    """A figure with three significant digits in the row's unit (m below 1 m as mm)."""
    if not math.isfinite(value):
        return str(value)
    if unit == "m":
        return f"{value * 1e3:.3g} mm" if abs(value) < 1.0 else f"{value:.3g} m"
    if unit == "deg":
        return f"{value:.3g}°"
    if unit == "%":
        return f"{value * 100:.3g} %"
    return f"{value:.3g} {unit}"


def format_bound(row: Row, bounds: dict) -> str:
    bound = bounds.get(row.phase, {}).get(row.figure)
    return "" if bound is None else format_value(bound, row.unit)


def _cell(summary: dict, row: Row) -> str:
    stats = summary["figures"].get(row.key)
    if stats is None:
        return "—"
    return f"{format_value(stats['median'], row.unit)} / {format_value(stats['p95'], row.unit)}"


def markdown_table(campaign: dict, rows: tuple[Row, ...] = ERROR_ROWS + EFFORT_ROWS) -> str:
    """The table of `rows` for every controller of a campaign.json (rows no run reports are left out)."""
    controllers = campaign["controllers"]
    summaries = campaign["summary"]
    bounds = campaign.get("bounds", {})
    lines = ["| phase | figure (median / p95 over the runs) | " + " | ".join(controllers) + " | paper's bound |",
             "|---|---|" + "---|" * len(controllers) + "---|"]
    for row in rows:
        if all(row.key not in summaries[c]["figures"] for c in controllers):
            continue
        cells = [_cell(summaries[c], row) for c in controllers]
        lines.append(f"| {row.phase} | {row.label} | " + " | ".join(cells) + f" | {format_bound(row, bounds)} |")
    within = []
    for c in controllers:
        s = summaries[c]
        within.append(f"{round(s['success_rate'] * s['runs'])} / {s['runs']} ({s['success_rate']:.0%})")
    lines.append("| — | runs within every bound | " + " | ".join(within) + " | |")
    return "\n".join(lines) + "\n"

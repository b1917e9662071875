"""Scenario metrics against the plant's truth, per phase (docs/paper.md §4: the join, eqs. 4.1-4.2).

Inputs: the autopilot's time series (autopilot/recorder.py columns: references, commands and its estimate) and
the plant's truth log (`avvms sitl --log-dir DIR` writes DIR/truth.csv, `TRUTH_COLUMNS`). `join_truth` pairs
their rows by exact vehicle time (the step's time_usec) and drops rows without a partner; the joined series
carries the truth in the measured columns (p, quat, q, ee, ee_quat, vel_body) and the estimate under `est_`, and the
truth log's true bevels, pack power and energy under their own names (`TRUTH_EXTRA_COLUMNS`) when it has them.

Tracking errors per phase (docs/interfaces.md §2 report keys, truth vs reference): land — planar vehicle position
(x, y) and heading error (the ground holds z, roll and pitch); air — 3-D vehicle position and the rotation angle
of R^T R_d; water — end-effector position and rotation angle, the largest joint error and the vehicle position
error. Estimation errors per phase (estimate vs truth): position, NED velocity, attitude; in water also joints and
end effector. Max and RMS of each, plus control effort: RMS, peak and 99th percentile of the commanded force,
moment and joint torques, the fraction of the phase's steps with a unit at its thrust bound (air and water), and
chattering as the total variation per second of the unit thrusts and the joint torques (`actuator_metrics`), and
the battery energy and mean electrical power from the plant's truth log (`energy_metrics`, docs/power.md §4): per
phase, for the whole run and for every phase of the series including the transitions (`energy_by_phase_wh`).

A shortened run (`duration_s`: both logs cut at that vehicle time) scores only the phases it flew to their end
(`completed_phases`) and names the others under `phases_not_scored`. `PAPER_BOUNDS` are the paper's reported
error bounds (docs/paper.md §2), the one definition of a successful run.
"""

from __future__ import annotations

import csv
import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from autopilot.allocation.effectiveness import thrust_limits
from autopilot.recorder import COLUMNS
from autopilot.scenarios.paper import SCORED_PHASES
from autopilot.vehicle.angles import euler_of
from autopilot.vehicle.domains import Domain
from autopilot.vehicle.loader import load_description
from sitl.truth_log import BEVEL_COLUMNS as TRUTH_BEVEL_COLUMNS
from sitl.truth_log import ENERGY_COLUMNS as TRUTH_ENERGY_COLUMNS
from sitl.truth_log import MOTION_COLUMNS as TRUTH_MOTION_COLUMNS

log = logging.getLogger(__name__)

# docs/paper.md §2, "reported errors": phase -> report figure -> largest value that meets the paper's bound
PAPER_BOUNDS: dict[str, dict[str, float]] = {
    "land": {"vehicle_pos_err_max_m": 0.05, "vehicle_att_err_max_deg": 2.0},
    "air": {"vehicle_pos_err_max_m": 0.05, "vehicle_att_err_max_deg": 2.0},
    "water": {"ee_pos_err_max_m": 0.15, "ee_att_err_max_deg": 3.0, "joint_err_max_deg": 2.0},
}
SATURATION_TOL = 1e-6  # a unit's thrust within this fraction of its range of a bound counts as saturated
ROLE_OF_DOMAIN = {int(Domain.FLY): "rotor", int(Domain.SWIM): "thruster"}  # units with a thrust bound (not wheels)
DRAWN_FACTORS_KEY = "drawn_factors"  # report.json: the plant's seeded draw (name -> values), when the plant reports it
PLANT_SETTINGS_KEY = "plant_draw"  # report.json: the draw's seed, spreads and the disturbances (current, wind)
TRUTH_COLUMNS = TRUTH_MOTION_COLUMNS  # every truth log has them; the bevel and energy columns came with issue 13
TRUTH_EXTRA_COLUMNS = TRUTH_BEVEL_COLUMNS + TRUTH_ENERGY_COLUMNS
J_PER_WH = 3600.0
# measured recorder block <- truth columns (the joined series' measured columns are the plant's truth)
TRUTH_OF_MEASURED = {"p": ("x", "y", "z"), "quat": ("qx", "qy", "qz", "qw"), "q": tuple(f"q{i}" for i in range(6)),
                     "ee": ("ee_x", "ee_y", "ee_z"), "ee_quat": ("ee_qx", "ee_qy", "ee_qz", "ee_qw"),
                     "vel_body": ("vx", "vy", "vz")}


def _read_csv(path: str | Path, columns: tuple[str, ...] | list[str], text: tuple[str, ...] = ()) -> dict:
    """Columns of a CSV with the header `columns` as float arrays (`text` ones as str); rows of the wrong length
    (a torn last line of a killed writer) or with a cell that is not a number are dropped, counted in the log."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows or tuple(rows[0]) != tuple(columns):
        raise ValueError(f"{path}: unexpected columns")
    numeric = {i for i, name in enumerate(columns) if name not in text}
    body = []
    for row in rows[1:]:
        try:
            if len(row) == len(columns):
                body.append([row[i] if i not in numeric else float(row[i]) for i in range(len(row))])
        except ValueError:
            pass
    if len(body) < len(rows) - 1:
        log.warning("%s: %d unreadable rows dropped (wrong length or not a number)", path, len(rows) - 1 - len(body))
    cols = list(zip(*body, strict=True)) if body else [()] * len(columns)
    return {name: np.array(values) if name in text else np.array(values, dtype=float)
            for name, values in zip(columns, cols, strict=True)}


def load_series(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a recorder CSV as arrays ('phase' as an array of str)."""
    return _read_csv(path, COLUMNS, text=("phase",))


def load_truth(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of the plant's truth log as float arrays: `TRUTH_COLUMNS`, and `TRUTH_EXTRA_COLUMNS` (true bevels,
    pack power and energy) when the log has them (a log written before issue 13 has not)."""
    with open(path, newline="") as f:
        header = tuple(next(csv.reader(f), ()))
    return _read_csv(path, TRUTH_COLUMNS + TRUTH_EXTRA_COLUMNS if header[len(TRUTH_COLUMNS):] else TRUTH_COLUMNS)


@dataclass(frozen=True)
class JoinCounts:
    """Rows of each log, rows joined, and the rows dropped by reason (report key `truth_join`)."""

    autopilot_rows: int
    truth_rows: int
    joined_rows: int
    autopilot_without_truth: int
    truth_not_finite: int
    autopilot_not_finite: int
    duplicate_times: int


def _step_us(t_s: np.ndarray) -> np.ndarray:
    """Vehicle times (s) as integer step stamps (µs): both logs write time_usec / 1e6."""
    return np.rint(t_s * 1e6).astype(np.int64)


def _finite_rows(series: dict[str, np.ndarray], names) -> np.ndarray:
    return np.all(np.column_stack([np.isfinite(series[n]) for n in names]), axis=1)


def join_truth(series: dict[str, np.ndarray], truth: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray],
                                                                                     JoinCounts]:
    """The recorder rows that have a truth row at the same step time, in time order (first row of a repeated
    time kept); measured columns from the truth, the estimate as `est_<column>`. Non-finite rows are dropped."""
    numeric = [c for c in COLUMNS if c != "phase"]
    ap_ok, truth_ok = _finite_rows(series, numeric), _finite_rows(truth, TRUTH_COLUMNS)
    ap_idx, truth_idx = np.flatnonzero(ap_ok), np.flatnonzero(truth_ok)
    ap_t, ap_first = np.unique(_step_us(series["t"][ap_idx]), return_index=True)
    truth_t, truth_first = np.unique(_step_us(truth["t_s"][truth_idx]), return_index=True)
    _, in_ap, in_truth = np.intersect1d(ap_t, truth_t, assume_unique=True, return_indices=True)
    rows, truth_rows = ap_idx[ap_first[in_ap]], truth_idx[truth_first[in_truth]]
    joined = {name: values[rows] for name, values in series.items()}
    for block, truth_names in TRUTH_OF_MEASURED.items():
        for i, truth_name in enumerate(truth_names):
            joined[f"est_{block}{i}"] = joined[f"{block}{i}"]
            joined[f"{block}{i}"] = truth[truth_name][truth_rows]
    for name in TRUTH_EXTRA_COLUMNS:  # the true bevels and the pack's power and energy, under their truth names
        if name in truth:
            joined[name] = truth[name][truth_rows]
    counts = JoinCounts(autopilot_rows=len(series["t"]), truth_rows=len(truth["t_s"]), joined_rows=len(rows),
                        autopilot_without_truth=len(ap_t) - len(rows), truth_not_finite=int(np.sum(~truth_ok)),
                        autopilot_not_finite=int(np.sum(~ap_ok)),
                        duplicate_times=(len(ap_idx) - len(ap_t)) + (len(truth_idx) - len(truth_t)))
    if counts.autopilot_without_truth or counts.truth_not_finite or counts.autopilot_not_finite \
            or counts.duplicate_times:
        log.warning("truth join: %s", counts)
    return joined, counts


def _block(series: dict[str, np.ndarray], prefix: str, n: int, mask: np.ndarray) -> np.ndarray:
    return np.column_stack([series[f"{prefix}{i}"][mask] for i in range(n)])


def rotation_angle_deg(quat_xyzw: np.ndarray, quat_d_xyzw: np.ndarray) -> np.ndarray:
    """Angle (deg) of the relative rotation between two quaternion series (sign-invariant), docs/paper.md (4.2)."""
    dot = np.abs(np.sum(quat_xyzw * quat_d_xyzw, axis=1)) / (
        np.linalg.norm(quat_xyzw, axis=1) * np.linalg.norm(quat_d_xyzw, axis=1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, -1.0, 1.0)))


def yaw_deg(quat_xyzw: np.ndarray) -> np.ndarray:
    """Heading (deg) of body->NED quaternions (n, 4) x, y, z, w."""
    return np.degrees(euler_of(quat_xyzw)[:, 2])


def velocity_ned(quat_xyzw: np.ndarray, vel_body: np.ndarray) -> np.ndarray:
    """NED velocities (n, 3) of body velocities (n, 3, FRD) with body->NED attitudes (n, 4, x, y, z, w)."""
    return Rotation.from_quat(quat_xyzw).apply(vel_body)


def _stats(name: str, err: np.ndarray, unit: str) -> dict[str, float]:
    return {f"{name}_max_{unit}": float(np.max(err)), f"{name}_rms_{unit}": float(np.sqrt(np.mean(err**2)))}


def tracking_metrics(series: dict[str, np.ndarray], phase: str, mask: np.ndarray) -> dict[str, float]:
    """The docs/interfaces.md §2 errors of `phase`: measured columns vs the reference (docs/paper.md §4)."""
    p, p_d = _block(series, "p", 3, mask), _block(series, "p_d", 3, mask)
    quat, quat_d = _block(series, "quat", 4, mask), _block(series, "quat_d", 4, mask)
    out: dict[str, float] = {}
    if phase == "land":  # docs/paper.md (4.1)
        out |= _stats("vehicle_pos_err", np.linalg.norm((p - p_d)[:, :2], axis=1), "m")
        yaw_err = (yaw_deg(quat) - yaw_deg(quat_d) + 180.0) % 360.0 - 180.0
        out |= _stats("vehicle_att_err", np.abs(yaw_err), "deg")
    elif phase == "air":  # docs/paper.md (4.2)
        out |= _stats("vehicle_pos_err", np.linalg.norm(p - p_d, axis=1), "m")
        out |= _stats("vehicle_att_err", rotation_angle_deg(quat, quat_d), "deg")
    else:
        ee, ee_d = _block(series, "ee", 3, mask), _block(series, "ee_d", 3, mask)
        eq, eq_d = _block(series, "ee_quat", 4, mask), _block(series, "ee_quat_d", 4, mask)
        out |= _stats("ee_pos_err", np.linalg.norm(ee - ee_d, axis=1), "m")
        out |= _stats("ee_att_err", rotation_angle_deg(eq, eq_d), "deg")
        q, q_d = _block(series, "q", 6, mask), _block(series, "q_d", 6, mask)
        out |= _stats("joint_err", np.degrees(np.max(np.abs(q - q_d), axis=1)), "deg")
        out |= _stats("vehicle_pos_err", np.linalg.norm(p - p_d, axis=1), "m")
    return out


def estimation_metrics(series: dict[str, np.ndarray], phase: str, mask: np.ndarray) -> dict[str, float]:
    """Estimate (`est_` columns) vs truth in `phase` (docs/paper.md §4): position, NED velocity and attitude
    angle; in water also the largest joint error and the end-effector position and angle."""
    p, p_e = _block(series, "p", 3, mask), _block(series, "est_p", 3, mask)
    quat, quat_e = _block(series, "quat", 4, mask), _block(series, "est_quat", 4, mask)
    v_ned = velocity_ned(quat, _block(series, "vel_body", 3, mask))
    v_ned_e = velocity_ned(quat_e, _block(series, "est_vel_body", 3, mask))
    out = _stats("est_pos_err", np.linalg.norm(p_e - p, axis=1), "m")
    out |= _stats("est_vel_err", np.linalg.norm(v_ned_e - v_ned, axis=1), "m_s")
    out |= _stats("est_att_err", rotation_angle_deg(quat_e, quat), "deg")
    if phase == "water":
        q, q_e = _block(series, "q", 6, mask), _block(series, "est_q", 6, mask)
        out |= _stats("est_joint_err", np.degrees(np.max(np.abs(q_e - q), axis=1)), "deg")
        ee, ee_e = _block(series, "ee", 3, mask), _block(series, "est_ee", 3, mask)
        out |= _stats("est_ee_pos_err", np.linalg.norm(ee_e - ee, axis=1), "m")
        out |= _stats("est_ee_att_err", rotation_angle_deg(_block(series, "est_ee_quat", 4, mask),
                                                           _block(series, "ee_quat", 4, mask)), "deg")
    return out


def control_metrics(series: dict[str, np.ndarray], phase: str, mask: np.ndarray) -> dict[str, float]:
    """What the controller answers for: the same errors with the estimate (`est_` columns) in place of the truth,
    under `ctrl_` keys (docs/paper.md §4). Tracking against truth = control error + estimation error."""
    seen = {**series, **{name[4:]: values for name, values in series.items() if name.startswith("est_")}}
    return {f"ctrl_{key}": value for key, value in tracking_metrics(seen, phase, mask).items()}


def phase_metrics(series: dict[str, np.ndarray], phase: str) -> dict[str, float]:
    """Duration, tracking errors, estimation and control errors (a joined series) and control effort of `phase`."""
    mask = series["phase"] == phase
    if not np.any(mask):
        raise ValueError(f"phase {phase!r} not in the time series")
    out: dict[str, float] = {"duration_s": float(series["t"][mask][-1] - series["t"][mask][0])}
    out |= tracking_metrics(series, phase, mask)
    if "est_p0" in series:
        out |= estimation_metrics(series, phase, mask)
        out |= control_metrics(series, phase, mask)
    return out | actuator_metrics(series, mask) | energy_metrics(series, mask)


def _step_energy(series: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """Per row of a joined series: the pack energy (J) and the vehicle time (s) of the step(s) since the previous row
    (the first row: 0), from the truth log's cumulative `energy_j`; None when the truth log has no (finite) energy."""
    energy = series.get("energy_j")
    if energy is None or energy.size == 0 or not np.all(np.isfinite(energy)):
        return None
    return np.diff(energy, prepend=energy[0]), np.diff(series["t"], prepend=series["t"][0])


def energy_metrics(series: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, float]:
    """The battery energy of the rows in `mask` from the plant's truth log (docs/power.md §4): `energy_wh`, the
    energy drawn over the steps that end at those rows (the pack's, so every row's step is counted once: the phases
    and the steps between them add up to the controller's `energy_wh`), and `mean_power_w`, that energy over those
    steps' time; absent when the truth log has no energy column (a log written before issue 13)."""
    steps = _step_energy(series)
    if steps is None:
        return {}
    energy_j, time_s = steps[0][mask].sum(), steps[1][mask].sum()
    return {"energy_wh": float(energy_j / J_PER_WH), "mean_power_w": float(energy_j / time_s) if time_s > 0 else 0.0}


def energy_by_phase_wh(series: dict[str, np.ndarray]) -> dict[str, float]:
    """`energy_metrics`' energy (Wh) of every phase of the series (the scored ones and the transitions between them),
    in the order the phases began; they add up to the whole run's energy. Empty without an energy column."""
    steps = _step_energy(series)
    if steps is None:
        return {}
    phases = list(dict.fromkeys(series["phase"].tolist()))
    return {ph: float(steps[0][series["phase"] == ph].sum() / J_PER_WH) for ph in phases}


def actuator_metrics(series: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, float]:
    """Effort of the rows in `mask` (one phase): RMS, peak and 99th percentile over the steps of |F|, |M|
    (commanded body wrench) and of the joint torques (|tau| RMS over the vector; peak and p99 of the step's largest
    |tau_i|), so a single-step spike shows as a peak far above the p99; `saturation_frac`: the fraction of the steps
    with a unit's thrust at either bound of its role (rotors in FLY, thrusters in SWIM; the packaged vehicle's bounds,
    the allocator's `thrust_limits`), absent when no step of the phase has bounded units; `chatter_thrust_n_s`
    and `chatter_joint_n_m_s`: the total variation of the unit thrusts and joint torques per second of the phase
    (sum over steps and units of |change|, divided by the phase's duration)."""
    wrench, tau = _block(series, "wrench", 6, mask), _block(series, "tau_q", 6, mask)
    thrust = _block(series, "thrust", 6, mask)
    force, moment = np.linalg.norm(wrench[:, :3], axis=1), np.linalg.norm(wrench[:, 3:], axis=1)
    joint = np.max(np.abs(tau), axis=1)
    out = {"effort_force_rms_n": float(np.sqrt(np.mean(force**2))),
           "effort_moment_rms_n_m": float(np.sqrt(np.mean(moment**2))),
           "effort_joint_rms_n_m": float(np.sqrt(np.mean(np.sum(tau**2, axis=1)))),
           "effort_force_peak_n": float(np.max(force)), "effort_moment_peak_n_m": float(np.max(moment)),
           "effort_joint_peak_n_m": float(np.max(joint)),
           "effort_force_p99_n": float(np.percentile(force, 99)),
           "effort_moment_p99_n_m": float(np.percentile(moment, 99)),
           "effort_joint_p99_n_m": float(np.percentile(joint, 99))}
    t = series["t"][mask]
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    if duration > 0.0:
        out["chatter_thrust_n_s"] = float(np.sum(np.abs(np.diff(thrust, axis=0))) / duration)
        out["chatter_joint_n_m_s"] = float(np.sum(np.abs(np.diff(tau, axis=0))) / duration)
    domain = series["domain"][mask].astype(int)
    bounded = np.isin(domain, list(ROLE_OF_DOMAIN))
    if np.any(bounded):
        drives = load_description().drives
        at_bound = np.zeros(len(domain), dtype=bool)
        for value, role in ROLE_OF_DOMAIN.items():
            rows = domain == value
            if np.any(rows):
                limits = thrust_limits(drives, role)
                tol = SATURATION_TOL * (limits.max_n - limits.min_n)
                at_bound[rows] = np.any((thrust[rows] <= limits.min_n + tol) | (thrust[rows] >= limits.max_n - tol),
                                        axis=1)
        out["saturation_frac"] = float(np.mean(at_bound[bounded]))
    return out


def scored_series(run_dir: Path, csv_path: Path, duration_s: float | None = None) -> tuple[dict[str, np.ndarray],
                                                                                          JoinCounts]:
    """The autopilot's time series at `csv_path` joined with the plant's truth log `<run_dir>/truth.csv`; with
    `duration_s` both logs are first cut at that vehicle time (s), so a shortened run's series and join counts do
    not depend on how far past it the processes ran before they stopped."""
    truth_path = run_dir / "truth.csv"
    if not truth_path.exists():
        raise RuntimeError(f"no plant truth log {truth_path} (the plant writes it with --log-dir)")
    series, truth = load_series(csv_path), load_truth(truth_path)
    if duration_s is not None:
        series, truth = truncated(series, duration_s), truncated(truth, duration_s, "t_s")
    return join_truth(series, truth)


def truncated(series: dict[str, np.ndarray], duration_s: float, time_column: str = "t") -> dict[str, np.ndarray]:
    """The rows of `series` at vehicle times (column `time_column`, s, the plant's clock) <= `duration_s`."""
    keep = series[time_column] <= duration_s
    return {name: values[keep] for name, values in series.items()}


def completed_phases(series: dict[str, np.ndarray]) -> list[str]:
    """The `SCORED_PHASES` flown to their end in `series`: present, and followed by a row of another phase."""
    phase = series["phase"]
    done = []
    for name in SCORED_PHASES:
        rows = np.flatnonzero(phase == name)
        if rows.size and rows[-1] + 1 < phase.size:
            done.append(name)
    return done


def controller_report(series: dict[str, np.ndarray], counts: JoinCounts, wall_s: float,
                      duration_s: float | None = None) -> dict:
    """One controller's report section from a joined series (docs/interfaces.md §2). A shortened run's series (cut
    at `duration_s` vehicle seconds by `scored_series`, reported as `run_duration_s`) scores only the phases
    completed in it (`phases_not_scored`: the rest)."""
    phases = list(SCORED_PHASES) if duration_s is None else completed_phases(series)
    sim_s = float(series["t"][-1] - series["t"][0]) if series["t"].size else 0.0
    out = {"sim_s": sim_s, "wall_s": wall_s, "real_time_factor": sim_s / wall_s if wall_s > 0 else 0.0,
           "phases": {ph: phase_metrics(series, ph) for ph in phases}, "truth_join": asdict(counts)}
    if series["t"].size:
        out |= energy_metrics(series, np.ones(series["t"].size, dtype=bool))
    by_phase = energy_by_phase_wh(series)
    if by_phase:
        out["energy_by_phase_wh"] = by_phase
    if duration_s is not None:
        out |= {"run_duration_s": duration_s, "phases_not_scored": [ph for ph in SCORED_PHASES if ph not in phases]}
    return out


def plant_draw(run_dir: Path) -> dict | None:
    """What the plant of `run_dir` drew (`avvms sitl --log-dir` writes `sitl.model.DRAW_LOG_NAME`): its record
    (`sitl.model.draw_record`), or None when the plant wrote none."""
    from sitl.model import DRAW_LOG_NAME

    try:
        return json.loads((Path(run_dir) / DRAW_LOG_NAME).read_text())
    except (OSError, ValueError):
        return None

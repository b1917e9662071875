"""Scenario metrics from a recorded time series (autopilot/recorder.py columns), per phase.

Errors per phase (docs/interfaces.md §2 report keys): land — planar vehicle position (x, y) and heading error (the
ground holds z, roll and pitch); air — 3-D vehicle position and the rotation angle of R^T R_d; water —
end-effector position and rotation angle, the largest joint error and the vehicle position error.
Max and RMS of each, plus control effort (RMS of the commanded force, moment and joint torques).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from autopilot.recorder import COLUMNS
from autopilot.vehicle.angles import euler_of

SCORED_PHASES = ("land", "air", "water")


def load_series(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a recorder CSV as arrays ('phase' as an array of str)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    if tuple(header) != tuple(COLUMNS):
        raise ValueError(f"{path}: unexpected columns")
    cols = list(zip(*body, strict=True)) if body else [()] * len(header)
    out: dict[str, np.ndarray] = {}
    for name, values in zip(header, cols, strict=True):
        out[name] = np.array(values) if name == "phase" else np.array(values, dtype=float)
    return out


def _block(series: dict[str, np.ndarray], prefix: str, n: int, mask: np.ndarray) -> np.ndarray:
    return np.column_stack([series[f"{prefix}{i}"][mask] for i in range(n)])


def rotation_angle_deg(quat_xyzw: np.ndarray, quat_d_xyzw: np.ndarray) -> np.ndarray:
    """Angle (deg) of the relative rotation between two quaternion series (sign-invariant)."""
    dot = np.abs(np.sum(quat_xyzw * quat_d_xyzw, axis=1)) / (
        np.linalg.norm(quat_xyzw, axis=1) * np.linalg.norm(quat_d_xyzw, axis=1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, -1.0, 1.0)))


def yaw_deg(quat_xyzw: np.ndarray) -> np.ndarray:
    """Heading (deg) of body->NED quaternions (n, 4) x, y, z, w."""
    return np.degrees(euler_of(quat_xyzw)[:, 2])


def _stats(name: str, err: np.ndarray) -> dict[str, float]:
    return {f"{name}_max{_unit(name)}": float(np.max(err)), f"{name}_rms{_unit(name)}": float(np.sqrt(np.mean(err**2)))}


def _unit(name: str) -> str:
    return "_deg" if name.endswith("att_err") or name.startswith("joint") else "_m"


def phase_metrics(series: dict[str, np.ndarray], phase: str) -> dict[str, float]:
    mask = series["phase"] == phase
    if not np.any(mask):
        raise ValueError(f"phase {phase!r} not in the time series")
    p, p_d = _block(series, "p", 3, mask), _block(series, "p_d", 3, mask)
    quat, quat_d = _block(series, "quat", 4, mask), _block(series, "quat_d", 4, mask)
    out: dict[str, float] = {"duration_s": float(series["t"][mask][-1] - series["t"][mask][0])}
    if phase == "land":
        out |= _stats("vehicle_pos_err", np.linalg.norm((p - p_d)[:, :2], axis=1))
        yaw_err = (yaw_deg(quat) - yaw_deg(quat_d) + 180.0) % 360.0 - 180.0
        out |= _stats("vehicle_att_err", np.abs(yaw_err))
    elif phase == "air":
        out |= _stats("vehicle_pos_err", np.linalg.norm(p - p_d, axis=1))
        out |= _stats("vehicle_att_err", rotation_angle_deg(quat, quat_d))
    else:
        ee, ee_d = _block(series, "ee", 3, mask), _block(series, "ee_d", 3, mask)
        eq, eq_d = _block(series, "ee_quat", 4, mask), _block(series, "ee_quat_d", 4, mask)
        out |= _stats("ee_pos_err", np.linalg.norm(ee - ee_d, axis=1))
        out |= _stats("ee_att_err", rotation_angle_deg(eq, eq_d))
        q, q_d = _block(series, "q", 6, mask), _block(series, "q_d", 6, mask)
        out |= _stats("joint_err", np.degrees(np.max(np.abs(q - q_d), axis=1)))
        out |= _stats("vehicle_pos_err", np.linalg.norm(p - p_d, axis=1))
    wrench, tau = _block(series, "wrench", 6, mask), _block(series, "tau_q", 6, mask)
    out["effort_force_rms_n"] = float(np.sqrt(np.mean(np.sum(wrench[:, :3] ** 2, axis=1))))
    out["effort_moment_rms_n_m"] = float(np.sqrt(np.mean(np.sum(wrench[:, 3:] ** 2, axis=1))))
    out["effort_joint_rms_n_m"] = float(np.sqrt(np.mean(np.sum(tau**2, axis=1))))
    return out


def controller_report(series: dict[str, np.ndarray], wall_s: float) -> dict:
    sim_s = float(series["t"][-1] - series["t"][0]) if series["t"].size else 0.0
    return {"sim_s": sim_s, "wall_s": wall_s, "real_time_factor": sim_s / wall_s if wall_s > 0 else 0.0,
            "phases": {ph: phase_metrics(series, ph) for ph in SCORED_PHASES}}

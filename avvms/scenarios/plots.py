"""PNG plots of a scenario time series joined with the plant's truth (`avvms.scenarios.report.join_truth`), in the
spirit of the paper's Figures 6-11: the plant's true motion ("true") against the commanded one, and the
estimation errors (estimate vs truth) over the run; with a truth log that has them, the true bevel angles per unit
and the battery's electrical power over time, every phase of the script marked (`<label>_bevels_power.png`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from autopilot.control.kinds import CONTROLLER_TITLES
from autopilot.vehicle.angles import euler_of
from avvms.scenarios.report import rotation_angle_deg, velocity_ned


def _euler_deg(quat_xyzw: np.ndarray) -> np.ndarray:
    """(n, 3) roll, pitch, yaw (deg, ZYX) of body->NED quaternions."""
    return np.degrees(euler_of(quat_xyzw))


def _cols(series: dict[str, np.ndarray], prefix: str, n: int, mask=slice(None)) -> np.ndarray:
    return np.column_stack([series[f"{prefix}{i}"][mask] for i in range(n)])


def _shade_phases(ax, series: dict[str, np.ndarray]) -> None:
    t, phase = series["t"], series["phase"]
    for name, color in (("land", "tab:brown"), ("air", "tab:cyan"), ("water", "tab:blue")):
        m = phase == name
        if np.any(m):
            ax.axvspan(t[m][0], t[m][-1], color=color, alpha=0.08)


def _mark_phase_starts(ax, series: dict[str, np.ndarray]) -> None:
    """A dotted line at the start of every phase of the series, named at the top of the axes."""
    t, phase = series["t"], series["phase"]
    starts = np.flatnonzero(np.r_[True, phase[1:] != phase[:-1]])
    for i in starts:
        ax.axvline(t[i], color="0.5", lw=0.5, ls=":")
        ax.text(t[i], 1.0, f" {phase[i]}", transform=ax.get_xaxis_transform(), rotation=90, va="top", ha="left",
                fontsize=6, color="0.35")


def _bevels_and_power(path: Path, series: dict[str, np.ndarray], title: str) -> None:
    """True bevel angle of each unit (deg, in [0, 360): the wheel's 180, the rotor's 70 / 290 and the thruster's
    90 / 270 without a wrap between them) and the battery's electrical power (W) over the run, phases marked."""
    import matplotlib.pyplot as plt

    t = series["t"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for i in range(6):
        axes[0].plot(t, np.mod(np.degrees(series[f"beta{i}"]), 360.0), lw=0.9, label=f"unit {i}")
    axes[1].plot(t, series["power_w"], "k", lw=0.7)
    for ax, unit in zip(axes, ("bevel angle (deg)", "battery power (W)"), strict=True):
        ax.set_ylabel(unit)
        _shade_phases(ax, series)
        _mark_phase_starts(ax, series)
    axes[0].legend(ncol=6, fontsize=7, loc="lower right")
    axes[0].set_title(f"{title}: true bevel angles and the plant's electrical power (docs/power.md)", pad=28)
    axes[1].set_xlabel("vehicle time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _measured_vs_commanded(path: Path, t, meas, cmd, labels, title, unit, series) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(labels), 1, figsize=(9, 2.2 * len(labels)), sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t, cmd[:, i], "k--", lw=1, label="commanded")
        ax.plot(t, meas[:, i], "tab:red", lw=1, label="true")
        ax.set_ylabel(f"{labels[i]} ({unit})")
        if series is not None:
            _shade_phases(ax, series)
    np.atleast_1d(axes)[0].legend(loc="best", fontsize=8)
    np.atleast_1d(axes)[0].set_title(title)
    np.atleast_1d(axes)[-1].set_xlabel("vehicle time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _estimation_errors(path: Path, series: dict[str, np.ndarray], label: str) -> None:
    """Estimate minus truth over the run: position (m, NED), attitude angle (deg), NED velocity norm (m/s)."""
    import matplotlib.pyplot as plt

    t = series["t"]
    quat, quat_e = _cols(series, "quat", 4), _cols(series, "est_quat", 4)
    dv = velocity_ned(quat_e, _cols(series, "est_vel_body", 3)) - velocity_ned(quat, _cols(series, "vel_body", 3))
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    dp = _cols(series, "est_p", 3) - _cols(series, "p", 3)
    for i, name in enumerate(("x N", "y E", "z D")):
        axes[0].plot(t, dp[:, i], lw=0.8, label=name)
    axes[1].plot(t, rotation_angle_deg(quat_e, quat), "k", lw=0.8)
    axes[2].plot(t, np.linalg.norm(dv, axis=1), "k", lw=0.8)
    for ax, unit in zip(axes, ("position error (m)", "attitude error (deg)", "velocity error (m/s)"), strict=True):
        ax.set_ylabel(unit)
        _shade_phases(ax, series)
    axes[0].legend(ncol=3, fontsize=7)
    axes[0].set_title(f"{label}: estimate minus plant truth")
    axes[2].set_xlabel("vehicle time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_plots(series: dict[str, np.ndarray], out_dir: str | Path, label: str) -> list[Path]:
    """Write the figures for one controller's run into `out_dir` (files named by `label`, the controller, titled by
    its `CONTROLLER_TITLES` entry); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = series["t"]
    paths = []
    title = CONTROLLER_TITLES.get(label, label)
    p = out / f"{label}_vehicle_position.png"
    _measured_vs_commanded(p, t, _cols(series, "p", 3), _cols(series, "p_d", 3), ("x N", "y E", "z D"),
                           f"{title}: vehicle position (Fig. 6/8)", "m", series)
    paths.append(p)
    p = out / f"{label}_vehicle_orientation.png"
    _measured_vs_commanded(p, t, _euler_deg(_cols(series, "quat", 4)), _euler_deg(_cols(series, "quat_d", 4)),
                           ("roll", "pitch", "yaw"), f"{title}: vehicle orientation and heading (Fig. 7/9)",
                           "deg", series)
    paths.append(p)
    water = series["phase"] == "water"
    if np.any(water):
        tw = t[water]
        p = out / f"{label}_end_effector.png"
        meas = np.c_[_cols(series, "ee", 3, water), _euler_deg(_cols(series, "ee_quat", 4, water))]
        cmd = np.c_[_cols(series, "ee_d", 3, water), _euler_deg(_cols(series, "ee_quat_d", 4, water))]
        _measured_vs_commanded(p, tw, meas, cmd, ("x N", "y E", "z D", "roll", "pitch", "yaw"),
                               f"{title}: end effector in water (Fig. 10)", "m | deg", None)
        paths.append(p)
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        q, q_d = _cols(series, "q", 6, water), _cols(series, "q_d", 6, water)
        for i in range(6):
            axes[0].plot(tw, np.degrees(q[:, i]), lw=1, label=f"q{i + 1}")
            axes[0].plot(tw, np.degrees(q_d[:, i]), "k--", lw=0.6)
            axes[1].plot(tw, np.degrees(q_d[:, i] - q[:, i]), lw=1, label=f"q{i + 1}")
        axes[0].set_ylabel("joint angle (deg)")
        axes[1].set_ylabel("joint error (deg)")
        axes[1].set_xlabel("vehicle time (s)")
        axes[0].legend(ncol=6, fontsize=7)
        axes[0].set_title(f"{title}: joints in water (Fig. 11)")
        fig.tight_layout()
        p = out / f"{label}_joints.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    if "est_p0" in series:
        p = out / f"{label}_estimation.png"
        _estimation_errors(p, series, title)
        paths.append(p)
    if "power_w" in series and "beta0" in series:
        p = out / f"{label}_bevels_power.png"
        _bevels_and_power(p, series, title)
        paths.append(p)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    w, tau = _cols(series, "wrench", 6), _cols(series, "tau_q", 6)
    for i, name in enumerate(("Fx", "Fy", "Fz")):
        axes[0].plot(t, w[:, i], lw=0.8, label=name)
    for i, name in enumerate(("Mx", "My", "Mz")):
        axes[1].plot(t, w[:, 3 + i], lw=0.8, label=name)
    for i in range(6):
        axes[2].plot(t, tau[:, i], lw=0.8, label=f"tau{i + 1}")
    for ax, unit in zip(axes, ("force (N)", "moment (N m)", "joint torque (N m)"), strict=True):
        ax.set_ylabel(unit)
        ax.legend(ncol=6, fontsize=7)
        _shade_phases(ax, series)
    axes[0].set_title(f"{title}: control forces and torques")
    axes[2].set_xlabel("vehicle time (s)")
    fig.tight_layout()
    p = out / f"{label}_control.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    paths.append(p)
    return paths

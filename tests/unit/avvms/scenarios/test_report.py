"""Scoring against the plant's truth log (docs/paper.md §4): the join by exact step time (mismatched lengths, missing
and repeated rows, non-finite rows, a torn last line) and the errors of known inputs, through the real recorder
and truth-log CSV files."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from autopilot.recorder import Recorder
from avvms.scenarios.plots import write_plots
from avvms.scenarios.report import (
    TRUTH_COLUMNS,
    controller_report,
    join_truth,
    load_series,
    load_truth,
    phase_metrics,
    scored_series,
)

DT_US = 8000
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
Q_ARM = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.6])


def quat_z(angle_deg: float) -> np.ndarray:
    return Rotation.from_euler("z", angle_deg, degrees=True).as_quat()  # x, y, z, w


def config(p, quat=IDENTITY, q_arm=Q_ARM) -> np.ndarray:
    return np.r_[p, quat, q_arm]


def write_recorder(path, steps, phase_of, est, ref, vel_body=(0.0, 0.0, 0.0)) -> None:
    """One recorder row per step index k at t = k * 8 ms: estimate `est(k)`, reference `ref(k)` (13 each)."""
    rec = Recorder(path)
    for k in steps:
        q, q_d = est(k), ref(k)
        ee, ee_d = np.r_[q[:3] + [1.0, 0.0, 0.5], q[3:7]], np.r_[q_d[:3] + [1.0, 0.0, 0.5], q_d[3:7]]
        rec.record(k * DT_US * 1e-6, phase_of(k), 1, True, q, q_d, ee, ee_d, np.ones(6), np.zeros(6), np.zeros(6),
                   np.asarray(vel_body, dtype=float))
    rec.close()


def write_truth(path, steps, truth, vel_body=(0.0, 0.0, 0.0), torn_tail: bool = False) -> None:
    """The plant's truth.csv rows (TRUTH_COLUMNS) at t_s = k * 8 ms, repr-exact as the plant writes them."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(TRUTH_COLUMNS)
        for k in steps:
            q = truth(k)
            ee = np.r_[q[:3] + [1.0, 0.0, 0.5], q[3:7]]
            row = np.r_[q[:7], vel_body, np.zeros(3), q[7:], ee]
            w.writerow([repr(k * DT_US / 1e6), *(repr(float(x)) for x in row), 1, 0.0])
        if torn_tail:
            w.writerow(["9.992", *(["x"] * (len(TRUTH_COLUMNS) - 1))])  # not numbers
            f.write("9.99,1.0,2.0")  # a writer killed mid-line


def test_join_keeps_only_steps_in_both_logs_in_time_order(tmp_path):
    """The plant logs steps 0..99 (its initial state included), the autopilot 5..119 with 40..44 lost; truth rows
    60 (NaN) and 70 (repeated) and a torn last line."""
    write_recorder(tmp_path / "ts.csv", [*range(5, 40), *range(45, 120)], lambda k: "air",
                   lambda k: config([k * 1e-3, 0.0, -1.0]), lambda k: config([k * 1e-3, 0.0, -1.0]))
    write_truth(tmp_path / "truth.csv", [*range(0, 71), 70, *range(71, 100)],
                lambda k: config([math.nan if k == 60 else k * 1e-3 + 0.01, 0.0, -1.0]), torn_tail=True)
    series, truth = load_series(tmp_path / "ts.csv"), load_truth(tmp_path / "truth.csv")
    assert len(series["t"]) == 110 and len(truth["t_s"]) == 101  # the torn line dropped
    joined, counts = join_truth(series, truth)
    steps = np.rint(joined["t"] / 8e-3).astype(int)
    expected = [k for k in range(5, 100) if not 40 <= k <= 44 and k != 60]
    assert steps.tolist() == expected
    assert (counts.autopilot_rows, counts.truth_rows, counts.joined_rows) == (110, 101, len(expected))
    assert (counts.autopilot_without_truth, counts.truth_not_finite, counts.duplicate_times) == (21, 1, 1)
    np.testing.assert_allclose(joined["p0"], steps * 1e-3 + 0.01)  # measured = truth
    np.testing.assert_allclose(joined["est_p0"], steps * 1e-3)  # the estimate kept beside it
    assert scored_series(tmp_path, tmp_path / "ts.csv")[1] == counts


def test_join_of_logs_without_common_steps_is_empty(tmp_path):
    write_recorder(tmp_path / "ts.csv", range(10), lambda k: "air", lambda k: config([0, 0, 0]),
                   lambda k: config([0, 0, 0]))
    write_truth(tmp_path / "truth.csv", range(20, 30), lambda k: config([0, 0, 0]))
    joined, counts = join_truth(load_series(tmp_path / "ts.csv"), load_truth(tmp_path / "truth.csv"))
    assert joined["t"].size == 0 and counts.joined_rows == 0 and counts.autopilot_without_truth == 10
    with pytest.raises(RuntimeError, match="no plant truth log"):
        scored_series(tmp_path / "elsewhere", tmp_path / "ts.csv")


def test_errors_against_truth_and_of_the_estimate(tmp_path):
    """Known offsets: truth = reference + (0.03, 0.04, 0.12) m and yaw 1.5 deg (land: planar 0.05 m, heading 1.5 deg);
    the estimate = truth + (0, 0.02, 0) m, yaw + 0.5 deg, body velocity (1, 0, 0) vs the truth's (1, 0.1, 0);
    in water the estimate's joint 3 is 0.5 deg off."""
    land, water = range(0, 50), range(50, 100)
    ref = lambda k: config([-6.0 + 0.01 * k, 0.0, -0.3])  # noqa: E731
    truth = lambda k: config(ref(k)[:3] + [0.03, 0.04, 0.12], quat_z(1.5))  # noqa: E731
    est = lambda k: config(truth(k)[:3] + [0.0, 0.02, 0.0], quat_z(2.0),  # noqa: E731
                           Q_ARM + (np.radians([0, 0, 0.5, 0, 0, 0]) if k in water else 0.0))
    write_recorder(tmp_path / "ts.csv", range(100), lambda k: "land" if k in land else "water", est, ref,
                   vel_body=(1.0, 0.0, 0.0))
    write_truth(tmp_path / "truth.csv", range(100), truth, vel_body=(1.0, 0.1, 0.0))
    joined, counts = scored_series(tmp_path, tmp_path / "ts.csv")
    m_land, m_water = phase_metrics(joined, "land"), phase_metrics(joined, "water")
    assert m_land["vehicle_pos_err_max_m"] == pytest.approx(0.05) == m_land["vehicle_pos_err_rms_m"]
    assert m_land["vehicle_att_err_max_deg"] == pytest.approx(1.5)
    assert m_water["vehicle_pos_err_max_m"] == pytest.approx(0.13)  # 3-D: |(0.03, 0.04, 0.12)|
    assert m_water["ee_pos_err_max_m"] == pytest.approx(0.13)
    assert m_water["ee_att_err_max_deg"] == pytest.approx(1.5)
    assert m_water["joint_err_max_deg"] == pytest.approx(0.0, abs=1e-6)  # truth joints = reference
    for m in (m_land, m_water):
        assert m["est_pos_err_max_m"] == pytest.approx(0.02) == m["est_pos_err_rms_m"]
        assert m["est_att_err_max_deg"] == pytest.approx(0.5)
        # |R(2 deg) (1, 0, 0) - R(1.5 deg) (1, 0.1, 0)| in NED
        expected_vel = np.linalg.norm(quat_rotate(2.0, [1, 0, 0]) - quat_rotate(1.5, [1, 0.1, 0]))
        assert m["est_vel_err_max_m_s"] == pytest.approx(expected_vel)
    assert "est_joint_err_max_deg" not in m_land
    assert m_water["est_joint_err_max_deg"] == pytest.approx(0.5, rel=1e-6)
    assert m_water["est_ee_pos_err_max_m"] == pytest.approx(0.02)
    assert m_water["est_ee_att_err_max_deg"] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="air"):
        controller_report(joined, counts, wall_s=1.0)  # the paper's report needs all three phases
    figures = write_plots(joined, tmp_path / "plots", "smc")
    assert {p.name for p in figures} >= {"smc_estimation.png", "smc_end_effector.png", "smc_vehicle_position.png"}
    assert all(p.stat().st_size > 1000 for p in figures)


def quat_rotate(yaw_deg: float, v) -> np.ndarray:
    return Rotation.from_euler("z", yaw_deg, degrees=True).apply(np.asarray(v, dtype=float))


def test_actuator_metrics_of_known_commands(tmp_path):
    """Peak and RMS effort, time at a thrust bound and chattering (total variation per second) of a SWIM phase
    whose commands are known: thrusters alternating between +-5 N, unit 0 at the bound every fourth step, a joint
    torque ramp."""
    from autopilot.allocation.effectiveness import thrust_limits
    from autopilot.vehicle.loader import load_description
    from avvms.scenarios.report import actuator_metrics

    t_max = thrust_limits(load_description().drives, "thruster").max_n[0]
    path = tmp_path / "timeseries.csv"
    rec = Recorder(path)
    n, q = 101, config([0.0, 0.0, 1.0])
    for k in range(n):
        thrust = np.full(6, 5.0 if k % 2 == 0 else -5.0)
        if k % 4 == 0:
            thrust[0] = t_max
        wrench = np.array([3.0, 4.0, 0.0, 0.0, 0.0, 2.0 * (k == 50)])
        tau = np.array([0.01 * k, 0.0, 0.0, 0.0, 0.0, -0.02 * k])
        rec.record(k * DT_US * 1e-6, "water", 3, True, q, q, np.r_[q[:3], IDENTITY], np.r_[q[:3], IDENTITY], wrench,
                   tau, thrust, np.zeros(3))
    rec.close()
    series = load_series(path)
    m = actuator_metrics(series, series["phase"] == "water")
    duration = (n - 1) * DT_US * 1e-6
    assert m["effort_force_peak_n"] == pytest.approx(5.0) and m["effort_force_rms_n"] == pytest.approx(5.0)
    assert m["effort_moment_peak_n_m"] == pytest.approx(2.0)
    assert m["effort_moment_rms_n_m"] == pytest.approx(2.0 / math.sqrt(n))
    assert m["effort_joint_peak_n_m"] == pytest.approx(0.02 * (n - 1))
    assert m["effort_force_p99_n"] == pytest.approx(5.0)
    moments = np.zeros(n)
    moments[50] = 2.0
    assert m["effort_moment_p99_n_m"] == pytest.approx(np.percentile(moments, 99))
    assert m["effort_joint_p99_n_m"] == pytest.approx(np.percentile(0.02 * np.arange(n), 99))  # largest |tau| per step
    assert m["saturation_frac"] == pytest.approx(26 / n)  # steps 0, 4, ..., 100
    # units 1-5 swing by 10 N every step; unit 0 by t_max + 5, 10, 10, t_max + 5 in every 4 steps
    total_variation = 5 * 10.0 * (n - 1) + (n - 1) // 4 * (2 * (t_max + 5.0) + 20.0)
    assert m["chatter_thrust_n_s"] == pytest.approx(total_variation / duration)
    assert m["chatter_joint_n_m_s"] == pytest.approx(0.03 * (n - 1) / duration)
    land = {**series, "domain": np.ones_like(series["domain"])}  # wheels: no thrust bound, no saturation figure
    assert "saturation_frac" not in actuator_metrics(land, series["phase"] == "water")

"""QP allocation (active set): feasible wrenches reproduced, infeasible ones saturate sensibly, failed units, KKT."""

import logging

import numpy as np
import pytest

from autopilot.allocation.effectiveness import compute_effectiveness, role_moment_constant, thrust_limits
from autopilot.allocation.pinv import PseudoInverseAllocator
from autopilot.allocation.qp import QpAllocator
from autopilot.vehicle.domains import Domain, DriveRole
from autopilot.vehicle.loader import load_description

DESC = load_description()
WEIGHT_N = DESC.total_mass_kg * DESC.environment.gravity_m_s2


def setup(domain: str, role: str, failed=None):
    drives = DESC.drives
    b = compute_effectiveness(drives, drives.bevel_for_domain(domain), role_moment_constant(drives, role))
    return b, thrust_limits(drives, role, failed)


def assert_within_bounds(result, lim):
    assert np.all(result.thrust_n >= lim.min_n - 1e-9) and np.all(result.thrust_n <= lim.max_n + 1e-9)


@pytest.mark.parametrize("domain, role", [(Domain.FLY, DriveRole.ROTOR), (Domain.SWIM, DriveRole.THRUSTER)])
def test_feasible_wrench_reproduced(domain, role):
    b, lim = setup(domain, role)
    alloc = QpAllocator()
    for tau in ([0, 0, -WEIGHT_N, 0, 0, 0], [2.0, -1.0, -WEIGHT_N, 0.3, -0.2, 0.1]):
        res = alloc.allocate(b, lim.min_n, lim.max_n, np.array(tau))
        assert np.linalg.norm(b @ res.thrust_n - tau) < 1e-10
        assert not res.saturated
        assert_within_bounds(res, lim)


def test_pure_thrust_overload_keeps_direction():
    """Three times the weight straight up: the achieved wrench stays a pure vertical force."""
    b, lim = setup(Domain.SWIM, DriveRole.THRUSTER)
    tau = np.array([0, 0, -3 * WEIGHT_N, 0, 0, 0])
    res = QpAllocator().allocate(b, lim.min_n, lim.max_n, tau)
    assert res.saturated and res.saturation_mask != 0
    assert_within_bounds(res, lim)
    achieved = b @ res.thrust_n
    np.testing.assert_allclose(res.unallocated, tau - achieved, atol=1e-12)
    assert achieved[2] < -WEIGHT_N  # it produces more than hover, but not all of it
    # off-axis components stay small relative to what is produced (direction preserved)
    assert np.linalg.norm(np.delete(achieved, 2)) < 0.02 * abs(achieved[2])


def test_infeasible_wrench_priorities_no_sign_flip():
    """Thrust overload plus roll and yaw: the low group (yaw) gives up first, no axis flips sign."""
    b, lim = setup(Domain.SWIM, DriveRole.THRUSTER)
    tau = np.array([0, 0, -3 * WEIGHT_N, 0.5, 0.0, 0.3])
    res = QpAllocator().allocate(b, lim.min_n, lim.max_n, tau)
    assert_within_bounds(res, lim)
    assert res.saturated
    achieved = b @ res.thrust_n
    assert res.scale[0] > 0.3 and res.scale[1] < res.scale[0]
    assert achieved[3] > 0.0 and achieved[5] > -0.1  # roll kept positive, yaw not reversed
    cos = achieved @ tau / (np.linalg.norm(achieved) * np.linalg.norm(tau))
    assert cos > 0.999
    high = achieved[2:5] @ tau[2:5] / (np.linalg.norm(achieved[2:5]) * np.linalg.norm(tau[2:5]))
    assert high > 0.99999  # the high-priority group keeps its direction


def test_lateral_force_unreachable_at_zero_bevel():
    """Rank 4: a lateral force is reported unallocated and does not scale down thrust and attitude."""
    drives = DESC.drives
    b = compute_effectiveness(drives, np.zeros(6), drives.rotor_moment_constant_m)
    lim = thrust_limits(drives, DriveRole.ROTOR)
    tau = np.array([3.0, -2.0, -WEIGHT_N, 0.2, -0.1, 0.05])
    res = QpAllocator().allocate(b, lim.min_n, lim.max_n, tau)
    np.testing.assert_allclose(res.unallocated, [3.0, -2.0, 0, 0, 0, 0], atol=1e-9)
    assert res.saturated


def test_failed_unit_excluded_and_rest_reallocated():
    failed = np.array([False, False, False, True, False, False])
    b, lim = setup(Domain.SWIM, DriveRole.THRUSTER, failed)
    f_nominal = np.array([12.0, -3.0, 8.0, 0.0, 10.0, 5.0])
    tau = b @ f_nominal  # a wrench the five healthy units can make
    res = QpAllocator().allocate(b, lim.min_n, lim.max_n, tau)
    assert res.thrust_n[3] == 0.0
    assert np.linalg.norm(b @ res.thrust_n - tau) < 1e-9
    assert res.saturation_mask & (1 << 3) == 0
    # a wrench that needs the failed unit saturates gracefully instead of crashing
    res = QpAllocator().allocate(b, lim.min_n, lim.max_n, np.array([0, 0, -2.5 * WEIGHT_N, 0.5, 0, 0]))
    assert res.thrust_n[3] == 0.0 and res.saturated
    assert_within_bounds(res, lim)


def test_sparsity_robust_when_entries_pass_through_zero():
    """Bevels swept through angles where entries of B are exactly zero; every update succeeds."""
    drives = DESC.drives
    lim = thrust_limits(drives, DriveRole.ROTOR)
    alloc = QpAllocator()
    tau = np.array([0.5, -0.3, -WEIGHT_N, 0.05, -0.02, 0.01])
    for beta in np.linspace(0.0, np.pi / 3, 25):
        b = compute_effectiveness(drives, np.full(6, beta) * [1, 1, -1, -1, 1, 1], drives.rotor_moment_constant_m)
        res = alloc.allocate(b, lim.min_n, lim.max_n, tau)
        assert res.status != "rejected_input"
        assert_within_bounds(res, lim)
        reachable = np.linalg.matrix_rank(b, tol=1e-9) == 6
        if reachable and not res.saturated:
            assert np.linalg.norm(b @ res.thrust_n - tau) < 1e-9
    assert np.count_nonzero(compute_effectiveness(drives, np.zeros(6), 0.0) == 0.0) > 0


def test_warm_started_sequence_is_consistent():
    """A slowly varying saturated sequence: every step solved, thrusts move smoothly."""
    b, lim = setup(Domain.FLY, DriveRole.ROTOR)
    alloc = QpAllocator()
    prev = None
    for k in range(50):
        tau = np.array([0, 0, -2.0 * WEIGHT_N * (1 + 0.01 * k), 0.1 * np.sin(0.1 * k), 0, 0])
        res = alloc.allocate(b, lim.min_n, lim.max_n, tau)
        assert res.status in ("solved", "exact")
        assert_within_bounds(res, lim)
        if prev is not None:
            assert np.max(np.abs(res.thrust_n - prev)) < 1.0
        prev = res.thrust_n


def test_bad_input_rejected_keeps_previous(caplog):
    b, lim = setup(Domain.FLY, DriveRole.ROTOR)
    alloc = QpAllocator()
    good = alloc.allocate(b, lim.min_n, lim.max_n, np.array([0, 0, -WEIGHT_N, 0, 0, 0]))
    with caplog.at_level(logging.WARNING):
        bad = alloc.allocate(b, lim.min_n, lim.max_n, np.array([0, 0, np.nan, 0, 0, 0]))
    assert bad.status == "rejected_input"
    np.testing.assert_array_equal(bad.thrust_n, good.thrust_n)
    assert "rejected" in caplog.text
    assert alloc.allocate(b[:, :5], lim.min_n, lim.max_n, np.zeros(6)).status == "rejected_input"


def test_rotors_unidirectional_thrusters_bidirectional():
    """A wrench that needs negative thrust: exact with thrusters (water), saturated with rotors (air)."""
    drives = DESC.drives
    beta = drives.bevel_for_domain(Domain.SWIM)
    tau = np.array([0.0, 0.0, 15.0, 0.0, 0.0, 0.0])  # push down (+z FRD): every unit axis points up
    lim_w = thrust_limits(drives, DriveRole.THRUSTER)
    water = QpAllocator().allocate(compute_effectiveness(drives, beta, drives.water_moment_constant_m),
                                   lim_w.min_n, lim_w.max_n, tau)
    assert not water.saturated and np.all(water.thrust_n < 0.0)
    lim = thrust_limits(drives, DriveRole.ROTOR)
    air = QpAllocator().allocate(compute_effectiveness(drives, beta, drives.rotor_moment_constant_m),
                                 lim.min_n, lim.max_n, tau)
    assert air.saturated and np.all(air.thrust_n >= 0.0)
    np.testing.assert_allclose(air.allocated, 0.0, atol=1e-6)  # nothing of it can be produced


def test_pseudo_inverse_baseline_agrees_when_feasible_and_clips_otherwise():
    b, lim = setup(Domain.SWIM, DriveRole.THRUSTER)
    tau = np.array([2.0, -1.0, -WEIGHT_N, 0.3, -0.2, 0.1])
    pinv = PseudoInverseAllocator().allocate(b, lim.min_n, lim.max_n, tau)
    np.testing.assert_allclose(pinv.thrust_n, QpAllocator().allocate(b, lim.min_n, lim.max_n, tau).thrust_n,
                               atol=1e-9)
    big = PseudoInverseAllocator().allocate(b, lim.min_n, lim.max_n, 3 * tau)
    assert_within_bounds(big, lim)
    assert big.saturated and big.saturation_mask != 0


def saturated_cases(seed: int = 3, n: int = 40):
    """(B, lim, tau) at noisy FLY / SWIM bevels with wrenches around and beyond the units' authority."""
    rng = np.random.default_rng(seed)
    drives = DESC.drives
    cases = []
    for k in range(n):
        domain, role = ((Domain.FLY, DriveRole.ROTOR), (Domain.SWIM, DriveRole.THRUSTER))[k % 2]
        beta = drives.bevel_for_domain(domain) + rng.normal(0.0, 0.05, 6)
        b = compute_effectiveness(drives, beta, role_moment_constant(drives, role))
        tau = np.r_[rng.normal(0.0, 20.0, 2), -WEIGHT_N * rng.uniform(0.5, 3.0), rng.normal(0.0, 3.0, 3)]
        cases.append((b, thrust_limits(drives, role), tau))
    return cases


def qp_gradient(b, tau, thrust, scale, weights):
    """Gradient of (3.1) with the slack eliminated, in z = [T; alpha] (docs/allocation.md §3, §5)."""
    reachable = b @ np.linalg.pinv(b, rcond=weights.range_tol) @ tau
    high, low = weights.group_masks()
    g = np.column_stack([np.where(high, reachable, 0.0), np.where(low, reachable, 0.0)])
    s = weights.slack_diagonal()
    p = np.maximum(np.asarray(weights.reward) * np.einsum("ik,i,ik->k", g, s, g), 1e-9)
    sigma = b @ thrust - g @ scale
    return np.r_[weights.effort * thrust + b.T @ (s * sigma), -g.T @ (s * sigma) + p * (np.asarray(scale) - 2.0)]


def test_qp_solution_satisfies_the_optimality_conditions():
    """Saturated cases: the bound multipliers have the right sign and the free gradient vanishes (KKT)."""
    alloc = QpAllocator()
    n_qp = 0
    for b, lim, tau in saturated_cases():
        res = alloc.allocate(b, lim.min_n, lim.max_n, tau)
        if res.status == "exact":
            continue
        n_qp += 1
        assert res.status == "solved" and res.iterations >= 1
        z = np.r_[res.thrust_n, res.scale]
        grad = qp_gradient(b, tau, res.thrust_n, np.asarray(res.scale), alloc.weights)
        z_lo, z_hi = np.r_[lim.min_n, 0.0, 0.0], np.r_[lim.max_n, 1.0, 1.0]
        at_lo, at_hi = z <= z_lo + 1e-12, z >= z_hi - 1e-12
        tol = 1e-9 * np.abs(grad).max() + 1e-9
        assert np.all(np.abs(grad[~at_lo & ~at_hi]) < tol)
        assert np.all(grad[at_lo] > -tol) and np.all(grad[at_hi] < tol)
    assert n_qp >= 20


def test_answer_independent_of_the_warm_start():
    """The minimiser is unique: after any history, the same inputs give the same thrusts (to rounding)."""
    cases = saturated_cases(seed=5, n=30)
    fresh = [QpAllocator().allocate(b, lim.min_n, lim.max_n, tau) for b, lim, tau in cases]
    warm = QpAllocator()
    for (b, lim, tau), ref in zip(cases[::-1] + cases, fresh[::-1] + fresh, strict=True):
        res = warm.allocate(b, lim.min_n, lim.max_n, tau)
        np.testing.assert_allclose(res.thrust_n, ref.thrust_n, rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(res.scale, ref.scale, rtol=0.0, atol=1e-9)


def test_iteration_limit_keeps_a_feasible_point(caplog):
    b, lim = setup(Domain.SWIM, DriveRole.THRUSTER)
    tau = np.array([40.0, -30.0, -3 * WEIGHT_N, 2.0, -1.5, 3.0])
    with caplog.at_level(logging.WARNING):
        res = QpAllocator(max_iter=1).allocate(b, lim.min_n, lim.max_n, tau)
    assert res.status == "max_iter_reached" and "iterations reached" in caplog.text
    assert_within_bounds(res, lim)
    assert 0.0 <= res.scale[0] <= 1.0 and 0.0 <= res.scale[1] <= 1.0


def test_views_and_read_only_inputs_accepted():
    """Transposed / strided / read-only arrays give the same answer as plain ones."""
    b, lim = setup(Domain.FLY, DriveRole.ROTOR)
    tau = np.array([0.5, 0.0, -2.0 * WEIGHT_N, 0.2, 0.0, 0.1])
    ref = QpAllocator().allocate(b, lim.min_n, lim.max_n, tau)
    b_view = np.asfortranarray(b)
    tau_view = np.repeat(tau, 2)[::2]
    lo = lim.min_n.copy()
    lo.flags.writeable = False
    res = QpAllocator().allocate(b_view, lo, lim.max_n, tau_view)
    np.testing.assert_array_equal(res.thrust_n, ref.thrust_n)
    assert res.status == ref.status == "solved"

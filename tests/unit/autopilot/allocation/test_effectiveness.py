"""Effectiveness matrix of the bevel-variant drive units (docs/allocation.md §1) and the thrust curves
(docs/drives.md §3)."""

import numpy as np
import pytest

from autopilot.allocation.effectiveness import (
    compute_effectiveness,
    motor_command_from_thrust,
    role_moment_constant,
    thrust_from_motor_command,
    thrust_limits,
)
from autopilot.vehicle.domains import Domain, DriveRole
from autopilot.vehicle.loader import load_description


@pytest.fixture(scope="module")
def drives():
    return load_description().drives


def test_rank_4_with_all_bevels_zero(drives):
    b = compute_effectiveness(drives, np.zeros(6), drives.rotor_moment_constant_m)
    assert np.linalg.matrix_rank(b, tol=1e-9) == 4
    # all axes vertical: no lateral force at all, thrust straight up (-z FRD)
    np.testing.assert_allclose(b[:2], 0.0, atol=1e-15)
    np.testing.assert_allclose(b[2], -1.0)


@pytest.mark.parametrize("domain, role", [(Domain.FLY, DriveRole.ROTOR), (Domain.SWIM, DriveRole.THRUSTER)])
def test_rank_6_with_tilts(drives, domain, role):
    b = compute_effectiveness(drives, drives.bevel_for_domain(domain), role_moment_constant(drives, role))
    assert np.linalg.matrix_rank(b, tol=1e-9) == 6
    assert np.linalg.svd(b, compute_uv=False)[-1] > 0.04


@pytest.mark.parametrize("domain, role, base_fz", [(Domain.FLY, DriveRole.ROTOR, -1.0),
                                                   (Domain.SWIM, DriveRole.THRUSTER, 0.0)])
def test_authority_in_every_direction_at_hover(drives, domain, role, base_fz):
    """From the hover wrench (weight of the whole vehicle in air; neutral in water) the units can add at least
    1 N of force and 0.4 N m of moment along every body axis, both signs, within their thrust limits (LP)."""
    from scipy.optimize import linprog

    desc = load_description()
    b = compute_effectiveness(drives, drives.bevel_for_domain(domain), role_moment_constant(drives, role))
    limits = thrust_limits(drives, role)
    hover = np.array([0.0, 0.0, base_fz * desc.total_mass_kg * desc.environment.gravity_m_s2, 0.0, 0.0, 0.0])
    for axis in range(6):
        for sign in (1.0, -1.0):
            d = np.zeros(6)
            d[axis] = sign
            res = linprog(np.r_[np.zeros(6), -1.0], A_eq=np.c_[b, -d[:, None]], b_eq=hover,
                          bounds=[*zip(limits.min_n, limits.max_n, strict=True), (0, None)])
            assert res.success, (axis, sign)
            assert res.x[-1] >= (1.0 if axis < 3 else 0.4), (domain, axis, sign, res.x[-1])


def test_columns_match_hand_built_unit(drives):
    """Column of unit 0 at beta = 0: force -e_z, moment r x a + s kappa a (written out by hand)."""
    b = compute_effectiveness(drives, np.zeros(6), 0.02)
    az = drives.units[0].azimuth_rad
    r = drives.arm_length_m * np.array([np.cos(az), np.sin(az), 0.0])
    a = np.array([0.0, 0.0, -1.0])
    expected = np.r_[a, [r[1] * a[2], -r[0] * a[2], 0.0] + drives.units[0].spin * 0.02 * a]
    np.testing.assert_allclose(b[:, 0], expected, atol=1e-15)


def test_hover_symmetry_at_zero_bevel(drives):
    """Equal thrusts with alternating spins give a pure vertical force and no moment."""
    b = compute_effectiveness(drives, np.zeros(6), drives.rotor_moment_constant_m)
    wrench = b @ np.full(6, 5.0)
    np.testing.assert_allclose(wrench, [0, 0, -30.0, 0, 0, 0], atol=1e-12)


def test_thrust_limits_per_role(drives):
    rotor = thrust_limits(drives, DriveRole.ROTOR)
    np.testing.assert_allclose(rotor.min_n, 0.0)
    np.testing.assert_allclose(rotor.max_n, drives.rotor_thrust_coefficient * drives.rotor_max_speed_rad_s**2)
    water = thrust_limits(drives, DriveRole.THRUSTER, failed=np.array([0, 0, 1, 0, 0, 0], dtype=bool))
    t_max = drives.water_thrust_coefficient * drives.water_max_speed_rad_s**2
    np.testing.assert_allclose(water.min_n, [-t_max, -t_max, 0, -t_max, -t_max, -t_max])
    np.testing.assert_allclose(water.max_n, [t_max, t_max, 0, t_max, t_max, t_max])


@pytest.mark.parametrize("role", [DriveRole.ROTOR, DriveRole.THRUSTER])
def test_motor_command_inverts_thrust_curve(drives, role):
    lim = thrust_limits(drives, role)
    thrust = np.linspace(lim.min_n[0], lim.max_n[0], 6)
    u = motor_command_from_thrust(drives, role, thrust)
    assert np.all(np.abs(u) <= 1.0)
    np.testing.assert_allclose(thrust_from_motor_command(drives, role, u), thrust, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.abs(u[[0, -1]]), [0.0 if role == DriveRole.ROTOR else 1.0, 1.0])


def test_motor_command_clamps_bad_thrust(drives):
    u = motor_command_from_thrust(drives, DriveRole.ROTOR, np.array([np.nan, np.inf, -3.0, 1e6, 0.0, 1.0]))
    np.testing.assert_allclose(u[:5], [0.0, 0.0, 0.0, 1.0, 0.0])
    assert 0.0 < u[5] < 1.0

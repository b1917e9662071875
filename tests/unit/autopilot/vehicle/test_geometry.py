"""Bevel-variant drive geometry (docs/drives.md §1): axis values at β = 0, π/2, π and unit norm."""

import numpy as np
import pytest

from autopilot.vehicle.geometry import bevel_axis_frd, bevel_axis_local, unit_axes_frd
from autopilot.vehicle.loader import load_description
from sitl.drives import DriveUnits

GAMMA = np.pi / 4


@pytest.mark.parametrize(
    ("beta", "expected"),
    [(0.0, [0.0, 0.0, 1.0]), (np.pi / 2, [0.5, -1.0 / np.sqrt(2.0), 0.5]), (np.pi, [1.0, 0.0, 0.0])],
)
def test_bevel_axis_values_of_math_section_4(beta, expected):
    np.testing.assert_allclose(bevel_axis_local(GAMMA, beta), expected, atol=1e-15)


def test_bevel_axis_is_a_unit_vector_and_tilts_up_to_two_gamma():
    betas = np.linspace(-2 * np.pi, 2 * np.pi, 101)
    for gamma in (0.2, GAMMA, 1.2):
        axes = np.array([bevel_axis_local(gamma, b) for b in betas])
        np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0, atol=1e-14)
        tilt = np.arccos(np.clip(axes[:, 2], -1.0, 1.0))
        assert tilt.max() == pytest.approx(2 * gamma, abs=1e-3)
        assert tilt.min() == pytest.approx(0.0, abs=1e-12)


def test_frd_axis_points_up_at_zero_and_along_the_bevel_azimuth_at_pi():
    np.testing.assert_allclose(bevel_axis_frd(GAMMA, 0.3, 0.0), [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(bevel_axis_frd(GAMMA, np.pi / 2, np.pi), [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(bevel_axis_frd(GAMMA, -np.pi / 2, np.pi), [0.0, -1.0, 0.0], atol=1e-15)


def test_drive_domain_puts_every_axle_lateral():
    drives = load_description().drives
    axes = unit_axes_frd(drives, drives.bevel_for_domain("drive"))
    np.testing.assert_allclose(np.abs(axes[:, 1]), 1.0, atol=1e-12)


def test_plant_vectorised_axes_match_geometry():
    drives = load_description().drives
    units = DriveUnits.from_description(drives)
    rng = np.random.default_rng(3)
    for _ in range(5):
        beta = rng.uniform(-4, 4, 6)
        np.testing.assert_allclose(units.axes_frd(beta), unit_axes_frd(drives, beta), atol=1e-14)

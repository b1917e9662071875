"""autopilot.vehicle.hydrodynamics: the pure functions the plant and the nominal model share."""

import numpy as np
import pinocchio as pin
import pytest

from autopilot.vehicle import hydrodynamics as hydro
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import build_model, neutral_configuration

RNG = np.random.default_rng(0)


def test_cross_and_spatial_cross_dual_match_their_definitions():
    a, b = RNG.normal(size=(7, 3)), RNG.normal(size=(7, 3))
    np.testing.assert_allclose(hydro.cross(a, b), np.cross(a, b), atol=1e-14)
    nu, f = RNG.normal(size=(7, 6)), RNG.normal(size=(7, 6))
    expected = np.concatenate([np.cross(nu[:, 3:], f[:, :3]), np.cross(nu[:, :3], f[:, :3])
                               + np.cross(nu[:, 3:], f[:, 3:])], axis=1)
    np.testing.assert_allclose(hydro.spatial_cross_dual(nu, f), expected, atol=1e-14)


def test_added_mass_coriolis_does_no_work_and_matches_fossen_6_43():
    bodies = hydro.build_hydro_bodies(load_description())
    nu = RNG.normal(size=(7, 6))
    c_nu = hydro.added_mass_coriolis(bodies.added_mass, nu)
    np.testing.assert_allclose(np.sum(c_nu * nu, axis=1), 0.0, atol=1e-13)
    m_a = bodies.added_mass[0]
    p = m_a @ nu[0]
    s = hydro.skew
    c_a = np.block([[np.zeros((3, 3)), -s(p[:3])], [-s(p[:3]), -s(p[3:])]])
    np.testing.assert_allclose(c_nu[0], c_a @ nu[0], atol=1e-13)


def test_link_added_mass_is_antonellis_cylinder_formula_in_the_hydro_frame():
    desc = load_description()
    bodies = hydro.build_hydro_bodies(desc)
    rho = desc.environment.water_density_kg_m3
    for k, link in enumerate(desc.arm.links, start=1):
        a = bodies.to_hydro[k]
        diag = np.linalg.inv(a).T @ bodies.added_mass[k] @ np.linalg.inv(a)  # back to the hydro frame
        r, length, m = link.radius_m, link.length_m, link.mass_kg
        vol = np.pi * r**2 * length
        expected = [rho * vol, rho * vol, 0.1 * m, np.pi * rho * length**3 * r**2 / 12]
        np.testing.assert_allclose(np.diag(diag)[:4], expected, rtol=1e-12)
        np.testing.assert_allclose(diag, np.diag(np.diag(diag)), atol=1e-12)
        assert bodies.volume_m3[k] == pytest.approx(vol)


def test_restoring_wrench_equals_gravity_plus_buoyancy_of_the_bodies():
    """Vehicle-alone g(η) (Fossen) = −(gravity wrench + buoyancy wrench) at the CG frame."""
    rot = pin.rpy.rpyToMatrix(0.3, -0.2, 1.0)
    weight, buoyancy = 40.0, 35.0
    r_g, r_b = np.array([0.0, 0.0, 0.02]), np.array([0.01, 0.0, -0.01])
    g_eta = hydro.restoring_wrench(rot, weight, buoyancy, r_g, r_b)
    down = rot.T @ np.array([0.0, 0.0, 1.0])
    gravity = np.r_[weight * down, np.cross(r_g, weight * down)]
    up = hydro.buoyancy_wrenches(rot[None], np.array([buoyancy]), r_b[None])[0]
    np.testing.assert_allclose(g_eta, -(gravity + up), atol=1e-12)


def test_submerged_fraction_is_linear_for_a_box_and_smooth_for_cylinders():
    depth = np.array([-1.0, -0.05, 0.0, 0.05, 1.0])
    extent = np.full(5, 0.2)
    np.testing.assert_allclose(hydro.submerged_fraction(depth, extent, np.zeros(5, bool)), [0, 0.25, 0.5, 0.75, 1])
    smooth = hydro.submerged_fraction(depth, extent, np.ones(5, bool))
    np.testing.assert_allclose(smooth, [0, 0.15625, 0.5, 0.84375, 1])


def test_joint_space_added_mass_is_symmetric_positive_semidefinite_and_matches_jacobians():
    desc = load_description()
    model = build_model(desc)
    data = model.createData()
    q = neutral_configuration(model, np.zeros(3), np.array(desc.arm.stow_rad))
    pin.computeJointJacobians(model, data, q)
    jac = np.array([pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL) for j in range(1, 8)])
    bodies = hydro.build_hydro_bodies(desc)
    m = hydro.joint_space_mass(jac, bodies.added_mass)
    np.testing.assert_allclose(m, m.T, atol=1e-14)
    assert np.linalg.eigvalsh(m).min() > -1e-12
    v = RNG.normal(size=12)
    energy = sum(0.5 * (jac[k] @ v) @ bodies.added_mass[k] @ (jac[k] @ v) for k in range(7))
    assert 0.5 * v @ m @ v == pytest.approx(energy, rel=1e-12)
    w = RNG.normal(size=(7, 6))
    np.testing.assert_allclose(hydro.generalized_forces(jac, w), sum(jac[k].T @ w[k] for k in range(7)), atol=1e-13)

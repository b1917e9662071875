"""Nominal model: inverse/forward dynamics consistency, the (2.5) identity of docs/control.md, energy conservation,
hydrostatics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from autopilot.dynamics.nominal import (
    MEDIA,
    _body_kinematics,
    build_nominal_model,
    forward_dynamics,
    inertia_diagonal,
    inverse_dynamics,
    law_terms,
    mass_and_bias,
)
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from tests.support.closed_loop import rk4_step

CURRENT = np.array([0.35, 0.1, 0.0])


@pytest.fixture(scope="module")
def desc():
    return load_description()


def _random_state(model, rng):
    q = pin.randomConfiguration(model)
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def test_kernel_kinematics_match_pinocchio(desc):
    """The kernel's placements, LOCAL Jacobians and Jacobian rates equal pinocchio's getters (to rounding)."""
    nm = build_nominal_model(desc, "water")
    nd = nm.create_data()
    model, data = nm.pin_model, nm.pin_model.createData()
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, v, _ = _random_state(model, rng)
        _body_kinematics(nm, nd, q, v, True)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        for k, j in enumerate(nm.bodies.joint_ids.tolist()):
            np.testing.assert_allclose(nd.rotations[k], data.oMi[j].rotation, rtol=0, atol=1e-14)
            np.testing.assert_allclose(nd.positions[k], data.oMi[j].translation, rtol=0, atol=1e-14)
            np.testing.assert_allclose(nd.jacobians[k], pin.getJointJacobian(model, data, j, pin.LOCAL), rtol=0,
                                       atol=1e-13)
            np.testing.assert_allclose(nd.jacobian_rates[k], pin.getJointJacobianTimeVariation(model, data, j,
                                                                                                pin.LOCAL),
                                       rtol=0, atol=1e-12)


@pytest.mark.parametrize("medium", MEDIA)
def test_the_coriolis_pass_leaves_the_jacobians_law_terms_reads(desc, medium):
    """`law_terms` reads data.J (and data.dJ) as computeCoriolisMatrix and computeGeneralizedGravity leave them: the
    values computeJointJacobians(TimeVariation) gives, to the bit (a pinocchio upgrade that breaks it fails here)."""
    nm = build_nominal_model(desc, medium)
    model, data = nm.pin_model, nm.pin_model.createData()
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, v, _ = _random_state(model, rng)
        pin.crba(model, data, q)
        pin.computeCoriolisMatrix(model, data, q, v)
        pin.computeGeneralizedGravity(model, data, q)
        jac, jac_rate = data.J.copy(), data.dJ.copy()
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        assert jac.tobytes() == data.J.tobytes() and jac_rate.tobytes() == data.dJ.tobytes()
        pin.computeJointJacobians(model, data, q)
        assert jac.tobytes() == data.J.tobytes()


@pytest.mark.parametrize("medium", MEDIA)
def test_law_terms_with_reference_equal_to_state_is_inverse_dynamics(desc, medium):
    """docs/control.md (2.5): for ζ_s = ζ, ζ̇_s = ζ̇ the law's model part is the inverse dynamics."""
    nm = build_nominal_model(desc, medium)
    nd = nm.create_data()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v, a = _random_state(nm.pin_model, rng)
        tau = inverse_dynamics(nm, nd, q, v, a, CURRENT)
        np.testing.assert_allclose(law_terms(nm, nd, q, v, v, a, CURRENT), tau, rtol=0, atol=1e-10)
        np.testing.assert_allclose(forward_dynamics(nm, nd, q, v, tau, CURRENT), a, rtol=0, atol=1e-9)


def test_land_model_is_rnea_plus_joint_friction(desc):
    nm = build_nominal_model(desc, "land")
    nd = nm.create_data()
    q, v, a = _random_state(nm.pin_model, np.random.default_rng(2))
    expected = pin.rnea(nm.pin_model, nm.pin_model.createData(), q, v, a)
    expected[6:] += np.array([lk.viscous_friction_n_m_s for lk in desc.arm.links]) * v[6:]
    np.testing.assert_allclose(inverse_dynamics(nm, nd, q, v, a, CURRENT), expected, atol=1e-12)


def test_water_mass_matrix_symmetric_positive_and_heavier_than_rigid(desc):
    water, land = build_nominal_model(desc, "water"), build_nominal_model(desc, "land")
    q = pin.randomConfiguration(water.pin_model)
    m_w, _ = mass_and_bias(water, water.create_data(), q, np.zeros(12), CURRENT)
    m_l, _ = mass_and_bias(land, land.create_data(), q, np.zeros(12), CURRENT)
    np.testing.assert_allclose(m_w, m_w.T, atol=1e-14)
    assert np.linalg.eigvalsh(m_w - m_l).min() > -1e-12  # added mass is positive semi-definite
    assert m_w[0, 0] - m_l[0, 0] > desc.body.added_mass[0]  # hull + link added mass in surge


def test_water_kinetic_energy_is_conserved_without_dissipation(desc):
    """docs/models.md (3.3) check: gravity, buoyancy, damping, current off, τ = 0 -> ½ ζᵀ M_tot ζ constant."""
    nm = build_nominal_model(desc, "water", damping_scale=0.0)
    nm.pin_model.gravity = pin.Motion.Zero()
    nm = dataclasses.replace(nm, buoyancy_n=np.zeros_like(nm.buoyancy_n))
    nd = nm.create_data()
    q = neutral_configuration(nm.pin_model, np.zeros(3), np.array([0.0, 0.8, -1.2, 0.3, 0.6, 0.2]))
    v = np.array([0.3, -0.2, 0.1, 0.4, -0.3, 0.5, 0.8, -0.6, 0.7, 1.0, -1.2, 0.9])

    def energy(q, v):
        mass, _ = mass_and_bias(nm, nd, q, v, np.zeros(3))
        return 0.5 * v @ mass @ v

    e0 = energy(q, v)
    for _ in range(250):  # 2 s
        q, v = rk4_step(nm, nm.create_data(), q, v, np.zeros(12), np.zeros(3), DEFAULT_CONTROL_PERIOD_S)
    assert abs(energy(q, v) - e0) / e0 < 1e-8  # measured 5e-11 (docs/models.md (3.3): 4.4e-9)


def test_hydrostatic_wrench_at_rest(desc):
    """At rest in water the base rows of ĝ are Rᵀ[0, 0, W − B] (total weight and buoyancy) and their moment."""
    nm = build_nominal_model(desc, "water")
    nd = nm.create_data()
    rpy = np.array([0.2, -0.1, 0.7])
    q = neutral_configuration(nm.pin_model, np.zeros(3), np.array(desc.arm.stow_rad))
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(rpy)).coeffs()
    g = law_terms(nm, nd, q, np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(3))
    env = desc.environment
    weight = desc.total_mass_kg * env.gravity_m_s2
    buoyancy = env.water_density_kg_m3 * env.gravity_m_s2 * desc.total_volume_m3
    rot = pin.rpy.rpyToMatrix(rpy)
    np.testing.assert_allclose(g[:3], -rot.T @ np.array([0.0, 0.0, weight - buoyancy]), atol=1e-9)
    # the generalized gravity of the air model has no buoyancy: only the weight
    air = build_nominal_model(desc, "air")
    g_air = law_terms(air, air.create_data(), q, np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(3))
    np.testing.assert_allclose(g_air[:3], -rot.T @ np.array([0.0, 0.0, weight]), atol=1e-9)


def test_scales_make_a_wrong_model(desc):
    true, wrong = build_nominal_model(desc, "water"), build_nominal_model(
        desc, "water", mass_scale=0.8, added_mass_scale=0.8, damping_scale=0.7)
    q = neutral_configuration(true.pin_model, np.zeros(3), np.array(desc.arm.stow_rad))
    np.testing.assert_allclose(inertia_diagonal(wrong, q), 0.8 * inertia_diagonal(true, q), rtol=1e-12)
    np.testing.assert_allclose(wrong.quadratic_damping, 0.7 * true.quadratic_damping)
    np.testing.assert_allclose(wrong.buoyancy_n, true.buoyancy_n)  # volumes are geometry, not mass


def test_unknown_medium_is_rejected(desc):
    with pytest.raises(ValueError, match="medium"):
        build_nominal_model(desc, "space")

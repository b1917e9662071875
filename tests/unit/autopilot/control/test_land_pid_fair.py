"""The fair land PID (docs/control.md (5.5)-(5.7)) against the land SMC it is matched to.

The loop match is checked on the laws themselves: finite differences of the desired body acceleration α = [v̇, ṙ]
each law hands to the wheel realisation (read back from the realisation's model velocity after one period) give its
linear gains, hence ω_n and ζ of the linearised closed loop per channel and the cross-track poles at cruise.
"""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.base import Reference
from autopilot.control.land_pid_fair import FairLandPidController, FairLandPidParams
from autopilot.control.land_smc import LandSmcController, LandSmcParams
from autopilot.dynamics.nominal import build_nominal_model, inertia_diagonal
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S

DT = DEFAULT_CONTROL_PERIOD_S
H = 1e-5  # finite-difference step (m, rad, m/s, rad/s)
CRUISE_M_S = 0.5  # the paper land leg's peak speed


@pytest.fixture(scope="module")
def setup():
    desc = load_description()
    nm = build_nominal_model(desc, "land")
    q0 = neutral_configuration(nm.pin_model, np.array([-6.0, 0.0, 1.0]), np.array(desc.arm.stow_rad))
    return desc, nm, q0


def _yaw_quat(psi: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(psi / 2), np.cos(psi / 2)])


def _estimate(q0: np.ndarray, dx: float = 0.0, dy: float = 0.0, dpsi: float = 0.0, v: float = 0.0, r: float = 0.0,
              t: float = 0.0) -> StateEstimate:
    q = q0.copy()
    q[0] += dx
    q[1] += dy
    q[3:7] = _yaw_quat(dpsi)
    vel = np.zeros(12)
    vel[0], vel[5] = v, r
    return StateEstimate(q, vel, t)


def _cruise(q0: np.ndarray, speed: float) -> Reference:
    zero = np.zeros(6)
    return Reference.from_world(q0[:3], np.array([speed, 0.0, 0.0]), np.zeros(3), _yaw_quat(0.0), np.zeros(3),
                                np.zeros(3), q0[7:], zero, zero)


def _alpha(ctrl, ref: Reference, est: StateEstimate) -> np.ndarray:
    """α of one period: the realisation's model velocity restarts at the measurement, then moves by α DT."""
    ctrl.reset()
    ctrl.compute(ref, est)
    ctrl.compute(ref, StateEstimate(est.q, est.v, est.t + DT), saturated=True)  # the PID's ∫e stays 0
    return (ctrl.wheels.model_rates - est.v[[0, 5]]) / DT


def _slopes(ctrl, ref: Reference, q0: np.ndarray, speed: float) -> dict[str, np.ndarray]:
    """∂α/∂(e_x, e_y, e_ψ, v, r) by central differences; the estimate behind/right/left of the reference by ±H."""
    def diff(key: str) -> np.ndarray:
        base = {"v": speed}
        up, down = dict(base), dict(base)
        up[key], down[key] = base.get(key, 0.0) + H, base.get(key, 0.0) - H
        return (_alpha(ctrl, ref, _estimate(q0, **up)) - _alpha(ctrl, ref, _estimate(q0, **down))) / (2 * H)
    # e = reference − estimate (heading 0: body = world axes), so ∂/∂e = −∂/∂(estimate)
    return {"e_x": -diff("dx"), "e_y": -diff("dy"), "e_psi": -diff("dpsi"), "v": diff("v"), "r": diff("r")}


def _laws(setup):
    desc, nm, q0 = setup
    return LandSmcController(nm, desc.drives, q0), FairLandPidController(nm, desc.drives, q0)


def test_forward_and_heading_loops_have_the_smc_natural_frequency_and_damping(setup):
    desc, nm, q0 = setup
    g = inertia_diagonal(nm, q0)[[0, 5]]
    hold = Reference.hold(q0)
    loops = []
    for ctrl in _laws(setup):
        d = _slopes(ctrl, hold, q0, 0.0)
        k_p = g * np.array([d["e_x"][0], d["e_psi"][1]])  # N/m, N m/rad
        k_d = -g * np.array([d["v"][0], d["r"][1]])
        loops.append((np.sqrt(k_p / g), k_d / (2.0 * np.sqrt(k_p * g))))
    (w_smc, z_smc), (w_pid, z_pid) = loops
    np.testing.assert_allclose(w_pid, w_smc, rtol=1e-6)  # measured ≤ 1e-9
    np.testing.assert_allclose(z_pid, z_smc, rtol=1e-6)
    # (λ + Λ)(λ + K), Λ = k_x, k_ψ = 4, 6 1/s, K = k_D + layer rate = 20 1/s: ω_n = √(ΛK), ζ = (Λ + K)/(2 ω_n)
    np.testing.assert_allclose(w_smc, [np.sqrt(80.0), np.sqrt(120.0)], rtol=1e-4)
    np.testing.assert_allclose(z_smc, [24.0 / (2 * np.sqrt(80.0)), 26.0 / (2 * np.sqrt(120.0))], rtol=1e-4)


def _cross_track_poles(d: dict[str, np.ndarray], speed: float) -> np.ndarray:
    """Poles of [e_y, e_ψ, r_ref − r]: ė_y = V e_ψ, ė_ψ = r_ref − r, d/dt(r_ref − r) = −α_r (linearised at cruise)."""
    a_r = np.array([d["e_y"][1], d["e_psi"][1], -d["r"][1]])  # α_r per unit (e_y, e_ψ, r_ref − r)
    system = np.array([[0.0, speed, 0.0], [0.0, 0.0, 1.0], -a_r])
    return np.sort(np.linalg.eigvals(system).real)


def test_cross_track_fold_is_the_smc_heading_target_at_cruise(setup):
    desc, nm, q0 = setup
    ref = _cruise(q0, CRUISE_M_S)
    smc, pid = (_slopes(ctrl, ref, q0, CRUISE_M_S) for ctrl in _laws(setup))
    # the same stiffness to e_y (K_p c = K v_ref k_y = 320 1/(m s²), the fold c = v_ref k_y / k_ψ = 2.67 rad/m) and the
    # same yaw-rate damping; to e_ψ (through ė_y = v_ref e_ψ): SMC K k_ψ + v_ref² k_y = 128, PID K k_ψ + K_d c v_ref
    np.testing.assert_allclose(pid["e_y"][1], smc["e_y"][1], rtol=1e-6)
    np.testing.assert_allclose(pid["r"][1], smc["r"][1], rtol=1e-6)
    np.testing.assert_allclose([smc["e_y"][1], smc["e_psi"][1], pid["e_psi"][1]], [320.0, 128.0, 154.667], rtol=1e-4)
    # SMC (λ + K)(λ² + k_ψ λ + v² k_y): −20, −4, −2 1/s; the PID damps the cross-track harder (its D term acts on
    # e_h = e_ψ + c e_y): λ³ + 26 λ² + 154.7 λ + 160 -> −17.83, −6.86, −1.31 1/s (the same product and sum)
    np.testing.assert_allclose(_cross_track_poles(smc, CRUISE_M_S), [-20.0, -4.0, -2.0], rtol=1e-4)
    np.testing.assert_allclose(_cross_track_poles(pid, CRUISE_M_S), [-17.828, -6.865, -1.307], rtol=1e-3)


def test_integral_corner_a_decade_below_and_limited_to_the_smc_bound(setup):
    desc, nm, q0 = setup
    pid = FairLandPidController(nm, desc.drives, q0)
    smc = LandSmcParams()
    g = pid.gains
    np.testing.assert_allclose(g.k_i / g.k_p, 0.1 * np.array([smc.k_x, smc.k_psi]), rtol=1e-12)  # 1/s
    np.testing.assert_allclose(g.integral_limit, smc.k_s, rtol=0.0)
    behind = _estimate(q0, dx=-0.05)  # 5 cm behind a hold: the integral winds up to its limit and stops
    for k in range(2000):
        pid.compute(Reference.hold(q0), StateEstimate(behind.q, behind.v, k * DT))
    assert g.k_i[0] * pid.integral[0] == pytest.approx(smc.k_s[0], rel=1e-12)
    frozen = pid.integral.copy()
    pid.compute(Reference.hold(q0), StateEstimate(behind.q, behind.v, 2000 * DT), saturated=True)
    np.testing.assert_array_equal(pid.integral, frozen)
    pid.reset()
    np.testing.assert_array_equal(pid.integral, 0.0)


def test_feedforward_on_the_reference_follows_a_turn_exactly(setup):
    """On the reference (no error), the wrench is the nominal inertial terms plus the scrub at r_ref, as the SMC's."""
    desc, nm, q0 = setup
    zero = np.zeros(6)
    ref = Reference.from_world(q0[:3], np.array([0.3, 0.0, 0.0]), np.array([0.2, 0.0, 0.0]), _yaw_quat(0.0),
                               np.array([0.0, 0.0, 0.4]), np.array([0.0, 0.0, 0.1]), q0[7:], zero, zero)
    est = _estimate(q0, v=0.3, r=0.4)
    smc = LandSmcController(nm, desc.drives, q0)
    pid = FairLandPidController(nm, desc.drives, q0, FairLandPidParams(integral_ratio=0.0))
    a, b = smc.compute(ref, est), pid.compute(ref, est)
    np.testing.assert_allclose(b.wrench_body, a.wrench_body, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b.wheel_speed_rad_s, a.wheel_speed_rad_s, rtol=1e-9, atol=1e-12)

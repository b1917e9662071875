"""Land controller (MATH.md §4.3): wheel speed mapping and closed-loop tracking on skid-steer kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.base import Reference, StateEstimate, quat_to_matrix
from autopilot.control.land import LandController, LandParams, wrap_angle, yaw_of
from autopilot.dynamics.nominal import build_nominal_model, law_terms
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration

DT = 0.008
BOUND_M = 0.005  # measured 0.0026 m on the curve; without the cross-track term (k_y = 0) 0.009 m


@pytest.fixture(scope="module")
def setup():
    desc = load_description()
    nm = build_nominal_model(desc, "land")
    q0 = neutral_configuration(nm.pin_model, np.array([-6.0, 0.0, 1.0]), np.array(desc.arm.stow_rad))
    return desc, nm, q0


def _yaw_quat(psi: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(psi / 2), np.cos(psi / 2)])


def _path_reference(t: float, stow: np.ndarray) -> Reference:
    """S-curve x = -6 + 0.3 t, y = 0.5 sin(0.3 t), heading along the path (NED, z = 1 m)."""
    x, dx, ddx = -6.0 + 0.3 * t, 0.3, 0.0
    y, dy, ddy = 0.5 * np.sin(0.3 * t), 0.15 * np.cos(0.3 * t), -0.045 * np.sin(0.3 * t)
    psi = np.arctan2(dy, dx)
    r = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
    zero = np.zeros(6)
    return Reference.from_world(np.array([x, y, 1.0]), np.array([dx, dy, 0.0]), np.array([ddx, ddy, 0.0]),
                                _yaw_quat(psi), np.array([0.0, 0.0, r]), np.zeros(3), stow, zero, zero)


def _drive(controller: LandController, reference_at, q: np.ndarray, t_end: float) -> tuple[float, float]:
    """Rigid skid-steer kinematics: the wheels roll at their set-points, body speeds from a least-squares fit."""
    y_wheels = controller.wheel_y_m
    fit = np.linalg.pinv(np.column_stack([np.ones(6), -y_wheels]))
    q = q.copy()
    worst = (0.0, 0.0)
    for k in range(int(round(t_end / DT))):
        ref = reference_at(k * DT)
        psi = yaw_of(quat_to_matrix(q[3:7]))
        v_body = np.zeros(12)
        out = controller.compute(ref, StateEstimate(q, v_body, k * DT))
        v, r = fit @ (out.wheel_speed_rad_s * controller.wheel_radius_m)
        q[0] += DT * v * np.cos(psi)
        q[1] += DT * v * np.sin(psi)
        q[3:7] = _yaw_quat(psi + DT * r)
        if k * DT > t_end - 2.0:
            pos = float(np.linalg.norm(ref.q[:2] - q[:2]))
            head = abs(np.degrees(wrap_angle(yaw_of(quat_to_matrix(ref.q[3:7])) - psi)))
            worst = (max(worst[0], pos), max(worst[1], head))
    return worst


def test_wheel_speeds_follow_rigid_planar_kinematics(setup):
    desc, nm, q0 = setup
    land = LandController(nm, desc.drives, q0)
    straight = land.wheel_speeds(0.5, 0.0)
    np.testing.assert_allclose(straight, 0.5 / desc.drives.wheel_radius_m)
    turn = land.wheel_speeds(0.0, 0.4)  # yaw right (about +z down): the y > 0 (starboard) wheels roll back
    y = desc.drives.unit_positions_m()[:, 1]
    np.testing.assert_allclose(turn, -0.4 * y / desc.drives.wheel_radius_m)
    assert np.all(turn[y > 0] < 0) and np.all(turn[y < 0] > 0)


def test_wheel_speed_clamp_keeps_the_turn_radius(setup):
    desc, nm, q0 = setup
    land = LandController(nm, desc.drives, q0)
    fast = land.wheel_speeds(5.0, 3.0)
    assert np.max(np.abs(fast)) == pytest.approx(desc.drives.wheel_max_speed_rad_s)
    np.testing.assert_allclose(fast / fast[0], land.wheel_speeds(0.5, 0.3) / land.wheel_speeds(0.5, 0.3)[0])


def test_tracks_the_paper_land_leg_from_an_offset(setup):
    """[-6, 0] -> [-2, 0] m in 12 s (smooth-step), starting 0.1 m aside and 5 deg off."""
    desc, nm, q0 = setup
    stow = np.array(desc.arm.stow_rad)

    def reference(t):
        s = np.clip(t / 12.0, 0.0, 1.0)
        blend, rate, acc = 3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / 12.0, (6 - 12 * s) / 144.0
        zero = np.zeros(6)
        return Reference.from_world(np.array([-6.0 + 4.0 * blend, 0.0, 1.0]), np.array([4.0 * rate, 0.0, 0.0]),
                                    np.array([4.0 * acc, 0.0, 0.0]), _yaw_quat(0.0), np.zeros(3), np.zeros(3),
                                    stow, zero, zero)

    start = q0.copy()
    start[1] += 0.1
    start[3:7] = _yaw_quat(np.radians(5.0))
    pos, head = _drive(LandController(nm, desc.drives, q0), reference, start, 14.0)
    assert pos < BOUND_M and head < 1.0, (pos, head)


def test_tracks_a_curved_path(setup):
    desc, nm, q0 = setup
    stow = np.array(desc.arm.stow_rad)
    start = q0.copy()
    start[:2] = [-6.05, 0.05]
    pos, head = _drive(LandController(nm, desc.drives, q0), lambda t: _path_reference(t, stow), start, 20.0)
    assert pos < BOUND_M and head < 1.0, (pos, head)


def test_arm_is_held_with_gravity_feed_forward(setup):
    desc, nm, q0 = setup
    land = LandController(nm, desc.drives, q0, LandParams())
    out = land.compute(Reference.hold(q0), StateEstimate(q0, np.zeros(12)))
    zero = np.zeros(12)
    g = law_terms(nm, nm.create_data(), q0, zero, zero, zero, np.zeros(3))
    np.testing.assert_allclose(out.joint_torque, g[6:], atol=1e-12)
    np.testing.assert_allclose(out.wheel_speed_rad_s, 0.0, atol=1e-12)

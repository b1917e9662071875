"""Test harness: an RK4 plant on a NominalModel (ZOH control), a smooth reference and the error metrics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from autopilot.control.base import ControlOutput, Reference, quat_error
from autopilot.dynamics.nominal import NominalModel, build_nominal_model, forward_dynamics
from autopilot.estimation.base import StateEstimate
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from sitl import integrator


def rk4_step(plant: NominalModel, data, q, v, tau, current, dt):
    """One RK4 step of the nominal model (sitl.integrator.rk4_step), τ held constant."""
    q_next, v_next, _ = integrator.rk4_step(plant.pin_model, q, v, dt,
                                            lambda qq, vv: forward_dynamics(plant, data, qq, vv, tau, current))
    return q_next, v_next


def _rotation(t: float, yaw_amp: float, tilt_amp: float) -> np.ndarray:
    yaw, pitch, roll = yaw_amp * np.sin(0.4 * t), tilt_amp * np.sin(0.7 * t), tilt_amp * np.sin(0.5 * t + 0.3)
    return pin.rpy.rpyToMatrix(roll, pitch, yaw)


def _omega(t: float, h: float, yaw_amp: float, tilt_amp: float) -> np.ndarray:
    return pin.log3(_rotation(t - h, yaw_amp, tilt_amp).T @ _rotation(t + h, yaw_amp, tilt_amp)) / (2 * h)


def smooth_reference(t: float, p0: np.ndarray, q_arm0: np.ndarray, *, pos_amp: float = 0.5, yaw_amp: float = 0.5,
                     tilt_amp: float = 0.05, joint_amp: float = 0.3) -> Reference:
    """Sinusoids in position, yaw, roll/pitch and joints; consistent (q_d, v_d, a_d) (ω_d, ω̇_d by differences)."""
    w = np.array([0.5, 0.3, 0.4])
    p = p0 + pos_amp * np.sin(w * t)
    dp = pos_amp * w * np.cos(w * t)
    ddp = -pos_amp * w * w * np.sin(w * t)
    rot = _rotation(t, yaw_amp, tilt_amp)
    omega = _omega(t, 1e-5, yaw_amp, tilt_amp)
    omega_dot = (_omega(t + 1e-4, 1e-5, yaw_amp, tilt_amp) - _omega(t - 1e-4, 1e-5, yaw_amp, tilt_amp)) / 2e-4
    wq = np.array([0.6, 0.5, 0.7, 0.9, 0.8, 1.0])
    qa = q_arm0 + joint_amp * np.sin(wq * t)
    dqa = joint_amp * wq * np.cos(wq * t)
    ddqa = -joint_amp * wq * wq * np.sin(wq * t)
    quat = pin.Quaternion(rot).coeffs()
    return Reference.from_world(p, dp, ddp, quat, omega, omega_dot, qa, dqa, ddqa)


def errors(reference: Reference, q: np.ndarray) -> tuple[float, float, float]:
    """(position error m, attitude error deg, max joint error deg)."""
    _, eps = quat_error(q[3:7], reference.q[3:7])
    att = np.degrees(2.0 * np.arcsin(min(1.0, float(np.linalg.norm(eps)))))
    return (float(np.linalg.norm(reference.q[:3] - q[:3])), att,
            float(np.degrees(np.max(np.abs(reference.q[7:] - q[7:])))))


def run(controller, plant: NominalModel, reference_at, q0, v0, *, t_end: float, dt: float = DEFAULT_CONTROL_PERIOD_S,
        current=(0.0, 0.0, 0.0), t_settle: float = 0.0, on_output=None):
    """Close the loop; returns the max (pos m, att deg, joint deg) errors for t >= t_settle."""
    data = plant.create_data()
    current = np.asarray(current, float)
    q, v = np.array(q0, float), np.array(v0, float)
    worst = np.zeros(3)
    for k in range(int(round(t_end / dt))):
        t = k * dt
        ref = reference_at(t)
        if t >= t_settle:
            worst = np.maximum(worst, errors(ref, q))
        out: ControlOutput = controller.compute(ref, StateEstimate(q, v, t))
        if on_output is not None:
            on_output(out)
        q, v = rk4_step(plant, data, q, v, np.r_[out.wrench_body, out.joint_torque], current, dt)
        if not np.all(np.isfinite(v)):
            raise FloatingPointError(f"plant diverged at t = {t:.3f} s")
    return tuple(worst)


ARM_WORK = np.array([0.0, 0.8, -1.2, 0.3, 0.6, 0.2])  # a working pose clear of the joint limits
P0 = np.array([0.0, 0.0, 2.0])  # NED start position of the SMC tracking tests (m)


def offset_state(q0: np.ndarray) -> np.ndarray:
    """Initial state away from the reference: 0.12 m, about 6 deg, 0.05 rad per joint."""
    q = q0.copy()
    q[:3] += [0.1, -0.05, 0.05]
    q[3:7] = [0.03, -0.04, 0.02, 1.0]
    q[3:7] /= np.linalg.norm(q[3:7])
    q[7:] += 0.05
    return q


def air_model_at_stow() -> tuple[NominalModel, np.ndarray]:
    """The nominal air model of the shipped vehicle and its configuration 3 m up with the arm stowed."""
    desc = load_description()
    nm = build_nominal_model(desc, "air")
    return nm, neutral_configuration(nm.pin_model, np.array([0.0, 0.0, -3.0]), np.array(desc.arm.stow_rad))

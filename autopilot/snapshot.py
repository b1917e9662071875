"""Estimate + commander + navigator (+ the plant's battery report) → the `VehicleSnapshot` the GCS reports.

World NED, body FRD; quaternions leave here as w, x, y, z (pinocchio stores x, y, z, w). The end effector's
pose and twist (world NED, at the EE frame origin) come from one first-order forward-kinematics pass of the
vehicle + arm model at the estimate's (q, v): per step the compiled `EndEffectorKinematics` (the same pass, and
the pose at the reference configuration for the recorder, in one call; pinocchio's values to the bit), else
pinocchio's (`end_effector_state`). "Landed" is the one rule `autopilot.modes.domain.landed`.
Health follows the filter (docs/mavlink.md §7): the global position is healthy when the filter has converged
with a GPS fix; under water (submerged at least DOM_SWIM_SUBM) the DVL / acoustic fix are the local position
source, healthy when the filter has converged; the AHRS is healthy with a converged attitude.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from autopilot import vehicle_api as api
from autopilot.estimation.base import VehicleEstimate
from autopilot.modes import navigation as nav
from autopilot.modes.domain import landed
from autopilot.modes.navigation import Domain
from autopilot.modes.transition import TransitionState
from autopilot.navigation.navigator import Navigator
from autopilot.stack import StackOutput
from autopilot.vehicle._kernels import end_effector_kinematics
from autopilot.vehicle.rigid_body import EE_FRAME, chain_joint_placements
from mav_bridge.hil import BatteryStatus

ESTIMATOR_ATTITUDE = 1  # ESTIMATOR_STATUS_FLAGS: the attitude estimate is good
UNKNOWN_BATTERY = api.Battery(math.nan, math.nan, math.nan, math.nan)


def _vec(a) -> tuple:
    """A float vector as a tuple of Python floats (one `tolist`, no per-element conversion)."""
    return tuple(np.asarray(a, dtype=float).tolist())


def battery_of(status: BatteryStatus | None) -> api.Battery:
    """The plant's BATTERY_STATUS as the GCS battery (unknown when the plant sends none)."""
    if status is None:
        return UNKNOWN_BATTERY
    return api.Battery(status.voltage_v, status.current_a, status.consumed_mah, status.remaining)


def end_effector_state(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> api.EndEffectorState:
    """EE pose and twist (linear, angular; world NED) at configuration q and velocity v (fills `data`)."""
    frame = model.getFrameId(EE_FRAME)
    pin.forwardKinematics(model, data, q, v)
    placement = pin.updateFramePlacement(model, data, frame)
    twist = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED).vector.tolist()  # [linear, angular]
    x, y, z, w = pin.Quaternion(placement.rotation).coeffs().tolist()
    return api.EndEffectorState(tuple(placement.translation.tolist()), (w, x, y, z), tuple(twist[:3]),
                                tuple(twist[3:]))


class EndEffectorKinematics:
    """The end effector's pose and twist at (q, v) and its pose at a second configuration (the reference), in one
    compiled pass (`_kernels.end_effector_kinematics`): the values `end_effector_state` and
    `rigid_body.end_effector_pose` compute with pinocchio, to the bit, without their Python objects.

    Needs the model's layout (a free flyer, then a serial chain of revolute-z joints, the EE frame on the last one);
    compiles (or loads from numba's cache) on construction."""

    POSE, TWIST, REF_POSE = slice(0, 7), slice(7, 13), slice(13, 20)  # of `evaluate`'s list

    def __init__(self, model: pin.Model) -> None:
        self._placement_rot, self._placement_pos = chain_joint_placements(model)
        frame = model.frames[model.getFrameId(EE_FRAME)]
        if frame.parentJoint != model.njoints - 1:
            raise ValueError(f"the EE frame must be on the last joint, got joint {frame.parentJoint}")
        self._frame_rot = np.array(frame.placement.rotation)
        self._frame_pos = np.array(frame.placement.translation)
        n = model.njoints - 1  # bodies: the base and the arm links
        self._rot, self._pos, self._local = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
        self._out = np.empty(20)
        self.base_rotation = np.empty((3, 3))  # body FRD -> NED at the last `evaluate`'s q
        q = pin.neutral(model)
        self.evaluate(q, np.zeros(model.nv), q)  # compile now, not in the first control step

    def evaluate(self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray) -> list[float]:
        """[p_ned (3), quat x, y, z, w (4)] and twist [linear (3), angular (3); world NED axes, at the EE origin] at
        (q, v), then [p_ned, quat x, y, z, w] at `q_ref` (`POSE`, `TWIST`, `REF_POSE`); float64 arrays. Also sets
        `base_rotation` (the values of pinocchio's Quaternion(q).toRotationMatrix())."""
        end_effector_kinematics(q, v, q_ref, self._placement_rot, self._placement_pos, self._frame_rot,
                                self._frame_pos, self._rot, self._pos, self._local, self._out, self.base_rotation)
        return self._out.tolist()


def ee_state_of(values: list[float]) -> api.EndEffectorState:
    """The `EndEffectorState` of `EndEffectorKinematics.evaluate`'s pose and twist."""
    px, py, pz, x, y, z, w, vx, vy, vz, wx, wy, wz = values[:13]
    return api.EndEffectorState((px, py, pz), (w, x, y, z), (vx, vy, vz), (wx, wy, wz))


def landed_state(domain: Domain, mode: nav.NavMode, landed_now: bool) -> api.LandedState:
    """MAV_LANDED_STATE from the domain, the mode and the one landed rule."""
    if domain != Domain.FLY:
        return api.LandedState.ON_GROUND  # wheels or hull: never "in air" for the GCS
    if landed_now:
        return api.LandedState.TAKEOFF if mode == nav.TAKEOFF else api.LandedState.ON_GROUND
    if mode == nav.TAKEOFF:
        return api.LandedState.TAKEOFF
    return api.LandedState.LANDING if mode == nav.LAND else api.LandedState.IN_AIR


def sensor_health(est: VehicleEstimate, navigator: Navigator, battery: api.Battery) -> api.SensorHealth:
    """SYS_STATUS health from the filter's status, the GPS fix, the water detector and the pre-arm check."""
    return api.SensorHealth(**_health_fields(est, navigator, battery))


def _health_fields(est: VehicleEstimate, navigator: Navigator, battery: api.Battery) -> dict:
    """The `SensorHealth` fields `sensor_health` sets."""
    status = est.status
    under_water = est.submerged_fraction >= navigator.params.get("DOM_SWIM_SUBM")
    prearm = navigator.prearm_failure()
    return dict(gps=bool(est.gps_fix), global_position=status.converged and bool(est.gps_fix),
                local_position_source=under_water, local_position=under_water and status.converged,
                ahrs=status.converged or bool(status.flags & ESTIMATOR_ATTITUDE),
                battery=not (battery.remaining < navigator.params.get("BAT_CRIT_THR")), prearm=prearm is None,
                prearm_reason=prearm or "")


class SnapshotBuilder:
    """Builds one loop's snapshots (`build_snapshot`); the health is the previous step's object while its fields are
    the same (then the GCS side's change tests on it are identity tests), so a step builds only what changed."""

    def __init__(self, navigator: Navigator, fk_model: pin.Model, fk_data: pin.Data, estimator_name: str = "truth"):
        self.navigator = navigator
        self.fk_model, self.fk_data = fk_model, fk_data
        self.estimator_name = estimator_name
        self._health_key: tuple | None = None
        self._health: api.SensorHealth | None = None

    def health(self, est: VehicleEstimate, battery: api.Battery) -> api.SensorHealth:
        """`sensor_health`, the previous object when its fields are unchanged."""
        fields = _health_fields(est, self.navigator, battery)
        key = tuple(fields.values())
        if key != self._health_key:
            self._health_key, self._health = key, api.SensorHealth(**fields)
        return self._health

    def build(self, est: VehicleEstimate, out: StackOutput | None, battery: api.Battery,
              ee: api.EndEffectorState | None = None, rotation: np.ndarray | None = None) -> api.VehicleSnapshot:
        """The snapshot of `est` (vehicle time `est.t`) and the stack's output `out`; `ee`: the end effector's state
        at the estimate's (q, v), `rotation`: the base's rotation (body FRD -> NED, C order, as
        `EndEffectorKinematics.base_rotation`) at its q, when the caller has them already (else computed here)."""
        navigator = self.navigator
        c = navigator.commander
        q, v = est.state.q, est.state.v
        ql, vl = q.tolist(), v.tolist()
        rot = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix() if rotation is None else rotation
        transition = None
        if c.transition is not None:
            transition = api.DomainTransition(c.transition.target, api.TransitionState.IN_PROGRESS,
                                              c.transition.progress)
        elif c.last_transition_state in (TransitionState.DONE, TransitionState.FAILED):
            transition = api.DomainTransition(c.domain, api.TransitionState(int(c.last_transition_state)),
                                              1.0 if c.last_transition_state == TransitionState.DONE else 0.0)
        throttle = 0.0 if out is None else float(np.add.reduce(np.abs(out.motor))) / out.motor.size  # np.mean
        thrust = (0.0,) * 6 if out is None else _vec(out.thrust_n)
        landed_now = landed(c.domain, est.in_contact, est.submerged_fraction)
        ex = navigator.mission
        return api.VehicleSnapshot(
            time_s=est.t, position_ned_m=tuple(ql[:3]), velocity_ned_m_s=_vec(rot @ v[:3]),
            q_wxyz=(ql[6], ql[3], ql[4], ql[5]), angular_velocity_frd_rad_s=tuple(vl[3:6]),
            armed=c.armed, domain=c.domain, nav_mode=navigator.mode,
            landed_state=landed_state(c.domain, navigator.mode, landed_now), ground_contact=est.in_contact,
            submerged_fraction=float(est.submerged_fraction), home=navigator.home, battery=battery,
            health=self.health(est, battery),
            joints=api.JointStates(tuple(ql[7:]), tuple(vl[6:]), _vec(est.joint_effort_n_m)),
            drives=api.DriveStates(_vec(est.bevel_rad), _vec(est.motor_speed_rad_s), thrust,
                                   tuple(map(int, est.role))),
            ee=end_effector_state(self.fk_model, self.fk_data, q, v) if ee is None else ee,
            transition=transition, intended_nav_mode=navigator.intended_mode(),
            mission_current_seq=ex.current, mission_reached_seq=ex.reached, mission_state=ex.mission_state(),
            throttle=throttle, estimator=est.status, estimator_name=self.estimator_name)


def build_snapshot(est: VehicleEstimate, navigator: Navigator, out: StackOutput | None, battery: api.Battery,
                   fk_model: pin.Model, fk_data: pin.Data, estimator_name: str = "truth",
                   ee: api.EndEffectorState | None = None) -> api.VehicleSnapshot:
    """One step's snapshot (vehicle time `est.t`); `fk_model` is the vehicle + arm model, `fk_data` its data,
    `estimator_name` the `Estimator.name` that made `est`; `ee`: the end effector's state at the estimate's
    (q, v) when the caller has it already (else computed here). A loop keeps a `SnapshotBuilder` instead."""
    return SnapshotBuilder(navigator, fk_model, fk_data, estimator_name).build(est, out, battery, ee)

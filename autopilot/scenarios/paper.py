"""Scenario `paper`: the three-domain mission of Yu & Chen (docs/paper.md §2), flown through the real processes.

Paper frame -> world (NED, the "amphibious" world of autopilot/vehicle/worlds.toml, which the plant builds
too; its land start (-6, 0) is the paper's): a pure translation, so distances, durations and the current are
kept. The paper's frame is z-down (Antonelli/Fossen); its land phase runs at z = 1 on
the ground, so paper z = 1 maps to the measured resting height of the vehicle on its wheels and paper
(x, y) = (-6, 0) to the measured start position:  p_world = p_paper + (x0 + 6, y0, z_rest - 1).
  land  (12 s, scored): vehicle [-6, 0, 1] -> [-2, 0, 1] on the plateau, heading 0 (DRIVE, wheels);
  DRIVE -> FLY on the ground (bevels to rotors), then
  air   (30 s, scored): vehicle [-2, 0, 1] -> [0, 0, 0], i.e. 2 m on and 1 m up (FLY, arm locked);
  transfer (not scored): fly out over the basin, hover just above the water, touch down with the motors
        off, FLY -> SWIM held level at entry depth first (docs/paper.md §3.1), submerge to `work_depth_m`,
        unfold the arm to `q_work` (the paper does not time these steps);
  water (30 s, scored): end effector from its start pose e0 to e0 + [2.5, -0.5, -0.2] m with constant
        orientation, vehicle hovering in 0-5 s and 13-20 s (only the arm moves) [paper]. The paper gives
        only the end points; the intermediate waypoints below [assume] keep the hover-window motion
        within the arm's reach. The current [0.35, 0.1, 0] m/s is set in the plant and unknown to the
        controller.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from autopilot.commander import Commander
from autopilot.estimation.base import VehicleEstimate
from autopilot.guidance.tasks import (
    EndEffectorTask,
    HoldTask,
    JointTrajectoryTask,
    VehicleTrajectoryTask,
    end_effector_path,
    end_effector_start,
    level_quaternion,
)
from autopilot.ik.solver import IkSolver
from autopilot.ik.wpi import build_ik_model
from autopilot.modes.transition import TransitionState, level_and_still
from autopilot.trajectory.orientation import PoseSample, PoseTrajectory, YawTrajectory
from autopilot.trajectory.spline import SplineTrajectory
from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.domains import Domain
from autopilot.vehicle.worlds import world_geometry

log = logging.getLogger(__name__)

CURRENT_NED_M_S = (0.35, 0.1, 0.0)  # [paper]
WORLD = world_geometry("amphibious")
SCORED_PHASES = ("land", "air", "water")  # the phases the paper reports errors for (docs/paper.md §2)


@dataclass(frozen=True)
class PaperPlan:
    """Phase timings and geometry (s, m, rad)."""

    settle_s: float = 1.0
    land_s: float = 12.0
    air_s: float = 30.0
    water_s: float = 30.0
    land_paper: tuple = ((-6.0, 0.0, 1.0), (-2.0, 0.0, 1.0))
    air_paper: tuple = ((-2.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    ee_times_s: tuple = (0.0, 5.0, 13.0, 20.0, 30.0)
    ee_offsets_m: tuple = ((0.0, 0.0, 0.0), (0.12, -0.03, -0.03), (1.15, -0.23, -0.10), (1.40, -0.28, -0.13),
                           (2.5, -0.5, -0.2))
    hover_windows_s: tuple = ((0.0, 5.0), (13.0, 20.0))
    water_surface_z: float = WORLD.water_surface_z  # the world's surface (NED z)
    water_xy: tuple = WORLD.water_entry_xy  # where to come down onto the water, over the deep basin
    transfer_s: float = 12.0
    descend_s: float = 8.0
    submerge_s: float = 8.0
    work_depth_m: float = 1.2  # CG depth below the surface for the water phase
    deploy_s: float = 5.0
    q_work: tuple = (0.0, 1.5, -0.25, 0.0, -1.2, 0.0)  # wrist under the hull, 0.43 rad from every limit
    posture_gain: float = 0.5  # IK null-space pull towards q_work (1/s)
    swim_submerged_fraction: float = 0.6
    # water entry (docs/paper.md §3.1): hover with the drive units clear of the water, level, then motors off
    entry_depth_m: float = 1.0  # CG depth of the hold before and after the bevel turn: floating up and tilting
    # while the bevels turn (up to ~0.5 m, 40-70 deg) leaves every unit hub under water (a thruster, docs/drives.md §2)
    entry_hover_height_m: float = 0.13  # CG above the surface: unit hubs > one wheel radius above it (dry)
    entry_settle_s: float = 1.0  # least hover time before the touchdown
    entry_speed_m_s: float = 0.05  # sink rate of the touchdown, from the hover until the hull touches the water
    entry_timeout_s: float = 6.0  # longest wait for the hover (or, in the water, the re-levelling) to settle
    phase_timeout_s: float = 60.0  # vehicle time after which an unscored phase that has not ended aborts the script
    # (e.g. a vehicle lost in the air that comes down on land waits in "drop" for a water it never reaches)


class RecentSamplesTrajectory(PoseTrajectory):
    """A `PoseTrajectory` that keeps its last two samples by time: the end-effector task samples its step's
    time and the next, then the recorder's `ee_target` asks for the step's time again (same float, same
    sample object, no second spline evaluation)."""

    def __init__(self, trajectory: PoseTrajectory) -> None:
        super().__init__(trajectory.position, trajectory.attitude)
        self._recent: dict[float, PoseSample] = {}

    def sample(self, t_s: float) -> PoseSample:
        s = self._recent.get(t_s)
        if s is None:
            s = super().sample(t_s)
            if len(self._recent) >= 2:
                del self._recent[next(iter(self._recent))]
            self._recent[t_s] = s
        return s


class PaperScript:
    """Drives the commander through the phases; `phase` labels each recorded step."""

    def __init__(self, desc: VehicleDescription, plan: PaperPlan | None = None, *, dt_s: float,
                 ik_method: str = "wpi+exact"):
        """`dt_s`: the autopilot's control period (s), the step of the IK and of the end-effector task."""
        self.desc = desc
        self.plan = plan or PaperPlan()
        self.dt_s = dt_s
        self.ik_method = ik_method
        self.phase = "start"
        self.finished = False
        self._t0 = 0.0
        self._offset = np.zeros(3)
        self._ee_task: EndEffectorTask | None = None
        self._q_stow = np.array(desc.arm.stow_rad)

    # --- helpers ---------------------------------------------------------------------------------------
    def _enter(self, phase: str, t: float) -> None:
        log.info("paper scenario: phase %s at t = %.3f s", phase, t)
        self.phase, self._t0 = phase, t

    def _vehicle_path(self, t: float, points: list, duration: float, name: str) -> VehicleTrajectoryTask:
        times = np.linspace(0.0, duration, len(points))
        traj = PoseTrajectory(SplineTrajectory(times, np.asarray(points, dtype=float)),
                              YawTrajectory(np.array([0.0, duration]), np.zeros(2)))
        return VehicleTrajectoryTask(traj, self._q_stow, t, name)

    def ee_target(self, t_s: float) -> np.ndarray | None:
        if self.phase != "water" or self._ee_task is None:
            return None
        s = self._ee_task.target(t_s)
        return np.concatenate((s.position, pin.Quaternion(s.rotation).coeffs()))

    # --- the sequence ------------------------------------------------------------------------------------
    def update(self, est: VehicleEstimate, cmd: Commander) -> None:
        t, p, plan = est.t, est.position_ned, self.plan
        elapsed = t - self._t0
        if self.phase not in SCORED_PHASES + ("start", "done", "failed") and elapsed > plan.phase_timeout_s:
            return self._fail(f"phase {self.phase} has not ended after {plan.phase_timeout_s:g} s")
        if self.phase == "start":
            if cmd.arm().allowed:
                self._enter("settle", t)
        elif self.phase == "settle" and elapsed >= plan.settle_s:
            land = np.asarray(plan.land_paper, dtype=float)
            self._offset = np.array([p[0] - land[0, 0], p[1] - land[0, 1], p[2] - land[0, 2]])
            cmd.start_task(self._vehicle_path(t, list(land + self._offset), plan.land_s, "land"))
            self._enter("land", t)
        elif self.phase == "land" and cmd.task.done(t):
            cmd.request_domain(Domain.FLY)
            self._enter("to_fly", t)
        elif self.phase == "to_fly" and cmd.transition is None:
            if cmd.domain != Domain.FLY:
                return self._fail("DRIVE -> FLY transition failed")
            air = np.asarray(plan.air_paper, dtype=float) + self._offset
            cmd.start_task(self._vehicle_path(t, list(air), plan.air_s, "air"))
            self._enter("air", t)
        elif self.phase == "air" and cmd.task.done(t):
            end = np.asarray(plan.air_paper[-1], dtype=float) + self._offset
            over = np.array([plan.water_xy[0], plan.water_xy[1], end[2]])
            cmd.start_task(self._vehicle_path(t, [end, over], plan.transfer_s, "transfer"))
            self._enter("transfer", t)
        elif self.phase == "transfer" and cmd.task.done(t):
            x, y = plan.water_xy
            down = [[x, y, p[2]], [x, y, plan.water_surface_z - plan.entry_hover_height_m]]
            cmd.start_task(self._vehicle_path(t, down, plan.descend_s, "descend"))
            self._enter("descend", t)
        elif self.phase == "descend" and cmd.task.done(t):
            self._enter("hover", t)
        elif self.phase == "hover" and elapsed >= plan.entry_settle_s and (self._steady(est, cmd)
                                                                           or elapsed >= plan.entry_timeout_s):
            touch = [p[0], p[1], plan.water_surface_z]  # CG at the surface: the hull is half in
            if touch[2] - p[2] < plan.entry_speed_m_s * self.dt_s:
                self._drop(t, cmd)  # already down at the surface (a heavy draw sank in the hover): no sink to fly
            else:
                duration = (touch[2] - p[2]) / plan.entry_speed_m_s
                cmd.start_task(self._vehicle_path(t, [list(p), touch, touch], duration, "touchdown"))
                self._enter("touchdown", t)
        elif self.phase == "touchdown" and (est.submerged_fraction > 0.0 or cmd.task.done(t)):
            self._drop(t, cmd)
        elif self.phase == "drop" and est.submerged_fraction >= plan.swim_submerged_fraction:
            if cmd.request_domain(Domain.SWIM).allowed:  # re-armed: the SWIM law holds the vehicle at entry depth
                cmd.arm()  # on the FLY bevels until level and still, then the bevels turn
                q = cmd.task.reference(t).q.copy()
                q[2] = max(p[2], plan.water_surface_z + plan.entry_depth_m)
                cmd.start_task(HoldTask(q))
                self._enter("to_swim", t)
        elif self.phase == "to_swim" and cmd.transition is None:
            if cmd.domain != Domain.SWIM:
                return self._fail("FLY -> SWIM transition failed")
            self._enter("level", t)  # the hold at entry depth goes on until the vehicle is level and still
        elif self.phase == "level" and (self._steady(est, cmd) or elapsed >= plan.entry_timeout_s):
            x, y = plan.water_xy
            dive = [[p[0], p[1], p[2]], [x, y, plan.water_surface_z + plan.work_depth_m]]
            cmd.start_task(self._vehicle_path(t, dive, plan.submerge_s, "submerge"))
            self._enter("submerge", t)
        elif self.phase == "submerge" and cmd.task.done(t):
            q_vehicle = np.r_[cmd.task.reference(t).q[:3], level_quaternion(0.0)]
            joints = SplineTrajectory(np.array([0.0, plan.deploy_s]), np.vstack([self._q_stow, plan.q_work]))
            cmd.start_task(JointTrajectoryTask(joints, q_vehicle, t, "deploy"))
            self._enter("deploy", t)
        elif self.phase == "deploy" and cmd.task.done(t):
            self._start_water(t, cmd.task.reference(t).q, cmd)
        elif self.phase == "water" and cmd.task.done(t):
            self._enter("done", t)
        elif self.phase == "done" and elapsed >= 1.0:
            self.finished = True
        if cmd.last_transition_state == TransitionState.FAILED and self.phase.startswith("to_"):
            self._fail("domain transition failed")

    @staticmethod
    def _steady(est: VehicleEstimate, cmd: Commander) -> bool:
        """Level and still by the transition settings' bounds (`level_and_still`)."""
        return level_and_still(est, cmd.transition_settings)

    def _start_water(self, t: float, q0: np.ndarray, cmd: Commander) -> None:
        plan = self.plan
        ik = build_ik_model(self.desc, self.dt_s, posture_rad=plan.q_work, posture_gain=plan.posture_gain)
        traj = RecentSamplesTrajectory(water_trajectory(plan, ik.model, q0))
        solver = IkSolver(ik, q0, self.ik_method)
        self._ee_task = EndEffectorTask(traj, solver, t, self.dt_s, plan.hover_windows_s, "water")
        cmd.start_task(self._ee_task)
        self._enter("water", t)

    def _drop(self, t: float, cmd: Commander) -> None:
        cmd.disarm()  # motors off as the hull touches: it settles in level, the rotors never run in the water
        self._enter("drop", t)

    def _fail(self, why: str) -> None:
        log.error("paper scenario aborted: %s", why)
        self.phase = "failed"
        self.finished = True


def water_trajectory(plan: PaperPlan, model: pin.Model, q0: np.ndarray) -> PoseTrajectory:
    """The water phase's end-effector path: from the EE pose at q0 through `plan.ee_offsets_m` at
    `plan.ee_times_s`, attitude held (the paper's Fig. 10 task, expressed relative to the start pose)."""
    p0, rot0 = end_effector_start(model, q0)
    return end_effector_path(plan.ee_times_s, p0 + np.asarray(plan.ee_offsets_m, dtype=float), rot0)

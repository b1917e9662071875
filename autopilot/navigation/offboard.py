"""OFFBOARD and MANUAL/POSCTL set-point tasks: which task tracks the client's set-points or sticks, and switching.

OFFBOARD tracks SET_POSITION_TARGET_* with a `SetpointTask` and SET_ATTITUDE_TARGET with an `AttitudeTask`
(FLY and SWIM; refused in DRIVE, where a rover has no attitude or thrust to give); a new set-point of the
other kind switches the task. MANUAL/POSCTL move a `SetpointTask` by the sticks. Each task starts from where
the vehicle is (level, arm stowed outside SWIM). World NED, body FRD, vehicle time (s).
"""

from __future__ import annotations

from collections.abc import Callable

from autopilot.commander import Commander
from autopilot.estimation.base import VehicleEstimate
from autopilot.guidance.attitude import AttitudeTask
from autopilot.guidance.motion import SetpointTask
from autopilot.modes.navigation import Domain
from autopilot.navigation.plans import PlanContext, q_here
from autopilot.stack import max_collective_n
from autopilot.vehicle_api import AttitudeSetpoint, Outcome, Setpoint, StickInput


class SetpointSwitch:
    """The set-point task of OFFBOARD / MANUAL / POSCTL, the last offboard set-point and the last sticks."""

    def __init__(self, commander: Commander, announce: Callable[[str], None]):
        self.c = commander
        self.announce = announce
        self.task: SetpointTask | AttitudeTask | None = None
        self._attitude_refused = False
        self._sticks: StickInput | None = None
        self._last_setpoint: Setpoint | AttitudeSetpoint | None = None

    def clear(self) -> None:
        """No set-point task (another mode took over)."""
        self.task = None

    def start_manual(self, ctx: PlanContext, est: VehicleEstimate) -> None:
        """MANUAL/POSCTL: a set-point task at the current pose, moved by the sticks."""
        self.task = SetpointTask.at(q_here(ctx, est), ctx.speed_m_s)
        self.c.start_task(self.task)

    def start_offboard(self, ctx: PlanContext, est: VehicleEstimate) -> None:
        """OFFBOARD task from where the vehicle is: an AttitudeTask for attitude set-points, else a SetpointTask."""
        sp = self._last_setpoint
        if isinstance(sp, AttitudeSetpoint) and ctx.domain == Domain.DRIVE:
            sp = None  # e.g. OFFBOARD asked with a domain change to DRIVE: hold until a position set-point comes
        if isinstance(sp, AttitudeSetpoint):
            q = est.state.q.copy()
            if ctx.domain != Domain.SWIM:
                q[7:] = ctx.q_stow_rad
            self.task = AttitudeTask(q, max_collective_n(self.c.desc, ctx.domain), ctx.domain)
        else:
            self.task = SetpointTask.at(q_here(ctx, est), ctx.speed_m_s)
        if sp is not None:
            self.task.set_target(sp)
        self.c.start_task(self.task)

    def set_setpoint(self, setpoint: Setpoint | AttitudeSetpoint, ctx: PlanContext, est: VehicleEstimate | None,
                     offboard: bool) -> Outcome | None:
        """Take an offboard set-point; while in OFFBOARD (`offboard`) track it, switching the task if its kind changed.

        SET_ATTITUDE_TARGET is refused in DRIVE: announced once per refused stream, and a refused set-point does
        not keep OFFBOARD alive (the returned Outcome tells the GCS side).
        """
        attitude = isinstance(setpoint, AttitudeSetpoint)
        if attitude and ctx.domain == Domain.DRIVE:
            if not self._attitude_refused:
                self.announce("SET_ATTITUDE_TARGET denied in DRIVE (use SET_POSITION_TARGET_*)")
            self._attitude_refused = True
            return Outcome.denied("attitude set-points need FLY or SWIM")
        self._attitude_refused = False
        self._last_setpoint = setpoint
        if offboard and est is not None:
            if self.task is None or isinstance(self.task, AttitudeTask) != attitude:
                self.start_offboard(ctx, est)
            else:
                self.task.set_target(setpoint)
        return None

    def set_sticks(self, sticks: StickInput) -> None:
        self._sticks = sticks

    def step(self, est: VehicleEstimate, manual: bool, dt_s: float) -> None:
        """Once per control step: sticks into the MANUAL/POSCTL task, then advance the task the commander runs."""
        if self.task is None:
            return
        if manual:
            self.task.set_sticks(self._sticks, est, self.c.domain)
        if self.c.task is not self.task:
            return
        if isinstance(self.task, AttitudeTask):
            self.task.advance(est, dt_s)
        else:
            self.task.advance(est.t, dt_s)

"""Drive-unit failure detection from the ESC speeds and the bevel encoders (docs/faults.md §2.1, §2.2).

Motor: the speed a motor command should give through the nominal motor model (first-order lag, docs/drives.md §3,
`motor_time_constant_s`) is compared with the ESC's measured speed; a motor whose speed stays below
`speed_ratio_min` of it for `motor_timeout_s` while the command asks for at least `min_command` of the role's top
speed has failed (PX4's failure detector: FD_ACT_MOT_THR, FD_ACT_MOT_TOUT). Only rotors and thrusters are checked (a
wheel's speed is set by the ground as much as by its motor), with their role settled and, for rotors, out of the
water.
Servo: a bevel commanded more than `servo_tolerance_rad` away from its encoder must close that gap at the servo's
rate (`servo_rate_rad_s`); one that closed less than `servo_min_progress` of what that rate gives over
the last `servo_window_s` has failed (stuck). A failure is latched: a failed unit is commanded to rest, which hides it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from autopilot.estimation.base import MOTOR, SERVO, Failure
from autopilot.vehicle.angles import wrap_angle
from autopilot.vehicle.description import DrivesDescription
from autopilot.vehicle.domains import DriveRole
from mav_bridge.hil import N_UNITS


@dataclass(frozen=True)
class ActuatorHealthParams:
    """Thresholds (docs/faults.md §2.1, §2.2 give the reasoning)."""

    min_command: float = 0.2  # fraction of the role's top speed below which a motor is not judged (FD_ACT_MOT_THR)
    speed_ratio_min: float = 0.75  # measured / expected speed below this = failed (thrust below 56 %)
    motor_timeout_s: float = 0.1  # the residual must persist this long (FD_ACT_MOT_TOUT)
    role_settle_s: float = 0.2  # a unit's role unchanged this long before its motor is judged (~11 lag constants)
    servo_tolerance_rad: float = 0.05  # a bevel this close to its command is not judged (100 encoder noise sigmas)
    servo_window_s: float = 0.25  # progress measured over this window
    servo_min_progress: float = 0.5  # fraction of servo_rate x window the gap must close


class ActuatorHealth:
    """Per-unit motor and servo checks; `update` per estimator frame, `command_sent` per answer to the plant."""

    def __init__(self, drives: DrivesDescription, params: ActuatorHealthParams | None = None):
        self.drives = drives
        self.params = params or ActuatorHealthParams()
        self.reset()

    def reset(self) -> None:
        self._motor_cmd = np.zeros(N_UNITS)
        self._bevel_cmd: np.ndarray | None = None
        self._cmd_role: tuple[int, ...] = (int(DriveRole.TRANSITION),) * N_UNITS
        self._roles: tuple[int, ...] | None = None  # the roles `_role_cache` is for
        self._role_cache = (np.zeros(N_UNITS),) * 3
        self._motor_low = False  # some motor's speed is below the ratio (`_motor_low_since` has a time)
        self._settled_role: tuple[int, ...] | None = None  # the measured roles and since when (s) they hold
        self._role_changed_s = math.inf
        self._expected = np.zeros(N_UNITS)  # rad/s, signed as the command
        self._t_last_s: float | None = None
        self._motor_low_since = np.full(N_UNITS, np.nan)  # vehicle time a motor's speed fell below the ratio
        self._servo_cmd: list[float | None] = [None] * N_UNITS  # the command the gap history below is about
        self._servo_gaps: list[deque[tuple[float, float]]] = [deque() for _ in range(N_UNITS)]  # (t, gap) history
        self.failed_motor = np.zeros(N_UNITS, dtype=bool)
        self.failed_servo = np.zeros(N_UNITS, dtype=bool)

    def command_sent(self, motor: np.ndarray, bevel_rad: np.ndarray, role: tuple[int, ...]) -> None:
        """The motor channels ([-1, 1]) and bevel commands (rad) just sent, with the roles they were sent for."""
        self._motor_cmd = np.asarray(motor, dtype=float)
        self._bevel_cmd = np.asarray(bevel_rad, dtype=float)
        self._cmd_role = role

    def update(self, t_s: float, speed_rad_s: np.ndarray, esc_fresh: bool, bevel_rad: np.ndarray,
               submerged: float, role: tuple[int, ...]) -> list[Failure]:
        """Advance the expected motor speeds over the period since the last frame under the last command, then
        judge the motors (on a fresh ESC reading) and the servos; the failures found at this frame. `role`: the
        roles measured now; a unit whose role changed within `role_settle_s` is not judged (a motor changing role
        changes its speed setpoint and limit), nor a rotor while the hull touches the water (`submerged` > 0: the
        rotor's limit drops with its own, unknown, submerged fraction)."""
        dt_s = 0.0 if self._t_last_s is None else t_s - self._t_last_s
        self._t_last_s = t_s
        if dt_s <= 0.0:
            return []
        if role != self._settled_role:
            self._settled_role, self._role_changed_s = role, t_s
        self._advance_motors(dt_s, submerged)
        judge = esc_fresh and t_s - self._role_changed_s >= self.params.role_settle_s and role == self._cmd_role
        found = self._judge_motors(t_s, np.abs(speed_rad_s), submerged > 0.0) if judge else []
        if self._bevel_cmd is not None:
            found += self._judge_servos(t_s, np.asarray(bevel_rad, dtype=float))
        return found

    def _role_arrays(self, role: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rotor mask, speed at command 1, top speed of the role) per unit for the roles `role`, built on change."""
        if role != self._roles:
            d = self.drives
            rotor = np.array([r == DriveRole.ROTOR for r in role], dtype=float)
            thruster = np.array([r == DriveRole.THRUSTER for r in role], dtype=float)
            self._roles = role
            self._role_cache = (rotor, rotor * d.rotor_max_speed_rad_s + thruster * d.water_max_speed_rad_s,
                                thruster * d.water_max_speed_rad_s)
        return self._role_cache

    def _advance_motors(self, dt_s: float, submerged: float) -> None:
        """Nominal first-order lag towards each commanded speed (signed, rad/s; docs/drives.md §3: a thruster
        reversing passes through zero), within the role's top speed (a rotor's blended with the submerged fraction,
        as the plant's). A rotor's command is in [0, 1] (`motor_command_from_thrust`), a thruster's in [-1, 1]."""
        d = self.drives
        rotor, full, thruster_top = self._role_arrays(self._cmd_role)
        top = rotor * ((1.0 - submerged) * d.rotor_max_speed_rad_s + submerged * d.water_max_speed_rad_s) \
            + thruster_top
        target = np.clip(self._motor_cmd * full, -top, top)
        self._expected = target + (self._expected - target) * math.exp(-dt_s / d.motor_time_constant_s)

    def _judge_motors(self, t_s: float, measured: np.ndarray, wet: bool) -> list[Failure]:
        p, expected = self.params, np.abs(self._expected)
        rotor, full, _ = self._role_arrays(self._cmd_role)  # full: 0 for wheels and turning units, never judged
        low = (expected >= p.min_command * full) & (measured < p.speed_ratio_min * expected) & (full > 0.0)
        if wet:
            low &= rotor == 0.0
        if not low.any():
            if self._motor_low:
                self._motor_low_since[:] = np.nan
                self._motor_low = False
            return []
        since = self._motor_low_since
        since[~low] = np.nan
        since[low & np.isnan(since)] = t_s
        self._motor_low = True
        found = []
        for i in np.flatnonzero(low & (t_s - since >= p.motor_timeout_s)).tolist():
            if not self.failed_motor[i]:
                self.failed_motor[i] = True
                found.append(Failure(MOTOR, i + 1, t_s, f"speed {measured[i]:.0f} of {expected[i]:.0f} rad/s"))
        return found

    def _judge_servos(self, t_s: float, measured: np.ndarray) -> list[Failure]:
        p, found = self.params, []
        rate = self.drives.servo_rate_rad_s
        difference = self._bevel_cmd - measured
        if np.abs(difference).max() <= p.servo_tolerance_rad and not any(self._servo_gaps):
            return found  # every bevel where it is commanded (the usual case; wrapping only shrinks a difference)
        gap_array = np.abs(wrap_angle(difference))
        for i, (gap, cmd) in enumerate(zip(gap_array.tolist(), self._bevel_cmd.tolist())):
            history, last_cmd = self._servo_gaps[i], self._servo_cmd[i]
            if self.failed_servo[i] or gap <= p.servo_tolerance_rad:
                history.clear()
                continue
            if last_cmd is None or abs(wrap_angle(cmd - last_cmd)) > p.servo_tolerance_rad:  # a new command
                history.clear()
                self._servo_cmd[i] = cmd
            history.append((t_s, gap))
            while len(history) > 1 and t_s - history[1][0] >= p.servo_window_s:  # oldest sample a window old
                history.popleft()
            t0, gap0 = history[0]
            window = t_s - t0
            if window >= p.servo_window_s and gap0 - gap < p.servo_min_progress * rate * window:
                self.failed_servo[i] = True
                found.append(Failure(SERVO, i + 1, t_s, f"bevel {math.degrees(gap):.0f} deg off, not moving"))
        return found

"""Drive-unit failure detection from the ESC speeds and the bevel encoders (docs/faults.md §2.1, §2.2).

Motor: the speed a motor command should give through the nominal motor model (first-order lag, docs/drives.md §3,
`motor_time_constant_s`) is compared with the ESC's measured speed; a motor whose speed stays below
`speed_ratio_min` of it for `motor_timeout_s` while the command asks for at least `min_command` of the role's top
speed has failed (PX4's failure detector: FD_ACT_MOT_THR, FD_ACT_MOT_TOUT). Only rotors and thrusters are checked:
a wheel's speed is set by the ground as much as by its motor.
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
        self._expected = np.zeros(N_UNITS)  # rad/s, magnitude
        self._t_last_s: float | None = None
        self._motor_low_since: list[float | None] = [None] * N_UNITS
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
               submerged: float) -> list[Failure]:
        """Advance the expected motor speeds over the period since the last frame under the last command, then
        judge the motors (on a fresh ESC reading) and the servos; the failures found at this frame."""
        dt_s = 0.0 if self._t_last_s is None else t_s - self._t_last_s
        self._t_last_s = t_s
        if dt_s <= 0.0:
            return []
        self._advance_motors(dt_s, submerged)
        found = self._judge_motors(t_s, np.abs(np.asarray(speed_rad_s, dtype=float))) if esc_fresh else []
        if self._bevel_cmd is not None:
            found += self._judge_servos(t_s, np.asarray(bevel_rad, dtype=float))
        return found

    def _top_speed(self, role: int, submerged: float) -> float:
        d = self.drives
        if role == DriveRole.ROTOR:
            return (1.0 - submerged) * d.rotor_max_speed_rad_s + submerged * d.water_max_speed_rad_s
        return d.water_max_speed_rad_s if role == DriveRole.THRUSTER else 0.0

    def _advance_motors(self, dt_s: float, submerged: float) -> None:
        """Nominal first-order lag towards each commanded speed (magnitude, rad/s; docs/drives.md §3)."""
        d = self.drives
        decay = math.exp(-dt_s / d.motor_time_constant_s)
        for i, (u, role) in enumerate(zip(self._motor_cmd.tolist(), self._cmd_role)):
            if role == DriveRole.ROTOR:
                setpoint = min(max(u, 0.0), 1.0) * d.rotor_max_speed_rad_s
            elif role == DriveRole.THRUSTER:
                setpoint = abs(u) * d.water_max_speed_rad_s
            else:
                setpoint = 0.0
            target = min(setpoint, self._top_speed(role, submerged))
            self._expected[i] = target + (self._expected[i] - target) * decay

    def _judge_motors(self, t_s: float, measured: np.ndarray) -> list[Failure]:
        p, found = self.params, []
        for i, (expected, speed, role) in enumerate(zip(self._expected.tolist(), measured.tolist(), self._cmd_role)):
            if self.failed_motor[i] or role not in (DriveRole.ROTOR, DriveRole.THRUSTER):
                self._motor_low_since[i] = None
                continue
            full = self.drives.rotor_max_speed_rad_s if role == DriveRole.ROTOR else self.drives.water_max_speed_rad_s
            low = expected >= p.min_command * full and speed < p.speed_ratio_min * expected
            if not low:
                self._motor_low_since[i] = None
                continue
            since = self._motor_low_since[i]
            if since is None:
                self._motor_low_since[i] = t_s
            elif t_s - since >= p.motor_timeout_s:
                self.failed_motor[i] = True
                found.append(Failure(MOTOR, i + 1, t_s, f"speed {speed:.0f} of {expected:.0f} rad/s"))
        return found

    def _judge_servos(self, t_s: float, measured: np.ndarray) -> list[Failure]:
        p, found = self.params, []
        rate = self.drives.servo_rate_rad_s
        gaps = np.abs(wrap_angle(self._bevel_cmd - measured)).tolist()
        for i, (gap, cmd) in enumerate(zip(gaps, self._bevel_cmd.tolist())):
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

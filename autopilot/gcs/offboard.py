"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT and SET_ATTITUDE_TARGET → setpoint objects.

Masked-out fields become NaN ("not controlled"); a used field that is NaN or inf rejects the message
(the previous setpoint stays); so does one the commander refuses (it returns a non-ACCEPTED `Outcome`,
e.g. SET_ATTITUDE_TARGET in DRIVE). Frames (`mav_bridge.frames`): LOCAL_NED, LOCAL_OFFSET_NED (relative to
the current position), BODY_NED (velocity/acceleration rotated by the heading), BODY_OFFSET_NED (both);
global setpoints are converted to local NED around home. The time of the last accepted setpoint
(vehicle time) is what the offboard-loss failsafe watches.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from autopilot.gcs.dispatcher import addressed_to_us
from autopilot.gcs.telemetry import euler_from_q
from autopilot.vehicle_api import AttitudeSetpoint, Result, Setpoint, VehicleCommander, VehicleSnapshot
from mav_bridge import dialect
from mav_bridge.frames import BODY_FRAMES, GLOBAL_FRAMES, LOCAL_FRAMES, OFFSET_FRAMES, global_to_ned, xy_scale

log = logging.getLogger(__name__)

mavlink = dialect.load()
# POSITION_TARGET_TYPEMASK bits, in the order of the fields x, y, z, vx, vy, vz, afx, afy, afz, yaw, yaw_rate
POSITION_IGNORE_BITS = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE, mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE, mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE, mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE, mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE, mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
ATT_IGNORE_RATE_BITS = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
                        mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
                        mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
# ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET (bit 5) is in newer common.xml than this pymavlink's
ATT_THRUST_BODY = getattr(mavlink, "ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET", 32)
ATT_IGNORE_THROTTLE = mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
ATT_IGNORE_ATTITUDE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE


def _masked(values, mask: int, bits) -> tuple[float, ...]:
    return tuple(math.nan if mask & b else float(v) for v, b in zip(values, bits))


def _finite_where_used(values) -> bool:
    return all(math.isfinite(v) for v in values if not math.isnan(v))


def _used_nan(raw, mask: int, bits) -> bool:
    return any(not (mask & b) and not math.isfinite(v) for v, b in zip(raw, bits))


def _rotate_yaw(v: tuple[float, float, float], yaw: float) -> tuple[float, float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def local_setpoint(msg, snap: VehicleSnapshot) -> Setpoint | str:
    """Setpoint from SET_POSITION_TARGET_LOCAL_NED, or the reason it is rejected."""
    mask, frame = msg.type_mask, msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        return f"frame {frame} not supported"
    raw = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz, msg.yaw, msg.yaw_rate)
    if _used_nan(raw, mask, POSITION_IGNORE_BITS):
        return "a used field is NaN or inf"
    v = _masked(raw, mask, POSITION_IGNORE_BITS)
    pos, vel, acc = v[0:3], v[3:6], v[6:9]
    yaw_now = euler_from_q(snap.q_wxyz)[2]
    if frame in BODY_FRAMES:
        vel, acc = _rotate_yaw(vel, yaw_now), _rotate_yaw(acc, yaw_now)
    if frame in BODY_FRAMES and frame in OFFSET_FRAMES:
        pos = _rotate_yaw(pos, yaw_now)
    if frame in OFFSET_FRAMES:
        pos = tuple(p + c for p, c in zip(pos, snap.position_ned_m))
    return Setpoint(pos, vel, acc, v[9], v[10])


def global_setpoint(msg, snap: VehicleSnapshot) -> Setpoint | str:
    """Setpoint from SET_POSITION_TARGET_GLOBAL_INT (lat/lon degE7, alt by frame), or the reason to reject."""
    mask, frame = msg.type_mask, msg.coordinate_frame
    if frame not in GLOBAL_FRAMES:
        return f"frame {frame} not supported"
    raw = (msg.lat_int, msg.lon_int, msg.alt, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz, msg.yaw, msg.yaw_rate)
    if _used_nan(raw, mask, POSITION_IGNORE_BITS):
        return "a used field is NaN or inf"
    v = _masked(raw, mask, POSITION_IGNORE_BITS)
    scale = xy_scale(frame)
    ned = global_to_ned(frame, v[0] / scale, v[1] / scale, v[2], snap.home.origin, snap.home.geo.alt_m)
    pos = tuple(float(p) for p in ned)  # masked-out axes are NaN
    return Setpoint(pos, v[3:6], v[6:9], v[9], v[10])


def attitude_setpoint(msg) -> AttitudeSetpoint | str:
    """AttitudeSetpoint from SET_ATTITUDE_TARGET, or the reason it is rejected."""
    mask = msg.type_mask
    q = tuple(float(x) for x in msg.q)
    rates = _masked((msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate), mask, ATT_IGNORE_RATE_BITS)
    if not mask & ATT_IGNORE_ATTITUDE:
        norm = math.sqrt(sum(x * x for x in q)) if all(math.isfinite(x) for x in q) else math.nan
        if not (norm > 1e-6):
            return "attitude quaternion invalid"
        q = tuple(x / norm for x in q)
    else:
        q = (math.nan,) * 4
    if not _finite_where_used(rates):
        return "a used body rate is inf"
    thrust, thrust_body = math.nan, (math.nan,) * 3
    if mask & ATT_THRUST_BODY:
        if not hasattr(msg, "thrust_body"):  # an extension of newer common.xml: not in our dialect's message
            return "thrust_body flagged, but SET_ATTITUDE_TARGET carries no thrust_body here"
        thrust_body = tuple(float(x) for x in msg.thrust_body)
        if not all(math.isfinite(x) for x in thrust_body):
            return "thrust_body not finite"
    elif not mask & ATT_IGNORE_THROTTLE:
        if not (math.isfinite(msg.thrust) and -1.0 <= msg.thrust <= 1.0):
            return f"thrust {msg.thrust} outside -1..1"
        thrust = float(msg.thrust)
    return AttitudeSetpoint(q, rates, thrust, thrust_body)


class OffboardService:
    """Accepts setpoints addressed to us, forwards them to the commander and stamps their arrival."""

    def __init__(self, sysid: int, commander: VehicleCommander, loss_timeout_s: Callable[[], float]) -> None:
        self.sysid = sysid
        self.commander = commander
        self._timeout = loss_timeout_s
        self.last_setpoint_s: float | None = None
        self.rejected = 0

    def handle(self, msg, snap: VehicleSnapshot) -> None:
        if not addressed_to_us(msg, self.sysid):
            return
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            sp = local_setpoint(msg, snap)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            sp = global_setpoint(msg, snap)
        else:
            sp = attitude_setpoint(msg)
        if isinstance(sp, str):
            self.rejected += 1
            log.warning("%s rejected: %s", kind, sp)
            return
        refused = self.commander.set_offboard_setpoint(sp)
        if refused is not None and refused.result != Result.ACCEPTED:
            self.rejected += 1
            log.warning("%s refused: %s", kind, refused.reason)
            return
        self.last_setpoint_s = snap.time_s

    def ready(self, now_s: float) -> bool:
        """A setpoint arrived within the loss timeout (OFFBOARD may be entered)."""
        return self.last_setpoint_s is not None and 0.0 <= now_s - self.last_setpoint_s <= self._timeout()

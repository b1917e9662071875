"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT and SET_ATTITUDE_TARGET → setpoint objects.

Masked-out fields become NaN ("not controlled"); a used field that is NaN or inf rejects the message
(the previous setpoint stays); so does one the commander refuses (it returns a non-ACCEPTED `Outcome`,
e.g. SET_ATTITUDE_TARGET in DRIVE). Local frames: LOCAL_NED (1), LOCAL_OFFSET_NED (7, relative to the
current position), BODY_NED (8: velocity/acceleration rotated by the heading), BODY_OFFSET_NED (9).
Global setpoints are converted to local NED around home. The time of the last accepted setpoint
(vehicle time) is what the offboard-loss failsafe watches.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from autopilot.gcs.streams import euler_from_q
from autopilot.vehicle_api import (
    AttitudeSetpoint,
    GeoPoint,
    Result,
    Setpoint,
    VehicleCommander,
    VehicleSnapshot,
    geo_to_ned,
)

log = logging.getLogger(__name__)

IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_AX, IGNORE_AY, IGNORE_AZ = 64, 128, 256
IGNORE_YAW, IGNORE_YAW_RATE = 1024, 2048
ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_THRUST_BODY, ATT_IGNORE_THROTTLE, ATT_IGNORE_ATTITUDE = 32, 64, 128
LOCAL_FRAMES = (1, 7, 8, 9)
GLOBAL_FRAMES = (0, 3, 5, 6, 10, 11)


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
    bits = (IGNORE_X, IGNORE_Y, IGNORE_Z, IGNORE_VX, IGNORE_VY, IGNORE_VZ, IGNORE_AX, IGNORE_AY, IGNORE_AZ,
            IGNORE_YAW, IGNORE_YAW_RATE)
    if _used_nan(raw, mask, bits):
        return "a used field is NaN or inf"
    v = _masked(raw, mask, bits)
    pos, vel, acc = v[0:3], v[3:6], v[6:9]
    yaw_now = euler_from_q(snap.q_wxyz)[2]
    if frame in (8, 9):
        vel, acc = _rotate_yaw(vel, yaw_now), _rotate_yaw(acc, yaw_now)
    if frame == 9:
        pos = _rotate_yaw(pos, yaw_now)
    if frame in (7, 9):
        pos = tuple(p + c for p, c in zip(pos, snap.position_ned_m))
    return Setpoint(pos, vel, acc, v[9], v[10])


def global_setpoint(msg, snap: VehicleSnapshot) -> Setpoint | str:
    """Setpoint from SET_POSITION_TARGET_GLOBAL_INT (lat/lon degE7, alt by frame), or the reason to reject."""
    mask, frame = msg.type_mask, msg.coordinate_frame
    if frame not in GLOBAL_FRAMES:
        return f"frame {frame} not supported"
    raw = (msg.lat_int, msg.lon_int, msg.alt, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz, msg.yaw, msg.yaw_rate)
    bits = (IGNORE_X, IGNORE_Y, IGNORE_Z, IGNORE_VX, IGNORE_VY, IGNORE_VZ, IGNORE_AX, IGNORE_AY, IGNORE_AZ,
            IGNORE_YAW, IGNORE_YAW_RATE)
    if _used_nan(raw, mask, bits):
        return "a used field is NaN or inf"
    v = _masked(raw, mask, bits)
    geo = snap.geo
    lat = geo.lat_deg if math.isnan(v[0]) else v[0] / 1e7
    lon = geo.lon_deg if math.isnan(v[1]) else v[1] / 1e7
    if math.isnan(v[2]):
        alt = geo.alt_m
    else:
        alt = v[2] if frame in (0, 5) else snap.home.geo.alt_m + v[2]
    ned = geo_to_ned(snap.home.origin, GeoPoint(lat, lon, alt))
    pos = tuple(math.nan if math.isnan(given) else p for given, p in zip(v[0:3], ned))
    return Setpoint(pos, v[3:6], v[6:9], v[9], v[10])


def attitude_setpoint(msg) -> AttitudeSetpoint | str:
    """AttitudeSetpoint from SET_ATTITUDE_TARGET, or the reason it is rejected."""
    mask = msg.type_mask
    q = tuple(float(x) for x in msg.q)
    rates = _masked((msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate), mask,
                    (ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE))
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
        if msg.target_system not in (self.sysid, 0) or msg.target_component not in (1, 0):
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

"""MANUAL_CONTROL → normalised stick input, accepted in MANUAL and POSCTL (every domain).

MAVLink axes: x forward (pitch stick), y right (roll), z thrust, r yaw, each -1000..1000 (z: 0..1000
as PX4 and MAVSDK send it); INT16_MAX marks an axis as invalid (→ centred). Output: forward, right,
yaw in -1..1 and throttle 0..1; what they mean per domain (climb rate, wheel speed, depth rate) is the
loop's business.
"""

from __future__ import annotations

import logging

from autopilot.modes.navigation import MainMode
from autopilot.vehicle_api import StickInput, VehicleCommander, VehicleSnapshot

log = logging.getLogger(__name__)

INT16_MAX = 32767
MANUAL_MODES = (MainMode.MANUAL, MainMode.POSCTL)


def _axis(v: int, lo: float = -1.0) -> float | None:
    if v == INT16_MAX:
        return None
    return max(lo, min(1.0, v / 1000.0))


def sticks_from_message(msg, time_s: float) -> StickInput:
    """StickInput from MANUAL_CONTROL; invalid axes centred (throttle at 0.5: hold altitude/depth)."""
    fwd, right, yaw = _axis(msg.x), _axis(msg.y), _axis(msg.r)
    throttle = _axis(msg.z, 0.0)
    return StickInput(fwd if fwd is not None else 0.0, right if right is not None else 0.0,
                      throttle if throttle is not None else 0.5, yaw if yaw is not None else 0.0,
                      int(msg.buttons), time_s)


class ManualService:
    def __init__(self, sysid: int, commander: VehicleCommander) -> None:
        self.sysid = sysid
        self.commander = commander
        self.last_input: StickInput | None = None

    def handle(self, msg, snap: VehicleSnapshot) -> None:
        if msg.target not in (self.sysid, 0):
            return
        if snap.nav_mode.main not in MANUAL_MODES:
            log.debug("MANUAL_CONTROL ignored in %s", snap.nav_mode.name)
            return
        self.last_input = sticks_from_message(msg, snap.time_s)
        self.commander.set_manual_input(self.last_input)

"""What each port is sent (docs/fuzzing.md §2): its message ids, the mix of hostile frames and the guards.

The guards keep the fuzz hostile but not a valid operator: a fuzzer that arms, takes off, reboots, provisions a
signing key, sets a gain to a legal value or pretends to be the ground station (whose loss is a failsafe) would
move the vehicle for good reasons, and "the vehicle keeps its hold" could not be checked. So commands that act on
the vehicle (every command of the autopilot's table except the read-only `READ_ONLY_COMMANDS`) and SETUP_SIGNING
are addressed to another system (they test the addressing; their handlers get arbitrary values in the property
tests), HEARTBEATs never claim MAV_TYPE_GCS, and a PARAM_SET of a known name carries NaN, inf or a value outside the
parameter's range. Everything else the port handles gets any field values.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from autopilot.gcs.command_handlers import HANDLERS
from avvms.fuzz.frames import Frame, FrameFactory, mavlink

GCS_MSGIDS = tuple(getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in (
    "HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET",
    "FILE_TRANSFER_PROTOCOL", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ACK",
    "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET", "MANUAL_CONTROL",
    "PING", "SETUP_SIGNING"))
"""What the autopilot's GCS links handle (autopilot/gcs/server.py `_register`, plus the signing setup)."""

READ_ONLY_COMMANDS = frozenset((mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_GET_HOME_POSITION,
                                mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES))
ACTING_COMMANDS = frozenset(HANDLERS) - READ_ONLY_COMMANDS | {mavlink.MAV_CMD_INJECT_FAILURE}
FLOOD_COMMANDS = (*sorted(READ_ONLY_COMMANDS - {mavlink.MAV_CMD_REQUEST_MESSAGE}), 31999)  # 31999: not a command


class GcsGuard:
    """The GCS links' guard (module docstring): `ranges` maps the autopilot's parameter names to (min, max)."""

    def __init__(self, sysid: int, ranges: Mapping[str, tuple[float, float]]) -> None:
        self.other = sysid % 255 + 1
        self.ranges = ranges

    def __call__(self, msgid: int, fields: dict[str, Any]) -> None:
        if msgid in (mavlink.MAVLINK_MSG_ID_COMMAND_LONG, mavlink.MAVLINK_MSG_ID_COMMAND_INT):
            if fields["command"] in ACTING_COMMANDS:
                fields["target_system"] = self.other
        elif msgid == mavlink.MAVLINK_MSG_ID_SETUP_SIGNING:
            fields["target_system"] = self.other
        elif msgid == mavlink.MAVLINK_MSG_ID_HEARTBEAT and fields["type"] == mavlink.MAV_TYPE_GCS:
            fields["type"] = mavlink.MAV_TYPE_GENERIC
        elif msgid == mavlink.MAVLINK_MSG_ID_PARAM_SET:
            name = fields["param_id"].split(b"\0", 1)[0].decode("ascii", "replace")
            bounds = self.ranges.get(name)
            value = fields["param_value"]
            if bounds is not None and math.isfinite(value) and bounds[0] <= value <= bounds[1]:
                fields["param_value"] = math.nan


def gcs_frames(factory: FrameFactory, param_names: Sequence[str]) -> Iterator[Frame]:
    """Endless hostile GCS-link frames: the `FrameFactory.hostile` mix over `GCS_MSGIDS` with the mission and
    parameter protocols (over the autopilot's `param_names` and unknown ones) out of order in between."""
    while True:
        roll = factory.rng.random()
        if roll < 0.05:
            yield from factory.mission_steps()
        elif roll < 0.10:
            yield from factory.param_steps(param_names)
        else:
            yield factory.hostile(GCS_MSGIDS)


def flood_frames(factory: FrameFactory) -> Iterator[Frame]:
    """Endless COMMAND_LONGs addressed to the vehicle: read-only and unknown commands with random parameters."""
    ts, tc = factory.target
    while True:
        command = factory.rng.choice(FLOOD_COMMANDS)
        yield Frame("command flood", factory.message(mavlink.MAVLINK_MSG_ID_COMMAND_LONG, target_system=ts,
                                                     target_component=tc, command=command, confirmation=0))


def bridge_frames(factory: FrameFactory) -> Iterator[Frame]:
    """Endless hostile frames for the bridge, which takes every message id: the `hostile` mix over the dialect,
    from the vehicle's own sysid 1 (a spoofer), a stranger's or a random one."""
    everything = tuple(mavlink.mavlink_map)
    r = factory.rng
    while True:
        factory.src = (r.choice((1, 245, r.randint(1, 255))), r.choice((1, 190)))
        yield factory.hostile(everything)

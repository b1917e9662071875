"""Typed parameter store with bounds, MAVLink bytewise integer encoding and atomic persistence.

Integers travel in PARAM_VALUE.param_value as their int32 bits reinterpreted as a float (PX4's and
MAVSDK's "bytewise" encoding, docs/mavlink.md §4). A set outside the bounds, of the wrong kind or
non-finite is refused and the stored value kept. The file is JSON {name: value}, written by
`autopilot.persistence.atomic_write_text` (temporary file, fsync, rename, directory fsync: a SIGKILL during a save
leaves the old or the new file, docs/crash_safety.md §2).
"""

from __future__ import annotations

import json
import logging
import math
import struct
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

from autopilot.allocation.bevels import BevelOptimizerSettings
from autopilot.control.gains import GAIN_PARAMETER_DEFAULTS
from autopilot.persistence import atomic_write_text, discard_stale_temporaries

log = logging.getLogger(__name__)

NAME_MAX_LEN = 16  # PARAM_VALUE.param_id is char[16]


class ParamType(IntEnum):
    """MAV_PARAM_TYPE values we store."""

    UINT8 = 1
    INT8 = 2
    UINT16 = 3
    INT16 = 4
    UINT32 = 5
    INT32 = 6
    REAL32 = 9


_INT_RANGE = {ParamType.UINT8: (0, 2**8 - 1), ParamType.INT8: (-2**7, 2**7 - 1),
              ParamType.UINT16: (0, 2**16 - 1), ParamType.INT16: (-2**15, 2**15 - 1),
              ParamType.UINT32: (0, 2**32 - 1), ParamType.INT32: (-2**31, 2**31 - 1)}
_INT_FORMAT = {ParamType.UINT8: "<B", ParamType.INT8: "<b", ParamType.UINT16: "<H", ParamType.INT16: "<h",
               ParamType.UINT32: "<I", ParamType.INT32: "<i"}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name (<= 16 chars), type, default, inclusive bounds, unit and meaning."""

    name: str
    type: ParamType
    default: float
    minimum: float
    maximum: float
    description: str = ""

    def __post_init__(self) -> None:
        if not 0 < len(self.name) <= NAME_MAX_LEN:
            raise ValueError(f"parameter name {self.name!r} must be 1..{NAME_MAX_LEN} characters")
        if not self.minimum <= self.default <= self.maximum:
            raise ValueError(f"{self.name}: default {self.default} outside [{self.minimum}, {self.maximum}]")


def encode_wire(value: float, ptype: ParamType) -> float:
    """The float carried in PARAM_VALUE/PARAM_SET: REAL32 as is, integers bytewise (bits of the int)."""
    if ptype == ParamType.REAL32:
        return float(value)
    bits = struct.pack(_INT_FORMAT[ptype], int(value)).ljust(4, b"\x00")
    return struct.unpack("<f", bits)[0]


def decode_wire(wire: float, ptype: ParamType) -> float:
    """Inverse of `encode_wire`."""
    if ptype == ParamType.REAL32:
        return float(wire)
    bits = struct.pack("<f", wire)
    size = struct.calcsize(_INT_FORMAT[ptype])
    return float(struct.unpack(_INT_FORMAT[ptype], bits[:size])[0])


@dataclass(frozen=True)
class SetResult:
    ok: bool
    value: float
    reason: str = ""


class ParamStore:
    """Values for a fixed list of specs; index order is the order of the specs."""

    def __init__(self, specs: list[ParamSpec], path: str | Path | None = None) -> None:
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise ValueError("duplicate parameter names")
        self._specs = {s.name: s for s in specs}
        self._order = names
        self._values = {s.name: float(s.default) for s in specs}
        self._path = Path(path) if path is not None else None
        if self._path is not None:
            discard_stale_temporaries(self._path)  # left by a save cut short (SIGKILL): the file is the last whole one
            if self._path.exists():
                self._load()
        self.version = 0  # bumped by every stored set: readers cache derived values per version


    def __len__(self) -> int:
        return len(self._order)

    def __contains__(self, name: str) -> bool:
        return name in self._specs

    @property
    def names(self) -> list[str]:
        return list(self._order)

    def spec(self, name: str) -> ParamSpec:
        return self._specs[name]

    def index_of(self, name: str) -> int:
        return self._order.index(name)

    def name_at(self, index: int) -> str | None:
        return self._order[index] if 0 <= index < len(self._order) else None

    def get(self, name: str) -> float:
        return self._values[name]

    def validate(self, name: str, value: float) -> str:
        """Empty string if `value` may be stored under `name`, else why not."""
        spec = self._specs.get(name)
        if spec is None:
            return f"unknown parameter {name!r}"
        if not math.isfinite(value):
            return f"{name}: {value} is not finite"
        if spec.type != ParamType.REAL32 and not float(value).is_integer():
            return f"{name}: {value} is not an integer"
        if not spec.minimum <= value <= spec.maximum:
            return f"{name}: {value:g} outside [{spec.minimum:g}, {spec.maximum:g}]"
        return ""

    def set(self, name: str, value: float) -> SetResult:
        """Store `value` (persisting it) or refuse it and keep the old one."""
        reason = self.validate(name, float(value))
        if reason:
            log.warning("parameter set refused: %s", reason)
            return SetResult(False, self._values.get(name, math.nan), reason)
        spec = self._specs[name]
        stored = float(value) if spec.type != ParamType.REAL32 else struct.unpack("<f", struct.pack("<f", value))[0]
        self._values[name] = stored
        self.version += 1
        if self._path is not None:
            self.save(self._path)
        return SetResult(True, stored)

    def save(self, path: str | Path) -> None:
        """Atomic write (`atomic_write_text`): temporary file in the same directory, fsync, rename."""
        path = Path(path)
        data = {n: (int(v) if self._specs[n].type != ParamType.REAL32 else v) for n, v in self._values.items()}
        atomic_write_text(path, json.dumps(data, indent=1, sort_keys=True))

    def _load(self) -> None:
        assert self._path is not None
        try:
            data = json.loads(self._path.read_text())
        except (OSError, ValueError) as e:
            log.error("parameter file %s unreadable (%s): using defaults", self._path, e)
            return
        if not isinstance(data, dict):
            log.error("parameter file %s is not a JSON object: using defaults", self._path)
            return
        for name, value in data.items():
            reason = self.validate(name, value) if isinstance(value, int | float) else f"{name}: not a number"
            if reason:
                log.warning("parameter file %s: ignoring %s", self._path, reason)
            else:
                self._values[name] = float(value)


_R, _I = ParamType.REAL32, ParamType.INT32
_G = GAIN_PARAMETER_DEFAULTS  # the controllers' own defaults, one definition
_B = BevelOptimizerSettings()  # the bevel optimiser's own defaults
_ACTIONS = "0 warn, 1 hold, 2 return, 3 land"


def default_specs() -> list[ParamSpec]:
    """The autopilot's parameters. Gains follow docs/control.md §2, §3 (SMC) and §4 (PID) as `autopilot.control.gains`
    maps them."""
    return [
        # take-off, return, navigation (PX4 names: MAVSDK reads MIS_TAKEOFF_ALT and RTL_RETURN_ALT)
        ParamSpec("MIS_TAKEOFF_ALT", _R, 2.5, 0.5, 100.0, "take-off altitude above home, m"),
        ParamSpec("RTL_RETURN_ALT", _R, 10.0, 0.0, 200.0, "return altitude above home when flying, m"),
        ParamSpec("MPC_XY_CRUISE", _R, 2.0, 0.1, 20.0, "default horizontal speed, m/s"),
        ParamSpec("NAV_ACC_RAD", _R, 0.5, 0.05, 50.0, "waypoint acceptance radius, m"),
        ParamSpec("DOM_SWIM_SUBM", _R, 0.5, 0.0, 1.0, "submerged fraction at which SWIM is allowed"),
        # failsafes (vehicle time)
        ParamSpec("COM_DL_LOSS_T", _R, 10.0, 1.0, 300.0, "GCS heartbeat loss timeout, s"),
        ParamSpec("NAV_DLL_ACT", _I, 2, 0, 3, f"GCS loss action: {_ACTIONS}"),
        ParamSpec("COM_OF_LOSS_T", _R, 1.0, 0.1, 60.0, "offboard setpoint loss timeout, s"),
        ParamSpec("COM_OBL_ACT", _I, 1, 0, 3, f"offboard loss action: {_ACTIONS}"),
        ParamSpec("BAT_LOW_THR", _R, 0.15, 0.05, 0.5, "low battery warning, fraction"),
        ParamSpec("BAT_CRIT_THR", _R, 0.07, 0.01, 0.5, "critical battery, fraction"),
        ParamSpec("COM_LOW_BAT_ACT", _I, 2, 0, 3, f"critical battery action: {_ACTIONS}"),
        ParamSpec("COM_INAIR_RST", _I, 1, 0, 1,
                  "in-air restart: 1 a start in flight takes the vehicle over armed in HOLD, 0 off"),
        ParamSpec("COM_ACT_FAIL_ACT", _I, 0, 0, 3, f"motor / servo failure action (docs/faults.md §4): {_ACTIONS}"),
        ParamSpec("COM_NAV_FAIL_ACT", _I, 3, 0, 3, f"navigation sensor failure action (docs/faults.md §4): {_ACTIONS}"),
        ParamSpec("SYS_FAILURE_EN", _I, 0, 0, 1, "1: MAV_CMD_INJECT_FAILURE accepted (docs/faults.md §1)"),
        # energy-aware allocation (docs/allocation.md §6): the mode applies at the next disarm, the margins at once
        ParamSpec("CA_BEVEL_OPT", _I, 0, 0, 1,
                  "FLY/SWIM bevels: 0 fixed (per domain, the reference), 1 energy (least power; applies disarmed)"),
        ParamSpec("CA_BEVEL_MRG_F", _R, _B.margin_force_n, 0.0, 10.0,
                  "bevel optimiser: force authority kept along each axis, N"),
        ParamSpec("CA_BEVEL_MRG_M", _R, _B.margin_moment_nm, 0.0, 3.0,
                  "bevel optimiser: moment authority kept about each axis, N m"),
        # controller selection and gains: defaults = the controllers' defaults (autopilot/control/gains.py);
        # applied by rebuilding the FLY/SWIM controllers when disarmed (armed: at the next disarm)
        ParamSpec("CTRL_TYPE", _I, _G["CTRL_TYPE"], 0, 2,
                  "dynamic controller: 0 SMC, 1 fair PID, 2 the paper's plain PID"),
        ParamSpec("SMC_LAM_P", _R, _G["SMC_LAM_P"], 0.1, 50.0,
                  "Lambda_p, position error -> velocity, 1/s (docs/control.md §3)"),
        ParamSpec("SMC_LAM_O", _R, _G["SMC_LAM_O"], 0.1, 50.0, "Lambda_o, attitude error -> rate, 1/s"),
        ParamSpec("SMC_LAM_Q", _R, _G["SMC_LAM_Q"], 0.1, 50.0, "Lambda_q, joint error -> rate, 1/s"),
        ParamSpec("SMC_KD", _R, _G["SMC_KD"], 0.0, 50.0, "K_D = SMC_KD * diag(M(q0)), 1/s"),
        ParamSpec("SMC_AIR_KS_F", _R, _G["SMC_AIR_KS_F"], 0.0, 500.0, "K_s vehicle force in FLY, N"),
        ParamSpec("SMC_AIR_KS_M", _R, _G["SMC_AIR_KS_M"], 0.0, 100.0, "K_s vehicle moment in FLY, N m"),
        ParamSpec("SMC_WAT_KS_F", _R, _G["SMC_WAT_KS_F"], 0.0, 500.0, "K_s vehicle force in SWIM, N"),
        ParamSpec("SMC_WAT_KS_M", _R, _G["SMC_WAT_KS_M"], 0.0, 100.0, "K_s vehicle moment in SWIM, N m"),
        ParamSpec("SMC_KS_JSCALE", _R, _G["SMC_KS_JSCALE"], 0.0, 100.0,
                  "K_s joints, multiplier of docs/control.md §3 values"),
        ParamSpec("SMC_LAYER_RAT", _R, _G["SMC_LAYER_RAT"], 0.05, 1.9,
                  "boundary layer: dt * lambda_max loop gain (Phi derived)"),
        ParamSpec("SMC_JHOLD_W", _R, _G["SMC_JHOLD_W"], 1.0, 100.0, "FLY: arm hold PD bandwidth, rad/s"),
        # the paper's plain PID (CTRL_TYPE 2, docs/control.md (4.1))
        ParamSpec("PID_W_POS", _R, _G["PID_W_POS"], 0.1, 50.0,
                  "plain PID bandwidth, position, rad/s (docs/control.md §4)"),
        ParamSpec("PID_W_ATT", _R, _G["PID_W_ATT"], 0.1, 50.0, "plain PID bandwidth, attitude, rad/s"),
        ParamSpec("PID_W_JNT", _R, _G["PID_W_JNT"], 0.1, 50.0, "plain PID bandwidth, joints, rad/s"),
        ParamSpec("PID_DAMP", _R, _G["PID_DAMP"], 0.05, 10.0, "plain PID damping ratio"),
        ParamSpec("PID_KI_RAT", _R, _G["PID_KI_RAT"], 0.0, 10.0, "plain PID K_I = PID_KI_RAT * w * K_p"),
        ParamSpec("PID_I_MSCALE", _R, _G["PID_I_MSCALE"], 0.0, 100.0, "plain PID anti-windup margin, multiplier"),
        ParamSpec("PID_GRAV_FF", _I, _G["PID_GRAV_FF"], 0, 1,
                  "plain PID gravity/buoyancy feed-forward: 0 off, 1 on"),
        # the fair PID (CTRL_TYPE 1): K_p, K_d matched to the SMC_* loop (docs/control.md (4.3))
        ParamSpec("PID_FAIR_KI", _R, _G["PID_FAIR_KI"], 0.0, 1.0,
                  "fair PID integral corner / slowest loop pole (K_I rule)"),
    ]

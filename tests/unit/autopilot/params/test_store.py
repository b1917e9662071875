"""Parameter store: bytewise encoding, bounds, types, atomic persistence, bad files."""

from __future__ import annotations

import math
import struct

import pytest

from autopilot.params.store import ParamSpec, ParamStore, ParamType, decode_wire, default_specs, encode_wire


def test_bytewise_encoding_matches_px4():
    wire = encode_wire(2, ParamType.INT32)
    assert struct.pack("<f", wire) == struct.pack("<i", 2)  # MAVSDK saw 2 arrive as 2.8e-45
    assert wire == pytest.approx(2.8e-45, rel=0.01)
    for t, v in ((ParamType.INT32, -7), (ParamType.UINT8, 200), (ParamType.INT16, -300), (ParamType.UINT32, 2**31 + 5)):
        assert decode_wire(encode_wire(v, t), t) == v
    assert encode_wire(1.5, ParamType.REAL32) == 1.5


def test_bounds_and_types_refused_keep_value():
    s = ParamStore(default_specs())
    assert not s.set("MIS_TAKEOFF_ALT", 1000.0).ok and s.get("MIS_TAKEOFF_ALT") == 2.5
    assert not s.set("MIS_TAKEOFF_ALT", math.inf).ok
    assert not s.set("NAV_DLL_ACT", 1.5).ok and s.get("NAV_DLL_ACT") == 2
    assert not s.set("NOPE", 1.0).ok
    r = s.set("MIS_TAKEOFF_ALT", 3.3)
    assert r.ok and r.value == pytest.approx(3.3) and r.value == struct.unpack("<f", struct.pack("<f", 3.3))[0]


def test_spec_validation():
    with pytest.raises(ValueError):
        ParamSpec("THIS_NAME_IS_TOO_LONG", ParamType.REAL32, 0, 0, 1)
    with pytest.raises(ValueError):
        ParamSpec("X", ParamType.REAL32, 5, 0, 1)
    assert all(len(s.name) <= 16 for s in default_specs())


def test_persistence_and_bad_file(tmp_path):
    p = tmp_path / "sub" / "p.json"
    s = ParamStore(default_specs(), p)
    s.set("COM_DL_LOSS_T", 20.0)
    s.set("NAV_DLL_ACT", 3)
    again = ParamStore(default_specs(), p)
    assert again.get("COM_DL_LOSS_T") == 20.0 and again.get("NAV_DLL_ACT") == 3
    p.write_text('{"COM_DL_LOSS_T": 99999, "UNKNOWN": 1, "NAV_DLL_ACT": 1}')
    third = ParamStore(default_specs(), p)
    assert third.get("COM_DL_LOSS_T") == 10.0 and third.get("NAV_DLL_ACT") == 1
    p.write_text("not json")
    assert ParamStore(default_specs(), p).get("NAV_DLL_ACT") == 2
    assert not list(p.parent.glob("*.tmp"))

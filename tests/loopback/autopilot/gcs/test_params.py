"""Parameter protocol over loopback: list, read, set echo (bytewise ints), unknown name, refused set, persistence."""

from __future__ import annotations

import json
import time

from autopilot.params.store import ParamStore, decode_wire, default_specs, encode_wire
from avvms.bench.gcs_harness import Harness


def _name(m) -> str:
    return m.param_id if isinstance(m.param_id, str) else m.param_id.decode()


def test_request_list_delivers_every_parameter(harness):
    harness.drain()
    harness.mav.param_request_list_send(1, 1)
    seen = {}
    deadline = time.monotonic() + 3.0
    while len(seen) < len(harness.params) and time.monotonic() < deadline:
        m = harness.wait("PARAM_VALUE", timeout=0.5)
        if m is not None:
            seen[m.param_index] = m
    assert len(seen) == len(harness.params)
    assert all(m.param_count == len(harness.params) for m in seen.values())
    names = {_name(m) for m in seen.values()}
    assert {"MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "COM_DL_LOSS_T", "NAV_DLL_ACT", "SMC_WAT_KS_F", "PID_W_POS"} <= names


def test_read_by_name_and_index_int_is_bytewise(harness):
    harness.drain()
    harness.mav.param_request_read_send(1, 1, b"NAV_DLL_ACT", -1)
    m = harness.wait("PARAM_VALUE", lambda m: _name(m) == "NAV_DLL_ACT")
    assert m.param_type == 6 and decode_wire(m.param_value, 6) == 2.0
    assert m.param_value != 2.0  # bytewise: int32 bits, not a cast
    idx = harness.params.index_of("MIS_TAKEOFF_ALT")
    harness.mav.param_request_read_send(1, 1, b"", idx)
    m = harness.wait("PARAM_VALUE", lambda m: m.param_index == idx)
    assert _name(m) == "MIS_TAKEOFF_ALT" and m.param_type == 9 and abs(m.param_value - 2.5) < 1e-6


def test_set_echoes_value_and_type(harness):
    harness.drain()
    harness.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 7.5, 9)
    m = harness.wait("PARAM_VALUE", lambda m: _name(m) == "MIS_TAKEOFF_ALT")
    assert m.param_value == 7.5 and m.param_type == 9
    harness.mav.param_set_send(1, 1, b"NAV_DLL_ACT", encode_wire(3, 6), 6)
    m = harness.wait("PARAM_VALUE", lambda m: _name(m) == "NAV_DLL_ACT")
    assert m.param_type == 6 and decode_wire(m.param_value, 6) == 3.0
    assert harness.params.get("NAV_DLL_ACT") == 3.0
    harness.mav.param_set_send(1, 1, b"NAV_DLL_ACT", 1.0, 9)  # a C-cast client sending REAL32
    m = harness.wait("PARAM_VALUE", lambda m: _name(m) == "NAV_DLL_ACT" and decode_wire(m.param_value, 6) == 1.0)
    assert m is not None and m.param_type == 6


def test_out_of_range_refused_value_kept(harness):
    harness.drain()
    harness.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 5000.0, 9)
    m = harness.wait("PARAM_VALUE", lambda m: _name(m) == "MIS_TAKEOFF_ALT")
    assert abs(m.param_value - 2.5) < 1e-6 and harness.params.get("MIS_TAKEOFF_ALT") == 2.5
    assert "MIS_TAKEOFF_ALT" in harness.statustext()
    harness.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", float("nan"), 9)
    m = harness.wait("PARAM_VALUE", lambda m: _name(m) == "MIS_TAKEOFF_ALT")
    assert abs(m.param_value - 2.5) < 1e-6


def test_unknown_name_gets_param_error(harness):
    harness.drain()
    harness.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, 9)
    err = harness.wait("PARAM_ERROR", timeout=1.0)
    assert err is not None and err.error == 1 and (err.target_system, err.target_component) == (245, 190)
    harness.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    assert harness.wait("PARAM_ERROR", timeout=1.0) is not None


def test_mavftp_nak_file_not_found(harness):
    harness.drain()
    payload = [0] * 251
    payload[0], payload[3] = 5, 4  # seq 5, OpenFileRO
    harness.mav.file_transfer_protocol_send(0, 1, 1, payload)
    m = harness.wait("FILE_TRANSFER_PROTOCOL", timeout=1.0)
    p = bytes(m.payload)
    assert p[0] == 6 and p[3] == 129 and p[5] == 4 and p[12] == 10


def test_persistence_round_trip(tmp_path):
    path = tmp_path / "params.json"
    h = Harness(tmp_path, params_path=path)
    try:
        h.drain()
        h.mav.param_set_send(1, 1, b"RTL_RETURN_ALT", 25.0, 9)
        assert h.wait("PARAM_VALUE", lambda m: _name(m) == "RTL_RETURN_ALT" and m.param_value == 25.0) is not None
    finally:
        h.close()
    assert json.loads(path.read_text())["RTL_RETURN_ALT"] == 25.0
    assert not list(tmp_path.glob("*.tmp"))
    assert ParamStore(default_specs(), path).get("RTL_RETURN_ALT") == 25.0


def test_on_param_change_called_for_accepted_sets_only(tmp_path):
    changes = []
    h = Harness(tmp_path, on_param_change=lambda name, value: changes.append((name, value)))
    try:
        h.drain()
        h.mav.param_set_send(1, 1, b"SMC_WAT_KS_F", 40.0, 9)
        assert h.wait("PARAM_VALUE", lambda m: _name(m) == "SMC_WAT_KS_F") is not None
        h.mav.param_set_send(1, 1, b"SMC_WAT_KS_F", -1.0, 9)  # out of range
        assert h.wait("PARAM_VALUE", lambda m: _name(m) == "SMC_WAT_KS_F") is not None
    finally:
        h.close()
    assert changes == [("SMC_WAT_KS_F", 40.0)]

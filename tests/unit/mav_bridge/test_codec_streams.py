"""codec, keys, streams and zenoh_config as plain functions, on real pymavlink messages of the dialect."""

from __future__ import annotations

import json
import math

import pytest

from mav_bridge import dialect
from mav_bridge.codec import encode_json, message_source, message_to_dict, sanitize, vehicle_time_s
from mav_bridge.keys import KeySpace
from mav_bridge.streams import VehicleStreams, decode_custom_mode, euler_from_quaternion, quaternion_from_euler
from mav_bridge.zenoh_config import build_config

M = dialect.load()


def parse(msg, sysid: int = 1):
    """Pack with sysid, parse back: what the bridge sees."""
    data = msg.pack(M.MAVLink(None, srcSystem=sysid, srcComponent=1))
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    return parser.parse_char(bytearray(data))


def test_sanitize_makes_json_safe_values():
    assert sanitize([1.0, math.nan, -math.inf]) == [1.0, None, None]
    assert sanitize(b"abc\x00\x00") == "abc" and sanitize(b"\xff") == "\ufffd"
    with pytest.raises(ValueError):
        encode_json({"x": math.nan})


def test_message_to_dict_keeps_fields_apart_from_metadata():
    d = message_to_dict(parse(M.MAVLink_mission_current_message(5, 9, 3), sysid=42))
    assert (d["sysid"], d["msgid"], d["name"], d["t"]) == (42, 42, "MISSION_CURRENT", None)
    assert d["fields"]["seq"] == 5 and d["fields"]["total"] == 9
    json.loads(encode_json(d))


def test_vehicle_time_from_ms_or_us():
    assert vehicle_time_s(parse(M.MAVLink_attitude_message(1500, 0, 0, 0, 0, 0, 0))) == 1.5
    assert vehicle_time_s(parse(M.MAVLink_avvms_joint_state_message(2_500_000, [0] * 6, [0] * 6, [0] * 6))) == 2.5


def test_unknown_id_source_read_from_the_frame():
    frame = bytes([0xFD, 2, 0, 0, 0, 9, 3]) + (45_999).to_bytes(3, "little") + b"\x01\x02\x00\x00"
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    msg = parser.parse_char(bytearray(frame))
    assert msg.get_type() == "UNKNOWN_45999" and message_source(msg) == (9, 3, 45_999)
    assert message_to_dict(msg)["fields"]["payload_hex"] == frame.hex()


def test_key_space_and_namespace_validation():
    keys = KeySpace("fleet/a")
    assert keys.stream(3, "pose") == "fleet/a/avvms/3/pose" and keys.alive(3) == "fleet/a/avvms/3/alive"
    assert keys.parse("fleet/a/avvms/3/mavlink/HEARTBEAT") == (3, "mavlink/HEARTBEAT")
    assert keys.parse("avvms/3/pose") is None
    for bad in ("/x", "x/", "a//b", "a/*", "@x"):
        with pytest.raises(ValueError):
            KeySpace(bad)


def test_custom_mode_px4_layout():
    mode = decode_custom_mode(129, 4 << 24 | 4 << 16 | 3 << 8, 12)
    assert (mode["main_name"], mode["sub_name"], mode["name"]) == ("AUTO", "MISSION", "AUTO.MISSION")
    assert decode_custom_mode(129, 6 << 16 | 1 << 8, 12)["name"] == "OFFBOARD"
    assert decode_custom_mode(89, 4, 3)["name"] is None  # not PX4: numbers only


def test_euler_quaternion_round_trip():
    for rpy in ([0.1, -0.2, 0.3], [0.0, 0.0, -3.0], [1.0, 1.2, 2.0]):
        assert all(math.isclose(a, b, abs_tol=1e-12) for a, b in
                   zip(euler_from_quaternion(quaternion_from_euler(rpy)), rpy))
    assert euler_from_quaternion([None, 0, 0, 0]) == [None, None, None]


def test_status_published_on_change_and_periodically():
    v = VehicleStreams(1, M.enums, status_period_s=0.5)
    hb = parse(M.MAVLink_heartbeat_message(13, 12, 129, 3 << 16 | 2 << 8, 4, 3))
    assert [s for s, _ in v.ingest(hb, 0.0)] == ["status"]
    assert v.ingest(hb, 0.1) == [] and v.status_due(0.2) is None  # unchanged, period not elapsed
    assert v.status_due(0.6)["nav_mode"]["name"] == "POSCTL"
    landed = parse(M.MAVLink_extended_sys_state_message(0, 1))
    assert [p["landed_state"]["name"] for _, p in v.ingest(landed, 0.7)] == ["ON_GROUND"]
    progress = [parse(M.MAVLink_avvms_domain_status_message(0, 2, 3, 1, f)) for f in (0.1, 0.2, 0.3)]
    assert [s for s, _ in v.ingest(progress[0], 0.8)] == ["status"]  # transition started
    assert v.ingest(progress[1], 0.81) == [] and v.ingest(progress[2], 0.82) == []  # progress alone: periodic only
    assert v.status_due(1.4)["domain_status"]["progress"] > 0.29
    gcs = parse(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), sysid=255)
    assert VehicleStreams(255, M.enums).ingest(gcs, 0.0) == []  # a GCS heartbeat is not a vehicle


def test_pose_falls_back_to_attitude_when_no_quaternion_flows():
    v = VehicleStreams(1, M.enums)
    out = v.ingest(parse(M.MAVLink_attitude_message(10, 0.0, 0.0, math.pi / 2, 0, 0, 0)), 0.0)
    assert math.isclose(out[0][1]["q"][3], math.sqrt(0.5), abs_tol=1e-6)  # float32 on the wire
    v.ingest(parse(M.MAVLink_attitude_quaternion_message(20, 1, 0, 0, 0, 0, 0, 0)), 0.1)
    assert v.ingest(parse(M.MAVLink_attitude_message(30, 0, 0, 0, 0, 0, 0)), 0.2) == []  # quaternion is the source
    assert v.ingest(parse(M.MAVLink_attitude_message(40, 0, 0, 0, 0, 0, 0)), 1.5)[0][0] == "pose"


def test_zenoh_config_default_file_and_flags(tmp_path, monkeypatch):
    monkeypatch.delenv("ZENOH_CONFIG", raising=False)
    c = build_config(mode="peer", default_listen=["tcp/127.0.0.1:7447"])
    assert json.loads(c.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert c.get_json("scouting/multicast/enabled") == "false"
    f = tmp_path / "z.json5"
    f.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:9"] } }')
    c = build_config(str(f), connect=["tcp/127.0.0.1:10"])
    assert json.loads(c.get_json("mode")) == "client"
    assert json.loads(c.get_json("connect/endpoints")) == ["tcp/127.0.0.1:10"]
    monkeypatch.setenv("ZENOH_CONFIG", str(f))
    assert json.loads(build_config().get_json("connect/endpoints")) == ["tcp/127.0.0.1:9"]
    f.write_text("{ mode: ")
    with pytest.raises(ValueError, match="z.json5"):
        build_config(str(f))

"""mav_bridge.hil: round trips through real pymavlink bytes, PX4 field conventions, robust parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mav_bridge import hil
from mav_bridge.hil.encode import _int, _uint8s


def sample_frame(t: int = 8000, gps_fix: int = 3) -> hil.SensorFrame:
    return hil.SensorFrame(
        time_usec=t,
        imu=hil.ImuBaro(np.array([0.12, -0.3, -9.79]), np.array([0.01, -0.02, 0.03]), np.array([0.21, 0.015, 0.43]),
                        95_461.2, 488.3, 11.8),
        gps=hil.GpsFix(gps_fix, 47.3977, 8.5456, 487.9, np.array([1.2, -0.4, 0.1]), 0.2, 0.3, 10),
        truth=hil.GroundTruth(np.array([0.9998, 0.01, -0.02, 0.0]), np.array([0.1, 0.2, -0.3]), 47.3977, 8.5456,
                              487.9, np.array([1.2, -0.4, 0.1]), 1.27, np.array([0.0, 0.0, -9.81])),
        joints=hil.JointState(np.linspace(-1, 1, 6), np.linspace(0, 0.5, 6), np.linspace(-2, 2, 6)),
        drives=hil.DriveState(np.full(6, -np.pi), np.full(6, 20.0), np.zeros(6), (2,) * 6),
        contact=hil.ContactState(np.full(6, 7.6), 0b111111, 0.0))


def decode_all(data: bytes) -> list[hil.SensorFrame]:
    parser, assembler = hil.HilCodec(), hil.SensorFrameAssembler()
    return [f for f in (assembler.add(m) for m in parser.parse(data)) if f is not None]


def test_sensor_frame_round_trip_and_px4_conventions():
    frame = sample_frame()
    data = hil.HilCodec().pack_sensor_frame(frame)
    msgs = hil.HilCodec().parse(data)
    assert [m.get_type() for m in msgs] == ["HIL_STATE_QUATERNION", "AVVMS_JOINT_STATE", "AVVMS_DRIVE_STATE",
                                            "AVVMS_CONTACT_STATE", "HIL_GPS", "HIL_SENSOR"]
    sensor, gps, truth = msgs[-1], msgs[-2], msgs[0]
    assert sensor.fields_updated == 0x1BFF and sensor.id == 0
    assert sensor.abs_pressure == pytest.approx(954.612, rel=1e-6)  # hPa
    assert gps.eph == 20 and gps.epv == 30 and gps.lat == round(47.3977e7) and gps.alt == 487900
    assert (gps.vn, gps.ve, gps.vd) == (120, -40, 10)
    assert truth.zacc == -1000 and truth.vx == 120  # mG, cm/s
    (back,) = decode_all(data)
    assert back.time_usec == 8000
    np.testing.assert_allclose(back.imu.accel_frd, frame.imu.accel_frd, rtol=1e-6)
    assert back.imu.abs_pressure_pa == pytest.approx(frame.imu.abs_pressure_pa, rel=1e-6)
    np.testing.assert_allclose(back.gps.vel_ned_m_s, frame.gps.vel_ned_m_s)
    assert back.gps.lat_deg == pytest.approx(frame.gps.lat_deg, abs=1e-7)
    np.testing.assert_allclose(back.truth.quat_wxyz, frame.truth.quat_wxyz, rtol=1e-6)
    np.testing.assert_allclose(back.joints.effort_n_m, frame.joints.effort_n_m, rtol=1e-6)
    assert back.drives.role == (2,) * 6 and back.contact.contact_mask == 63


def test_gps_without_fix_carries_no_position():
    data = hil.HilCodec().pack_sensor_frame(sample_frame(gps_fix=0))
    gps = [m for m in hil.HilCodec().parse(data) if m.get_type() == "HIL_GPS"][0]
    assert (gps.fix_type, gps.lat, gps.lon, gps.alt, gps.eph, gps.vel) == (0, 0, 0, 0, 65535, 65535)
    (back,) = decode_all(data)
    assert not back.gps.has_fix and math.isnan(back.gps.lat_deg)


def test_same_frames_give_the_same_bytes_and_parts_of_other_steps_are_dropped():
    a, b = hil.HilCodec(), hil.HilCodec()
    frames = [sample_frame(8000 * k) for k in range(3)]
    assert b"".join(a.pack_sensor_frame(f) for f in frames) == b"".join(b.pack_sensor_frame(f) for f in frames)
    msgs = hil.HilCodec().parse(a.pack_sensor_frame(sample_frame(24000)))
    assembler = hil.SensorFrameAssembler()
    for m in msgs[:-1]:
        assembler.add(m)
    other = hil.HilCodec().parse(hil.HilCodec().pack_sensor_frame(
        hil.SensorFrame(32000, sample_frame().imu, None, None, None, None, None)))
    frame = assembler.add(other[-1])  # HIL_SENSOR of another step: the pending parts are not its
    assert frame.time_usec == 32000 and frame.joints is None and frame.gps is None


def test_actuator_controls_and_torque_round_trip():
    codec = hil.HilCodec(src_system=1, src_component=1)
    bevel = np.array([np.pi, -np.pi, np.pi / 3, -np.pi / 3, 0.0, np.pi / 2])
    data = codec.pack_joint_torque(hil.JointTorqueCommand(16000, np.arange(6.0), True))
    data += codec.pack_actuator_controls(hil.ActuatorControls(16000, np.linspace(-1, 1, 6), bevel, True))
    torque_msg, ctrl_msg = hil.HilCodec().parse(data)
    assert list(ctrl_msg.controls[6:12]) == pytest.approx([1.0, -1.0, 1 / 3, -1 / 3, 0.0, 0.5], abs=1e-7)
    assert ctrl_msg.flags == 1
    ctrl = hil.actuator_controls_from_msg(ctrl_msg)
    np.testing.assert_allclose(ctrl.bevel_rad, bevel, atol=1e-6)
    np.testing.assert_allclose(ctrl.motor, np.linspace(-1, 1, 6), atol=1e-7)
    assert ctrl.lockstep and ctrl.time_usec == 16000 and len(ctrl.raw) == 16
    torque = hil.joint_torque_from_msg(torque_msg)
    assert torque.lockstep and torque.time_usec == 16000
    np.testing.assert_array_equal(torque.torque_n_m, np.arange(6.0))


def test_non_finite_values_pack_without_raising():
    frame = sample_frame()
    bad_truth = hil.GroundTruth(frame.truth.quat_wxyz, frame.truth.rates_frd, math.nan, math.inf, -math.inf,
                                np.array([1e9, math.nan, 0.0]), math.nan, np.array([math.inf, 0.0, 0.0]))
    data = hil.HilCodec().pack_sensor_frame(hil.SensorFrame(8000, frame.imu, None, bad_truth, None, None, None))
    truth = hil.HilCodec().parse(data)[0]
    assert (truth.lat, truth.lon, truth.vx, truth.vy, truth.xacc) == (0, 0, 32767, 0, 0)


def test_parser_skips_garbage_bad_crc_and_unknown_ids():
    codec = hil.HilCodec()
    good = codec.pack_statustext("hello")
    bad_crc = bytearray(codec.pack_statustext("broken"))
    bad_crc[-1] ^= 0xFF
    unknown = bytearray(codec.pack_statustext("unknown id"))
    unknown[7:10] = (45999).to_bytes(3, "little")  # no such message id
    stream = b"\x00\x01garbage" + bytes(bad_crc) + bytes(unknown) + good
    kinds = [m.get_type() for m in hil.HilCodec().parse(stream)]
    assert kinds == ["BAD_DATA", "BAD_DATA", "UNKNOWN_45999", "STATUSTEXT"]


def test_geodetic_round_trip():
    home = hil.GeodeticOrigin(47.397742, 8.545594, 488.0)
    p = np.array([1234.5, -678.9, -42.0])
    np.testing.assert_allclose(home.to_ned(*home.to_geodetic(p)), p, atol=1e-9)
    lat, lon, alt = home.to_geodetic(np.array([111.32, 0.0, 0.0]))
    assert lat - home.lat_deg == pytest.approx(1e-3, rel=1e-3) and alt == 488.0


def step_stream() -> bytes:
    """Every HIL step message (all optional parts present) and both answers, as the plant and autopilot pack them."""
    codec = hil.HilCodec()
    frame = sample_frame()
    full = hil.SensorFrame(
        frame.time_usec, frame.imu, frame.gps, frame.truth, frame.joints, frame.drives, frame.contact,
        odometry=hil.Odometry(np.array([1.0, -2.0, 0.5]), np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.3, 0.0, 0.1]),
                              np.array([0.0, 0.01, -0.02])),
        battery=hil.BatteryStatus(24.9, (4.15,) * 6, 12.5, 310.0, 27_000.0, 0.93, 3600.0, 1, 25.0),
        dvl=hil.DvlReading(96_000, np.array([0.2, -0.1, 0.05]), 3.2, 1.0),
        acoustic=hil.AcousticFix(4000, 47.3977, 8.5456, 480.0, 0.1, 0.2),
        esc=hil.EscTelemetry(np.full(6, 120.0), np.full(6, 24.9), np.full(6, math.nan)))
    return codec.pack_sensor_frame(full) + codec.pack_step_answer(8000, np.full(6, 0.5), np.full(6, 1.0), np.ones(6))


def fields(msg) -> dict[str, str]:
    """Field name -> repr of the value (arrays as tuples; NaN compares equal as text), for pymavlink messages and
    `HilMessage` views alike."""
    names = msg.get_fieldnames() if hasattr(msg, "get_fieldnames") else msg._fields
    return {n: repr(tuple(v) if isinstance(v, list) else v) for n, v in ((n, getattr(msg, n)) for n in names)}


def test_packed_bytes_are_what_pymavlink_packs():
    """Each frame re-packed by pymavlink from its decoded fields (same sequence number and source) is the same bytes:
    payload order, zero truncation and CRC of the precompiled packer match pymavlink's."""
    stream = step_stream()
    codec = hil.HilCodec()
    msgs = codec.parse(stream)
    assert len(msgs) == 15 and "BAD_DATA" not in [m.get_type() for m in msgs]
    repacked = b""
    for msg in msgs:
        codec.mav.seq, codec.mav.srcSystem, codec.mav.srcComponent = msg.get_seq(), msg.get_srcSystem(), \
            msg.get_srcComponent()
        repacked += bytes(msg.pack(codec.mav))
    assert repacked == stream


def test_fast_parser_matches_pymavlink_in_any_chunking():
    stream = step_stream()
    expected = [(m.get_type(), fields(m)) for m in hil.HilCodec().parse(stream)]
    for chunk in (1, 7, 64, len(stream)):
        codec, rx = hil.HilCodec(), bytearray(len(stream))  # rx: a receive buffer reused for every chunk
        got = []
        for k in range(0, len(stream), chunk):
            piece = stream[k:k + chunk]
            rx[:len(piece)] = piece
            got += codec.parse_hil(memoryview(rx)[:len(piece)])
        assert all(isinstance(m, hil.HilMessage) for m in got)
        assert [(m.get_type(), fields(m)) for m in got] == expected


def test_fast_parser_hands_bad_bytes_to_pymavlink():
    codec = hil.HilCodec()
    step = step_stream()
    bad_crc = bytearray(codec.pack_statustext("broken"))
    bad_crc[-1] ^= 0xFF
    bad_sensor = bytearray(step[-200:])  # the tail of the stream, cut mid-frame: garbage, then frames
    stream = b"\x00\x01garbage" + bytes(bad_crc) + step + bytes(bad_sensor) + step
    for chunk in (1, 50, len(stream)):
        slow, fast, rx = hil.HilCodec(), hil.HilCodec(), bytearray(len(stream))
        reference = [m for k in range(0, len(stream), chunk) for m in slow.parse(stream[k:k + chunk])]
        got = []
        for k in range(0, len(stream), chunk):  # through a reused receive buffer, as the server and client read
            piece = stream[k:k + chunk]
            rx[:len(piece)] = piece
            got += fast.parse_hil(memoryview(rx)[:len(piece)])
        # pymavlink's BAD_DATA items (chunking changes how pymavlink groups garbage) and the messages, in order
        assert [(m.get_type(), fields(m)) for m in got] == [(m.get_type(), fields(m)) for m in reference]
        kinds = [m.get_type() for m in got]
        assert kinds.count("BAD_DATA") >= 3 and kinds.count("HIL_SENSOR") >= 2


def test_integer_fields_round_clip_and_zero_non_finite_values():
    def reference(value, lo, hi):
        return 0 if not math.isfinite(value) else int(min(max(round(value), lo), hi))

    values = np.r_[np.random.default_rng(1).normal(0.0, 300.0, 2000), [0.5, 1.5, -0.5, -2.5, 255.5, -32768.5, 1e300,
                                                                        -1e300, math.inf, -math.inf, math.nan]]
    for lo, hi in ((0, 255), (-32768, 32767)):
        assert [_int(v, lo, hi) for v in values.tolist()] == [reference(v, lo, hi) for v in values.tolist()]
        assert [_int(v, lo, hi) for v in values[-20:]] == [reference(v, lo, hi) for v in values[-20:]]  # numpy floats
    assert _uint8s((0, 3, 255, 256, -1, 2.6)) == [0, 3, 255, 255, 0, 3]

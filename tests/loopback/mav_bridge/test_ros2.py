"""ROS 2 egress: frame conversions against hand-derived values, and CDR from the real bridge decoded by rosbags."""

from __future__ import annotations

import math
import time

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore
from zenoh import ext

from mav_bridge.ros2 import frd_to_flu, ned_to_enu, quat_ned_frd_to_enu_flu
from mav_bridge.streams import euler_from_quaternion, quaternion_from_euler
from tests.loopback.mav_bridge.conftest import BridgeProcess, Sender, client_session, send_heartbeat

TS = get_typestore(Stores.ROS2_JAZZY)


def test_heading_north_level_is_yaw_90_in_enu():
    q = quat_ned_frd_to_enu_flu([1.0, 0.0, 0.0, 0.0])
    assert np.allclose(np.sign(q[0]) * np.array(q), [math.sqrt(0.5), 0, 0, math.sqrt(0.5)])


def test_attitude_conversion_matches_rep103():
    # NED yaw psi (clockwise from north) is ENU yaw pi/2 - psi; roll about the forward axis keeps its sign
    # (FLU x = FRD x); pitch nose-up is positive in FRD and negative about FLU's y (left).
    for roll, pitch, yaw in [(0.0, 0.0, 0.3), (0.2, 0.0, 0.0), (0.0, 0.25, 0.0), (0.1, -0.2, 2.5)]:
        q_enu = quat_ned_frd_to_enu_flu(quaternion_from_euler([roll, pitch, yaw]))
        r, p, y = euler_from_quaternion(q_enu)
        assert np.allclose([r, p], [roll, -pitch], atol=1e-9)
        assert math.isclose(math.remainder(y - (math.pi / 2 - yaw), 2 * math.pi), 0.0, abs_tol=1e-9)


def test_vector_conversions():
    assert ned_to_enu([1.0, 2.0, 3.0]) == [2.0, 1.0, -3.0]
    assert frd_to_flu([1.0, 2.0, 3.0]) == [1.0, -2.0, -3.0]


def _feed(sender: Sender) -> None:
    mav = sender.mav(1)
    send_heartbeat(mav)
    mav.highres_imu_send(1_000_000, 0.5, 0.0, -9.81, 0, 0, 0, 0, 0, 0, 0, 0, 0, 20, 0x7)
    mav.local_position_ned_send(1500, 10.0, 20.0, -5.0, 0, 0, 0)
    mav.attitude_quaternion_send(1500, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3)
    mav.avvms_joint_state_send(1_500_000, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.0] * 6, [2.0] * 6)
    mav.gps_raw_int_send(1_500_000, 3, 473_977_420, 85_455_940, 488_000, 80, 120, 0, 0, 10, 535_000, 1500, 3000)


def _collect(session, key_expr: str, sender: Sender, want: int, with_attachment: bool = False) -> dict:
    got: dict[str, tuple[bytes, bytes | None]] = {}

    def on_sample(s):
        got[str(s.key_expr)] = (s.payload.to_bytes(), s.attachment.to_bytes() if s.attachment else None)
    sub = session.declare_subscriber(key_expr, on_sample)
    deadline = time.monotonic() + 10.0
    while len(got) < want:
        assert time.monotonic() < deadline, sorted(got)
        _feed(sender)
        time.sleep(0.05)
    sub.undeclare()
    return got


def _check_messages(by_topic: dict) -> None:
    pose = TS.deserialize_cdr(by_topic["pose"], "geometry_msgs/msg/PoseStamped")
    assert pose.header.frame_id == "map" and (pose.header.stamp.sec, pose.header.stamp.nanosec) == (1, 500_000_000)
    p, o = pose.pose.position, pose.pose.orientation
    assert (p.x, p.y, p.z) == (20.0, 10.0, 5.0)  # east, north, up
    assert np.allclose(abs(o.w), math.sqrt(0.5)) and np.allclose(abs(o.z), math.sqrt(0.5))
    imu = TS.deserialize_cdr(by_topic["imu"], "sensor_msgs/msg/Imu")
    w, a = imu.angular_velocity, imu.linear_acceleration
    assert np.allclose([w.x, w.y, w.z], [0.1, -0.2, -0.3]) and np.allclose([a.x, a.y, a.z], [0.5, 0.0, 9.81])
    assert imu.header.frame_id == "base_link" and imu.linear_acceleration_covariance[0] == 0.0
    joints = TS.deserialize_cdr(by_topic["joint_states"], "sensor_msgs/msg/JointState")
    assert joints.name == ["q1", "q2", "q3", "q4", "q5", "q6"]
    assert np.allclose(joints.position, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]) and np.allclose(joints.effort, 2.0)
    fix = TS.deserialize_cdr(by_topic["fix"], "sensor_msgs/msg/NavSatFix")
    assert np.isclose(fix.latitude, 47.397742) and np.isclose(fix.longitude, 8.545594)
    assert fix.altitude == 535.0 and fix.status.status == 0 and fix.position_covariance_type == 2
    assert np.allclose(np.diag(fix.position_covariance.reshape(3, 3)), [2.25, 2.25, 9.0])


def test_ros2dds_keys_carry_plain_cdr():
    proc = BridgeProcess("--ros2", "ros2dds")
    sender = Sender(proc.udp_port)
    session = client_session(proc.zenoh_endpoint)
    try:
        got = _collect(session, "avvms_1/*", sender, 4)
        assert set(got) == {"avvms_1/pose", "avvms_1/imu", "avvms_1/joint_states", "avvms_1/fix"}
        assert all(att is None for _, att in got.values())
        _check_messages({k.split("/")[-1]: data for k, (data, _) in got.items()})
    finally:
        session.close()
        sender.close()
        proc.stop()


def test_rmw_zenoh_keys_attachment_and_graph_tokens():
    proc = BridgeProcess("--ros2", "rmw_zenoh", "--ros2-domain", "3")
    sender = Sender(proc.udp_port)
    session = client_session(proc.zenoh_endpoint)
    try:
        got = _collect(session, "3/avvms_1/**", sender, 4)
        pose_key = [k for k in got if k.startswith("3/avvms_1/pose/")][0]
        assert pose_key == ("3/avvms_1/pose/geometry_msgs::msg::dds_::PoseStamped_/"
                            + TS.hash_rihs01("geometry_msgs/msg/PoseStamped"))
        for _data, attachment in got.values():
            assert len(attachment) == 33
            seq, stamp_ns, gid = ext.z_deserialize(tuple[ext.Int64, ext.Int64, bytes], zenoh.ZBytes(attachment))
            assert int(seq) >= 1 and abs(int(stamp_ns) - time.time_ns()) < 60e9 and len(gid) == 16
        _check_messages({k.split("/")[2]: data for k, (data, _) in got.items()})
        tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/3/**", timeout=2.0) if r.ok]
        assert any("/NN/%/%/avvms_bridge" in t for t in tokens)
        assert any("/MP/%/%/avvms_bridge/%avvms_1%pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_" in t
                   for t in tokens)
    finally:
        session.close()
        sender.close()
        proc.stop()

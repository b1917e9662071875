"""Optional ROS 2 egress: standard messages as CDR (rosbags) on the keys ROS 2 reads over Zenoh (docs/zenoh.md §3).

Styles: "ros2dds" puts raw CDR on `[<ns>/]avvms_<sysid>/<topic>` (zenoh-bridge-ros2dds maps that to the ROS topic
`/[<ns>/]avvms_<sysid>/<topic>`); "rmw_zenoh" puts CDR with the 33-byte attachment on
`<domain>/<topic>/<pkg>::msg::dds_::<Type>_/RIHS01_<hash>` and declares the node and publisher liveliness tokens.
(ROS names may not start with a digit, hence `avvms_<sysid>`.) Frames follow REP-103/105: MAVLink NED/FRD are
converted to ENU (frame_id "map") and FLU (frame_id "base_link").
"""

from __future__ import annotations

import logging
import math
import os
import time
from typing import Any

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore
from zenoh import ext

log = logging.getLogger(__name__)

TOPICS = {"pose": "geometry_msgs/msg/PoseStamped", "imu": "sensor_msgs/msg/Imu",
          "joint_states": "sensor_msgs/msg/JointState", "fix": "sensor_msgs/msg/NavSatFix"}
JOINT_NAMES = ("q1", "q2", "q3", "q4", "q5", "q6")
RMW_QOS = "::,10:,:,:,,"  # default QoS chunk of rmw_zenoh liveliness keys (reliable, volatile, keep last 10)
GPS_RAW_FRESH_S = 2.0
_SQRT_HALF = math.sqrt(0.5)
Q_ENU_NED = (0.0, _SQRT_HALF, _SQRT_HALF, 0.0)  # w, x, y, z: rotates NED vectors into ENU
Q_FRD_FLU = (0.0, 1.0, 0.0, 0.0)  # 180 deg about x: FLU vectors into FRD


def ned_to_enu(v: list[float]) -> list[float]:
    return [v[1], v[0], -v[2]]


def frd_to_flu(v: list[float]) -> list[float]:
    return [v[0], -v[1], -v[2]]


def quat_multiply(a: tuple | list, b: tuple | list) -> list[float]:
    """Hamilton product of quaternions w, x, y, z."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw]


def quat_ned_frd_to_enu_flu(q: list[float]) -> list[float]:
    """Attitude body FRD -> NED (w, x, y, z) as body FLU -> ENU: q_ENU_NED * q * q_FRD_FLU."""
    return quat_multiply(quat_multiply(Q_ENU_NED, q), Q_FRD_FLU)


def _complete(values: Any) -> bool:
    return values is not None and all(v is not None for v in values)


def _nan(values: list) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in values], dtype=np.float64)


class Ros2Egress:
    """Mirrors pose/imu/joint_states/fix of every sysid as ROS 2 CDR on one Zenoh session."""

    def __init__(self, session: zenoh.Session, style: str, namespace: str = "", domain: int = 0,
                 node: str = "avvms_bridge") -> None:
        if style not in ("ros2dds", "rmw_zenoh"):
            raise ValueError(f"ROS 2 egress style {style!r}: use ros2dds or rmw_zenoh")
        self.session, self.style, self.namespace, self.domain, self.node = session, style, namespace, domain, node
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.types = self.typestore.types
        self.publishers: dict[str, Any] = {}
        self.tokens: list[zenoh.LivelinessToken] = []
        self.seq = 0
        self.gid = os.urandom(16)
        self.accel_flu: dict[int, list[float]] = {}
        self.last_gps_raw: dict[int, float] = {}
        self.last_t: dict[int, float] = {}
        if style == "rmw_zenoh":
            self.tokens.append(session.liveliness().declare_token(
                f"@ros2_lv/{domain}/{session.zid()}/0/0/NN/%/%/{node}"))

    def topic(self, sysid: int, leaf: str) -> str:
        """ROS topic name, e.g. `/avvms_1/pose` or `/fleet/avvms_1/pose`."""
        return "/" + "/".join(c for c in (self.namespace, f"avvms_{sysid}", leaf) if c)

    def key(self, topic: str, ros_type: str) -> str:
        if self.style == "ros2dds":
            return topic.lstrip("/")
        pkg, kind, name = ros_type.split("/")
        return f"{self.domain}/{topic.lstrip('/')}/{pkg}::{kind}::dds_::{name}_/{self.typestore.hash_rihs01(ros_type)}"

    # --- inputs from the bridge ---------------------------------------------------------------------
    def on_stream(self, sysid: int, stream: str, payload: dict[str, Any]) -> None:
        if payload.get("t") is not None:
            self.last_t[sysid] = payload["t"]
        if stream == "pose":
            self._pose(sysid, payload)
        elif stream == "joints":
            msg = self.types["sensor_msgs/msg/JointState"](
                header=self._header(payload["t"], ""), name=list(JOINT_NAMES), position=_nan(payload["q"]),
                velocity=_nan(payload["qd"]), effort=_nan(payload["tau"]))
            self._put(sysid, "joint_states", msg)

    def on_message(self, sysid: int, msg: Any) -> None:
        name = msg.get_type()
        if name == "HIGHRES_IMU":
            self.accel_flu[sysid] = frd_to_flu([msg.xacc, msg.yacc, msg.zacc])
        elif name == "SCALED_IMU" and sysid not in self.accel_flu:
            self.accel_flu[sysid] = frd_to_flu([a * 9.80665e-3 for a in (msg.xacc, msg.yacc, msg.zacc)])  # mG
        elif name == "GPS_RAW_INT":
            self.last_gps_raw[sysid] = time.monotonic()
            self._fix_from_gps_raw(sysid, msg)
        elif name == "GLOBAL_POSITION_INT" and time.monotonic() - self.last_gps_raw.get(sysid, -1e9) > GPS_RAW_FRESH_S:
            status = self.types["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
            self._fix(sysid, msg.time_boot_ms / 1e3, status, msg.lat, msg.lon, msg.alt / 1e3, np.zeros(9), 0)

    # --- messages -----------------------------------------------------------------------------------
    def _header(self, t: float | None, frame_id: str) -> Any:
        t = max(0.0, t or 0.0)
        sec = int(t)
        stamp = self.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)
        return self.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def _pose(self, sysid: int, p: dict[str, Any]) -> None:
        if not (_complete(p["q"]) and _complete(p["position_ned"])):
            return
        T = self.types
        q = quat_ned_frd_to_enu_flu(p["q"])
        orientation = T["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0])
        x, y, z = ned_to_enu(p["position_ned"])
        position = T["geometry_msgs/msg/Point"](x=x, y=y, z=z)
        pose = T["geometry_msgs/msg/Pose"](position=position, orientation=orientation)
        self._put(sysid, "pose", T["geometry_msgs/msg/PoseStamped"](header=self._header(p["t"], "map"), pose=pose))
        omega = frd_to_flu(p["angular_velocity_frd"]) if _complete(p["angular_velocity_frd"]) else [0.0] * 3
        accel = self.accel_flu.get(sysid)
        unknown = np.array([-1.0] + [0.0] * 8)  # REP-145 / sensor_msgs: covariance[0] = -1 means "not provided"
        imu = T["sensor_msgs/msg/Imu"](
            header=self._header(p["t"], "base_link"), orientation=orientation, orientation_covariance=np.zeros(9),
            angular_velocity=T["geometry_msgs/msg/Vector3"](x=omega[0], y=omega[1], z=omega[2]),
            angular_velocity_covariance=np.zeros(9) if _complete(p["angular_velocity_frd"]) else unknown,
            linear_acceleration=T["geometry_msgs/msg/Vector3"](*(accel or [0.0] * 3)),
            linear_acceleration_covariance=np.zeros(9) if accel else unknown)
        self._put(sysid, "imu", imu)

    def _fix_from_gps_raw(self, sysid: int, msg: Any) -> None:
        # fix_type: 0-1 no fix, 2-3 fix, 4 DGPS (SBAS), 5-6 RTK (ground based augmentation)
        nav_status = -1 if msg.fix_type < 2 else 0 if msg.fix_type < 4 else 1 if msg.fix_type == 4 else 2
        status = self.types["sensor_msgs/msg/NavSatStatus"](status=nav_status, service=1)
        h_acc, v_acc = getattr(msg, "h_acc", 0), getattr(msg, "v_acc", 0)
        if h_acc and v_acc:  # mm
            cov, cov_type = np.diag([(h_acc / 1e3) ** 2] * 2 + [(v_acc / 1e3) ** 2]).ravel(), 2
        elif msg.eph != 65535 and msg.epv != 65535:  # DOP x 100: approximate, 1 m user range error
            cov, cov_type = np.diag([(msg.eph / 100) ** 2] * 2 + [(msg.epv / 100) ** 2]).ravel(), 1
        else:
            cov, cov_type = np.zeros(9), 0
        alt_ellipsoid = getattr(msg, "alt_ellipsoid", 0)
        alt_m = (alt_ellipsoid if alt_ellipsoid else msg.alt) / 1e3  # NavSatFix wants height above the ellipsoid
        # GPS_RAW_INT.time_usec may be UNIX time: stamp with the vehicle time of the latest stream instead
        self._fix(sysid, self.last_t.get(sysid), status, msg.lat, msg.lon, alt_m, cov, cov_type)

    def _fix(self, sysid: int, t: float | None, status: Any, lat_e7: int, lon_e7: int, alt_m: float,
             cov: np.ndarray, cov_type: int) -> None:
        msg = self.types["sensor_msgs/msg/NavSatFix"](
            header=self._header(t, "base_link"), status=status, latitude=lat_e7 / 1e7, longitude=lon_e7 / 1e7,
            altitude=alt_m, position_covariance=np.asarray(cov, dtype=np.float64), position_covariance_type=cov_type)
        self._put(sysid, "fix", msg)

    def _put(self, sysid: int, leaf: str, msg: Any) -> None:
        ros_type = TOPICS[leaf]
        topic = self.topic(sysid, leaf)
        pub = self.publishers.get(topic)
        if pub is None:
            pub = self.session.declare_publisher(self.key(topic, ros_type), encoding=zenoh.Encoding.APPLICATION_CDR,
                                                 congestion_control=zenoh.CongestionControl.DROP)
            self.publishers[topic] = pub
            if self.style == "rmw_zenoh":
                pkg, kind, name = ros_type.split("/")
                self.tokens.append(self.session.liveliness().declare_token(
                    f"@ros2_lv/{self.domain}/{self.session.zid()}/0/{len(self.publishers)}/MP/%/%/{self.node}/"
                    f"{topic.replace('/', '%')}/{pkg}::{kind}::dds_::{name}_/{self.typestore.hash_rihs01(ros_type)}/"
                    f"{RMW_QOS}"))
        data = bytes(self.typestore.serialize_cdr(msg, ros_type))
        if self.style == "rmw_zenoh":
            self.seq += 1
            pub.put(data, attachment=ext.z_serialize((ext.Int64(self.seq), ext.Int64(time.time_ns()), self.gid)))
        else:
            pub.put(data)

    def close(self) -> None:
        for token in self.tokens:
            token.undeclare()
        for pub in self.publishers.values():
            pub.undeclare()
        self.tokens.clear()
        self.publishers.clear()

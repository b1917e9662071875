"""Scenario `mission`: a mission file flown end to end through the real processes over MAVLink.

`run_mission(path, out_dir)` starts `avvms sitl` + `avvms autopilot` (GCS link on a free UDP port),
uploads the file's items with pymavlink's INT mission protocol, arms, sends MISSION_START, follows
MISSION_ITEM_REACHED / MISSION_CURRENT to the end and writes `report.json` (items reached with their
vehicle times, final position and domain, STATUSTEXTs) plus the autopilot's `.tlog` in `out_dir`.

`drive_fly_swim_items()` is the shipped example (examples/drive_fly_swim.plan / .waypoints) in the
"amphibious" world (autopilot/vehicle and sitl/world.py): start on the plateau at NED (-6, 0), drive
1.5 m north, turn the bevels to rotors, take off to 1.5 m, fly over the basin (x = 5 m), land on the
water, turn the bevels to thrusters, dive 2 m, move the end effector. Positions are
GLOBAL_RELATIVE_ALT_INT around the world origin (--home), the EE pose is LOCAL_NED.
"""

from __future__ import annotations

import json
import math
import socket
import time
from collections.abc import Callable
from pathlib import Path

from autopilot.mission.store import Cmd, Frame, MissionItem
from autopilot.vehicle_api import GeoPoint, ned_to_geo

WORLD_ORIGIN = GeoPoint(47.397742, 8.545594, 488.0)
REL = Frame.GLOBAL_RELATIVE_ALT_INT


def _wp(seq: int, command: int, north: float, east: float, rel_alt: float, origin: GeoPoint, **params) -> MissionItem:
    geo = ned_to_geo(origin, (north, east, 0.0))
    return MissionItem(seq, REL, command, param4=math.nan, x=round(geo.lat_deg * 1e7), y=round(geo.lon_deg * 1e7),
                       z=rel_alt, **params)


def _here(seq: int, command: int, rel_alt: float) -> MissionItem:
    """An item at the current horizontal position (lat = lon = 0)."""
    return MissionItem(seq, REL, command, param4=math.nan, x=0, y=0, z=rel_alt)


def _domain(seq: int, domain: int) -> MissionItem:
    """DO_SET_MODE keeping the navigation mode (custom, AUTO.MISSION) with the domain in param4 (DESIGN.md §3)."""
    return MissionItem(seq, Frame.MISSION, Cmd.DO_SET_MODE, param1=1, param2=4, param3=4, param4=domain)


EE_TARGET_NED = (5.3, 0.0, 2.3)  # m: 0.3 m ahead of where the work pose puts the EE under the dived hull


def drive_fly_swim_items(origin: GeoPoint = WORLD_ORIGIN, water_north_m: float = 5.0) -> list[MissionItem]:
    """The drive → fly → swim example mission (see the module docstring)."""
    ee_n, ee_e, ee_d = EE_TARGET_NED
    ee_n += water_north_m - 5.0
    return [
        _wp(0, Cmd.NAV_WAYPOINT, -4.5, 0.0, 0.0, origin),
        _domain(1, 2),
        _here(2, Cmd.NAV_TAKEOFF, 1.5),
        _wp(3, Cmd.NAV_WAYPOINT, water_north_m, 0.0, 1.5, origin),
        _here(4, Cmd.NAV_LAND, 0.0),
        _domain(5, 3),
        _wp(6, Cmd.NAV_WAYPOINT, water_north_m, 0.0, -2.0, origin),
        MissionItem(7, Frame.LOCAL_NED, Cmd.AVVMS_EE_POSE, param1=0.0, param2=0.0, param3=0.0, param4=4.0,
                    x=round(ee_n * 1e4), y=round(ee_e * 1e4), z=ee_d),
    ]


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _upload(conn, items: list[MissionItem], timeout_s: float = 10.0) -> None:
    """INT mission protocol upload (answering each MISSION_REQUEST_INT), until MISSION_ACK accepted."""
    conn.mav.mission_count_send(1, 1, len(items), 0)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=0.5)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            if m.type != 0:
                raise RuntimeError(f"mission upload refused (MAV_MISSION_RESULT {m.type})")
            return
        it = items[m.seq]
        conn.mav.mission_item_int_send(1, 1, it.seq, it.frame, it.command, int(it.seq == 0), it.autocontinue,
                                       it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, 0)
    raise TimeoutError("mission upload: no MISSION_ACK")


def _command(conn, command: int, *params: float, timeout_s: float = 30.0) -> int:
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, command, 0, *p)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if m is not None and m.command == command and m.result != 5:
            return int(m.result)
    raise TimeoutError(f"command {command}: no final COMMAND_ACK")


def run_mission(path: str | Path, out_dir: str | Path, *, speed: float = 0.0, seed: int = 1,
                sitl_args: tuple[str, ...] = ("--world", "amphibious", "--domain", "drive"),
                timeout_wall_s: float = 900.0, progress: Callable[[str], None] = print) -> dict:
    """Fly the mission file at `path` (QGC .plan or WPL 110) through the real processes; returns the report."""
    from pymavlink import mavutil

    from autopilot.mission.plan_files import load_mission_file
    from autopilot.scenarios.runner import free_tcp_port
    from avvms.launcher import ProcessGroup
    from mav_bridge import dialect

    plan = load_mission_file(path)
    items = plan.items
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    hil, port = f"tcp://127.0.0.1:{free_tcp_port()}", _free_udp_port()
    domain = sitl_args[sitl_args.index("--domain") + 1] if "--domain" in sitl_args else "drive"
    dialect.use_in_mavutil()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245, source_component=190)
    report: dict = {"mission": str(path), "items": len(items), "reached": [], "statustext": []}
    try:
        with ProcessGroup(out) as group:
            group.start("sitl", ["sitl", "--hil", hil, "--seed", str(seed), "--speed", str(speed),
                                 "--log-dir", str(out), *sitl_args])
            group.wait_ready("sitl", "listening on", timeout_s=60)
            group.start("autopilot", ["autopilot", "--hil", hil, "--domain", domain, "--log-dir", str(out),
                                      "--gcs", f"udpout://127.0.0.1:{port}", "--api", f"udpout://127.0.0.1:{_free_udp_port()}",
                                      "--bridge-out", f"udpout://127.0.0.1:{_free_udp_port()}"])
            if conn.wait_heartbeat(timeout=60) is None:
                raise TimeoutError(f"no HEARTBEAT from the autopilot:\n{group.tail('autopilot')}")
            _upload(conn, items)
            progress(f"mission: {len(items)} items uploaded")
            t0 = time.monotonic()
            for _ in range(50):  # the estimator needs its first frames before arming
                if _command(conn, 400, 1) == 0:
                    break
                time.sleep(0.2)
            if _command(conn, 300, 0, len(items) - 1) != 0:
                raise RuntimeError("MISSION_START refused")
            report.update(_follow(conn, items, report, t0, timeout_wall_s, group, progress))
    finally:
        conn.close()
    (out / "report.json").write_text(json.dumps(report, indent=2))
    return report


def _follow(conn, items, report: dict, t0: float, timeout_wall_s: float, group, progress) -> dict:
    last_seq, t_vehicle, pos, domain = len(items) - 1, 0.0, None, None
    while time.monotonic() - t0 < timeout_wall_s:
        dead = group.first_dead()
        if dead is not None:
            raise RuntimeError(f"{dead.name} died:\n{group.tail(dead.name)}")
        m = conn.recv_match(type=["MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT", "LOCAL_POSITION_NED",
                                  "AVVMS_DOMAIN_STATUS"], blocking=True, timeout=0.5)
        if m is None:
            continue
        kind = m.get_type()
        if kind == "LOCAL_POSITION_NED":
            t_vehicle, pos = m.time_boot_ms / 1000.0, [m.x, m.y, m.z]
        elif kind == "AVVMS_DOMAIN_STATUS":
            domain = int(m.domain)
        elif kind == "STATUSTEXT":
            report["statustext"].append(m.text)
            if m.text.startswith("Mission paused"):
                raise RuntimeError(m.text)
        elif kind == "MISSION_ITEM_REACHED" and m.seq not in [r["seq"] for r in report["reached"]]:
            report["reached"].append({"seq": m.seq, "command": items[m.seq].command, "t_s": t_vehicle})
            progress(f"mission: item {m.seq} reached at t = {t_vehicle:.1f} s")
        elif kind == "MISSION_CURRENT" and m.mission_state == 5 and report["reached"] \
                and report["reached"][-1]["seq"] == last_seq:
            return {"complete": True, "sim_s": t_vehicle, "wall_s": time.monotonic() - t0, "final_position_ned": pos,
                    "final_domain": domain}
    raise TimeoutError(f"mission not complete after {timeout_wall_s} s wall ({len(report['reached'])} items)")


def main_mission(args) -> int:
    """`avvms scenario run mission --mission FILE [--out DIR --speed X --seed N]`."""
    import sys

    from autopilot.mission.plan_files import PlanFileError

    try:
        report = run_mission(args.mission, args.out, speed=args.speed, seed=args.seed,
                             progress=lambda text: print(text, flush=True))
    except (OSError, PlanFileError, RuntimeError, TimeoutError) as exc:
        print(f"scenario mission failed: {exc}", file=sys.stderr)
        return 1
    print(f"mission complete: {len(report['reached'])}/{report['items']} items in {report['sim_s']:.1f} s sim "
          f"({report['wall_s']:.1f} s wall), final domain {report['final_domain']}")
    print(json.dumps({"report": f"{args.out}/report.json"}))
    return 0

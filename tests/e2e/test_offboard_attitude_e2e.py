"""FLY against the real sitl + autopilot, in file order on one vehicle: SET_ATTITUDE_TARGET (issue 4 item 5):
hovering in OFFBOARD, a 30 deg yaw is tracked while the client's own altitude loop sets the collective, more
thrust climbs, and when the set-points stop the offboard-loss failsafe holds; controller gains as parameters
(item 3): a PARAM_SET rebuilds the controller when disarmed, CTRL_TYPE while armed waits for the disarm;
MANUAL_CONTROL (item 6) in POSCTL and MANUAL moves, climbs and turns the vehicle. Durations are vehicle time."""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator

import pytest

from autopilot.modes.navigation import Domain, decode_custom_mode
from autopilot.stack import max_collective_n
from autopilot.vehicle.loader import load_description
from avvms.scenarios.gcs_client import GcsClient
from tests.e2e.conftest import ready_gcs, start_stack
from tests.support.vehicle_time import VehicleClock

YAW_RAD = math.radians(30.0)
IGNORE_BODY_RATES = 0b111


@pytest.fixture(scope="module")
def fly_gcs(tmp_path_factory):
    """A FLY stack for controller-level tests (attitude targets, gain rebuilds, sticks) on the truth estimator
    (`--estimator truth`, the plant's `--truth-link`). Open issue found with the EKF (issue 9 closing note): this
    stack, started in FLY and taken off by COMMAND_LONG right after convergence, yaws at up to 20 deg/s during
    the climb (the estimate follows the true yaw) and the POSCTL forward stick then moves 0.05 m instead of
    > 1 m; the same take-off in process (AutopilotLoop + PlantStepper, same seed) holds the heading within
    1 deg, so it is not yet understood."""
    stack = start_stack(tmp_path_factory.mktemp("att"), domain="fly", estimator="truth")
    try:
        with ready_gcs(stack) as g:
            yield g
    finally:
        stack.stop()


@pytest.fixture(scope="module")
def fly_clock(fly_gcs) -> Iterator[VehicleClock]:
    """The vehicle clock on the test's GCS link."""
    c = VehicleClock(fly_gcs.conn)
    yield c
    c.close()


def _mode(clock: VehicleClock, main_sub: tuple[int, int], vehicle_timeout_s: float):
    return clock.wait_msg("HEARTBEAT", lambda m: m.get_srcSystem() == 1 and
                          decode_custom_mode(m.custom_mode)[:2] == main_sub, vehicle_timeout_s)


def _disarmed(clock: VehicleClock, vehicle_timeout_s: float):
    return clock.wait_msg("HEARTBEAT", lambda m: m.get_srcSystem() == 1 and not m.base_mode & 128, vehicle_timeout_s)


def test_attitude_target_yaw_at_hover_thrust_then_loss_holds(fly_gcs, fly_clock):
    gcs, clock = fly_gcs, fly_clock
    desc = load_description()
    hover = desc.total_mass_kg * 9.81 / max_collective_n(desc, Domain.FLY)
    assert 0.3 < hover < 0.9
    ground_z = gcs.wait("LOCAL_POSITION_NED").z
    assert gcs.command_ack(400, 1).result == 0
    assert gcs.command_ack(22, 0, 0, 0, math.nan, math.nan, math.nan, 1.5).result == 0
    assert clock.wait_msg("LOCAL_POSITION_NED", lambda m: m.z < ground_z - 1.3, 25.0)  # airborne
    assert _mode(clock, (4, 3), 10.0)  # take-off ends in HOLD
    clock.wait_s(1.0)
    gcs.drain()
    z0 = gcs.wait("LOCAL_POSITION_NED").z
    q = (math.cos(YAW_RAD / 2), 0.0, 0.0, math.sin(YAW_RAD / 2))  # w, x, y, z
    state = {"z": z0, "vz": 0.0}

    def stream(seconds: float, thrust) -> list[float]:
        """SET_ATTITUDE_TARGET at 20 Hz for `seconds` of vehicle time; `thrust(z, vz)` is the client's collective
        (its own altitude loop on the latest LOCAL_POSITION_NED)."""
        sent = []

        def send() -> None:
            if (m := clock.last("LOCAL_POSITION_NED")) is not None:
                state.update(z=m.z, vz=m.vz)
            sent.append(thrust(state["z"], state["vz"]))
            gcs.mav.set_attitude_target_send(0, 1, 1, IGNORE_BODY_RATES, q, 0.0, 0.0, 0.0, sent[-1])
        clock.run_for(seconds, send)
        return sent

    def hold_altitude(z: float, vz: float) -> float:  # the plant is perturbed: the nominal hover is not exact
        return min(1.0, max(0.0, hover + 0.08 * (z - z0) + 0.1 * vz))
    stream(0.3, hold_altitude)
    assert gcs.command_ack(176, 1, 6, 0).result == 0  # OFFBOARD
    sent = stream(5.0, hold_altitude)
    gcs.drain()
    att = gcs.wait("ATTITUDE")
    p = gcs.wait("LOCAL_POSITION_NED")
    print(f"yaw {math.degrees(att.yaw):.2f} deg, roll {math.degrees(att.roll):.2f}, "
          f"pitch {math.degrees(att.pitch):.2f}, "
          f"dz {p.z - z0:+.3f} m, vz {p.vz:+.3f} m/s, nominal hover thrust {hover:.3f}, held at {sent[-1]:.3f}")
    assert abs(att.yaw - YAW_RAD) < math.radians(3.0), math.degrees(att.yaw)
    assert abs(att.roll) < math.radians(3.0) and abs(att.pitch) < math.radians(3.0)
    assert abs(p.z - z0) < 0.5
    held = sum(sent[-20:]) / 20
    stream(1.0, lambda z, vz: held + 0.1)  # more collective: climbs (the thrust is the force, not a request)
    gcs.drain()
    p1 = gcs.wait("LOCAL_POSITION_NED")
    print(f"after 1 s at +0.1 thrust: dz {p1.z - p.z:+.3f} m, vz {p1.vz:+.3f} m/s")
    assert p1.z < p.z - 0.2 and p1.vz < -0.3
    assert _mode(clock, (4, 3), 5.0)  # set-points stopped: HOLD after COM_OF_LOSS_T
    clock.wait_s(1.5)
    gcs.drain()
    assert abs(gcs.wait("LOCAL_POSITION_NED").vz) < 0.3  # HOLD holds the altitude
    assert gcs.command_ack(21).result == 0  # land (disarms on the ground)
    assert _disarmed(clock, 30.0)


def _set_param(gcs: GcsClient, name: str, value: float, ptype: int = 9) -> float:
    gcs.mav.param_set_send(1, 1, name.encode(), value, ptype)
    return gcs.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout_s=3.0).param_value


def _text(gcs: GcsClient, needle: str, timeout: float = 3.0):
    return gcs.wait("STATUSTEXT", lambda m: needle in m.text, timeout_s=timeout)


def test_gain_parameter_rebuilds_the_controller_when_disarmed_and_after_disarm(fly_gcs, fly_clock):
    gcs = fly_gcs
    assert _disarmed(fly_clock, 5.0)
    gcs.drain()
    assert _set_param(gcs, "SMC_AIR_KS_F", 20.0) == 20.0
    rebuilt = _text(gcs, "Ctrl rebuilt: SMC")
    assert rebuilt is not None and "KsA20/1" in rebuilt.text and "KsW30/2" in rebuilt.text, rebuilt
    gcs.mav.param_request_read_send(1, 1, b"SMC_AIR_KS_F", -1)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "SMC_AIR_KS_F", timeout_s=3.0).param_value == 20.0
    assert gcs.command_ack(400, 1).result == 0  # armed: a controller change waits for the disarm
    gcs.drain()
    ctrl_type_pid = struct.unpack("<f", struct.pack("<i", 1))[0]  # INT32, bytewise
    gcs.mav.param_set_send(1, 1, b"CTRL_TYPE", ctrl_type_pid, 6)
    assert _text(gcs, "CTRL_TYPE = 1: applies at the next disarm") is not None
    assert gcs.command_ack(400, 0).result == 0
    rebuilt = _text(gcs, "Ctrl rebuilt: PID")
    assert rebuilt is not None and "PID fair (SMC-matched)" in rebuilt.text, rebuilt
    ctrl_type_pid_plain = struct.unpack("<f", struct.pack("<i", 2))[0]  # disarmed: at once
    gcs.mav.param_set_send(1, 1, b"CTRL_TYPE", ctrl_type_pid_plain, 6)
    rebuilt = _text(gcs, "Ctrl rebuilt: PIDplain")
    assert rebuilt is not None and "w4/8/8" in rebuilt.text, rebuilt
    gcs.mav.param_set_send(1, 1, b"CTRL_TYPE", 0.0, 6)  # back to SMC with the default gains
    assert _text(gcs, "Ctrl rebuilt: SMC") is not None
    assert _set_param(gcs, "SMC_AIR_KS_F", 12.0) == 12.0
    assert "KsA12/1" in _text(gcs, "Ctrl rebuilt: SMC").text


def _sticks(gcs: GcsClient, clock: VehicleClock, seconds: float, x: int = 0, y: int = 0, z: int = 500,
            r: int = 0) -> None:
    """MANUAL_CONTROL at 20 Hz for `seconds` of vehicle time (x forward, y right, z throttle 0..1000 with
    500 = hold, r yaw)."""
    clock.run_for(seconds, lambda: gcs.mav.manual_control_send(1, x, y, z, r, 0))


def heading_frame(gcs: GcsClient, p0, p1) -> tuple[float, float]:
    """Displacement p0 -> p1 (LOCAL_POSITION_NED) as (forward, right) in the current heading frame (m)."""
    yaw = gcs.wait("ATTITUDE").yaw
    dx, dy = p1.x - p0.x, p1.y - p0.y
    return dx * math.cos(yaw) + dy * math.sin(yaw), -dx * math.sin(yaw) + dy * math.cos(yaw)


def test_manual_control_sticks_fly_in_posctl_and_manual(fly_gcs, fly_clock):
    gcs, clock = fly_gcs, fly_clock
    assert _disarmed(clock, 5.0)
    ground_z = gcs.wait("LOCAL_POSITION_NED").z
    assert gcs.command_ack(400, 1).result == 0
    assert gcs.command_ack(22, 0, 0, 0, math.nan, math.nan, math.nan, 1.5).result == 0
    assert clock.wait_msg("LOCAL_POSITION_NED", lambda m: m.z < ground_z - 1.3, 25.0)
    assert _mode(clock, (4, 3), 10.0)
    assert gcs.command_ack(176, 1, 3, 0).result == 0  # POSCTL
    gcs.drain()
    p0 = gcs.wait("LOCAL_POSITION_NED")
    _sticks(gcs, clock, 3.0, x=500, y=-500)  # half forward, half left
    gcs.drain()
    p1 = gcs.wait("LOCAL_POSITION_NED")
    fwd, right = heading_frame(gcs, p0, p1)
    print(f"POSCTL: forward {fwd:+.2f} right {right:+.2f} dz {p1.z - p0.z:+.2f} m")
    assert fwd > 1.0 and right < -1.0 and abs(p1.z - p0.z) < 0.3  # forward, left, altitude kept
    assert gcs.command_ack(176, 1, 1, 0).result == 0  # MANUAL
    gcs.drain()
    yaw0 = gcs.wait("ATTITUDE").yaw
    _sticks(gcs, clock, 2.0, r=500)  # yaw right
    gcs.drain()
    att = gcs.wait("ATTITUDE")
    _sticks(gcs, clock, 1.5, z=800)  # throttle up
    gcs.drain()
    p2 = gcs.wait("LOCAL_POSITION_NED")
    print(f"MANUAL: dyaw {math.degrees(att.yaw - yaw0):+.1f} deg, dz {p2.z - p1.z:+.2f} m")
    # the reference turns 0.4 rad/s x 2 s = 46 deg; the FLY yaw loop lags it (about 24 deg measured)
    assert att.yaw - yaw0 > math.radians(15) and p2.z < p1.z - 0.4  # turned clockwise, climbed
    _sticks(gcs, clock, 1.0)  # centred: stops
    assert gcs.command_ack(21).result == 0
    assert _disarmed(clock, 30.0)

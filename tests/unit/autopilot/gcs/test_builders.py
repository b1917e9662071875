"""Telemetry builders and geodesy against analytic values (no sockets)."""

from __future__ import annotations

import math

import pytest

from autopilot.gcs import telemetry
from autopilot.modes import navigation as nav
from autopilot.vehicle_api import Battery, GeoPoint, Home, LandedState, VehicleSnapshot, geo_to_ned, ned_to_geo

ORIGIN = GeoPoint(47.397742, 8.545594, 488.0)


def snap(**kw) -> VehicleSnapshot:
    base = dict(time_s=12.5, position_ned_m=(0.0, 0.0, 0.0), velocity_ned_m_s=(0.0, 0.0, 0.0),
                q_wxyz=(1.0, 0.0, 0.0, 0.0), angular_velocity_frd_rad_s=(0.0, 0.0, 0.0), armed=False,
                domain=nav.Domain.FLY, nav_mode=nav.HOLD, landed_state=LandedState.ON_GROUND, ground_contact=True,
                submerged_fraction=0.0, home=Home(ORIGIN))
    base.update(kw)
    return VehicleSnapshot(**base)


def q_from_euler(r: float, p: float, y: float) -> tuple[float, float, float, float]:
    cr, sr, cp, sp, cy, sy = (math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2), math.cos(y / 2),
                              math.sin(y / 2))
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


@pytest.mark.parametrize("rpy", [(0.1, -0.2, 0.3), (0.0, 0.0, -3.0), (-1.0, 1.2, 2.0)])
def test_euler_from_quaternion(rpy):
    assert telemetry.euler_from_q(q_from_euler(*rpy)) == pytest.approx(rpy, abs=1e-12)


def test_geodesy_round_trip_and_scale():
    p = ned_to_geo(ORIGIN, (100.0, -50.0, -20.0))
    assert p.alt_m == pytest.approx(508.0)
    assert (p.lat_deg - ORIGIN.lat_deg) * math.pi / 180 * 6378137.0 == pytest.approx(100.0)
    assert geo_to_ned(ORIGIN, p) == pytest.approx((100.0, -50.0, -20.0), abs=1e-9)


def test_global_position_and_vfr_hud_from_state():
    s = snap(position_ned_m=(10.0, 0.0, -5.0), velocity_ned_m_s=(3.0, 4.0, -1.0),
             q_wxyz=q_from_euler(0, 0, math.pi / 2), home=Home(ORIGIN, (0.0, 0.0, -1.0)))
    ctx = telemetry.StreamContext()
    g = telemetry.global_position_int(s, ctx)
    assert g.alt == 493000 and g.relative_alt == 4000  # home is 1 m above the origin
    assert (g.vx, g.vy, g.vz, g.hdg) == (300, 400, -100, 9000)
    assert g.time_boot_ms == 12500
    hud = telemetry.vfr_hud(s, ctx)
    assert hud.groundspeed == pytest.approx(5.0) and hud.heading == 90 and hud.climb == pytest.approx(1.0)
    gps = telemetry.gps_raw_int(s, ctx)
    assert gps.fix_type == 3 and gps.cog == round(math.degrees(math.atan2(4, 3)) * 100)


def test_battery_charge_state_thresholds():
    ctx = telemetry.StreamContext(battery_low=0.2, battery_critical=0.1)
    for remaining, state in ((0.5, 1), (0.15, 2), (0.05, 3), (math.nan, 0)):
        b = telemetry.battery_status(snap(battery=Battery(remaining=remaining)), ctx)
        assert b.charge_state == state
        assert b.battery_remaining == (-1 if math.isnan(remaining) else round(remaining * 100))
    b = telemetry.battery_status(snap(battery=Battery(voltage_v=15.2, current_a=12.34, consumed_mah=250)), ctx)
    assert b.voltages[0] == 15200 and b.voltages[1] == 65535 and b.current_battery == 1234


def test_capabilities_and_current_mode():
    s = snap(nav_mode=nav.RTL, domain=nav.Domain.SWIM)
    av = telemetry.autopilot_version(s, telemetry.StreamContext())
    assert av.capabilities == 4 | 8 | 16 | 64 | 128 | 256 | 8192
    cm = telemetry.current_mode(s, telemetry.StreamContext())
    assert cm.standard_mode == 5 and nav.decode_custom_mode(cm.custom_mode) == (4, 5, 3)

"""custom_mode encoding as pymavlink/MAVProxy decode it, mode tables per domain."""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil

from autopilot.modes import navigation as nav
from autopilot.modes.navigation import Domain, decode_custom_mode, encode_custom_mode

ALL = [nav.MANUAL, nav.POSCTL, nav.OFFBOARD, nav.TAKEOFF, nav.HOLD, nav.MISSION, nav.RTL, nav.LAND]


@pytest.mark.parametrize("domain", list(Domain))
@pytest.mark.parametrize("mode", ALL)
def test_round_trip_and_pymavlink_names(mode, domain):
    cm = encode_custom_mode(mode.main, mode.sub, int(domain))
    assert decode_custom_mode(cm) == (mode.main, mode.sub, int(domain))
    # MAVProxy shows exactly what pymavlink's PX4 decoder returns; the domain bits must not disturb it
    assert mavutil.interpret_px4_mode(1, cm) == mode.name
    assert cm & 0xFF == 0


def test_layout_matches_design():
    assert encode_custom_mode(4, 4, 2) == (4 << 24) | (4 << 16) | (2 << 8) == 0x04040200


def test_encode_rejects_out_of_range():
    with pytest.raises(ValueError):
        encode_custom_mode(256, 0, 1)


def test_parse_mode():
    assert nav.parse_mode(4, 3) == nav.HOLD
    assert nav.parse_mode(6, math.nan) == nav.OFFBOARD
    assert nav.parse_mode(4, 0) is None and nav.parse_mode(2, 0) is None and nav.parse_mode(math.nan, 0) is None
    assert nav.parse_mode(4.5, 3) is None


def test_availability_per_domain():
    assert nav.mode_available(nav.TAKEOFF, Domain.FLY) is None
    assert "not available in DRIVE" in nav.mode_available(nav.LAND, Domain.DRIVE)
    assert nav.available_modes(Domain.SWIM) == [nav.MANUAL, nav.POSCTL, nav.HOLD, nav.MISSION, nav.RTL, nav.OFFBOARD]
    assert len(nav.available_modes(Domain.FLY)) == 8


def test_standard_modes():
    assert nav.standard_mode(nav.POSCTL, Domain.FLY) == nav.StandardMode.POSITION_HOLD
    assert nav.standard_mode(nav.POSCTL, Domain.DRIVE) == nav.StandardMode.NON_STANDARD  # multicopter-only
    assert nav.mode_for_standard(nav.StandardMode.SAFE_RECOVERY, Domain.SWIM) == nav.RTL
    assert nav.mode_for_standard(nav.StandardMode.TAKEOFF, Domain.DRIVE) is None

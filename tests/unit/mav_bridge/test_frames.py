"""mav_bridge.frames: frame classes, altitude references, x/y scaling and the frame → local NED conversions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common

from mav_bridge import frames
from mav_bridge.frames import AltitudeReference, Frame
from mav_bridge.hil.geodesy import GeodeticOrigin

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
HOME_ALT = 490.5  # home 2.5 m above the origin
CURRENT = np.array([3.0, -4.0, -1.5])
GLOBAL = (Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT,
          Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT)
LOCAL = (Frame.LOCAL_NED, Frame.LOCAL_OFFSET_NED, Frame.BODY_NED, Frame.BODY_OFFSET_NED)


def test_frame_values_are_mavlinks():
    for frame in Frame:
        assert int(frame) == getattr(common, f"MAV_FRAME_{frame.name}")


def test_frame_classes():
    assert frames.GLOBAL_FRAMES == set(GLOBAL) and frames.LOCAL_FRAMES == set(LOCAL)
    assert frames.INT_FRAMES == {Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT, Frame.GLOBAL_TERRAIN_ALT_INT}
    assert frames.OFFSET_FRAMES == {Frame.LOCAL_OFFSET_NED, Frame.BODY_OFFSET_NED}
    assert frames.BODY_FRAMES == {Frame.BODY_NED, Frame.BODY_OFFSET_NED}
    assert all(frames.is_global(f) and not frames.is_local(f) for f in GLOBAL)
    assert all(frames.is_local(f) and not frames.is_global(f) for f in LOCAL)
    assert not frames.is_global(Frame.MISSION) and not frames.is_local(Frame.MISSION)


def test_altitude_references():
    assert [frames.altitude_reference(f) for f in GLOBAL] == [
        AltitudeReference.AMSL, AltitudeReference.HOME, AltitudeReference.AMSL, AltitudeReference.HOME,
        AltitudeReference.TERRAIN, AltitudeReference.TERRAIN]
    with pytest.raises(ValueError):
        frames.altitude_reference(Frame.LOCAL_NED)


@pytest.mark.parametrize("frame, expected", [(Frame.GLOBAL, 10.0), (Frame.GLOBAL_INT, 10.0),
                                             (Frame.GLOBAL_RELATIVE_ALT_INT, HOME_ALT + 10.0),
                                             (Frame.GLOBAL_TERRAIN_ALT, HOME_ALT + 10.0)])
def test_altitude_amsl(frame, expected):
    assert frames.altitude_amsl(frame, 10.0, HOME_ALT) == expected


def test_xy_scale():
    assert all(frames.xy_scale(f) == 1e7 for f in GLOBAL)
    assert all(frames.xy_scale(f) == 1e4 for f in LOCAL)
    assert frames.xy_scale(Frame.MISSION) == 1.0 and frames.xy_scale(21) == 1.0


def test_global_to_ned_inverts_the_geodetic_conversion():
    target = np.array([12.0, -7.0, -3.0])
    lat, lon, alt = ORIGIN.to_geodetic(target)
    np.testing.assert_allclose(frames.global_to_ned(Frame.GLOBAL_INT, lat, lon, alt, ORIGIN, HOME_ALT), target,
                               atol=1e-6)
    rel = alt - HOME_ALT
    np.testing.assert_allclose(frames.global_to_ned(Frame.GLOBAL_RELATIVE_ALT_INT, lat, lon, rel, ORIGIN, HOME_ALT),
                               target, atol=1e-6)


def test_global_to_ned_nan_stays_on_its_axis():
    lat, lon, alt = ORIGIN.to_geodetic(np.array([5.0, 6.0, -2.0]))
    for i, args in enumerate(((math.nan, lon, alt), (lat, math.nan, alt), (lat, lon, math.nan))):
        ned = frames.global_to_ned(Frame.GLOBAL, *args, ORIGIN, HOME_ALT)
        assert [math.isnan(v) for v in ned] == [j == i for j in range(3)]


def test_position_to_ned_local_keeps_current_on_nan_axes():
    ned = frames.position_to_ned(Frame.LOCAL_NED, 1.0, math.nan, -2.0, ORIGIN, HOME_ALT, CURRENT)
    np.testing.assert_array_equal(ned, [1.0, CURRENT[1], -2.0])


def test_position_to_ned_global_keeps_current_on_nan_axes():
    lat, _lon, _alt = ORIGIN.to_geodetic(np.array([8.0, 0.0, 0.0]))
    ned = frames.position_to_ned(Frame.GLOBAL_RELATIVE_ALT_INT, lat, math.nan, 4.0, ORIGIN, HOME_ALT, CURRENT)
    np.testing.assert_allclose(ned, [8.0, CURRENT[1], ORIGIN.alt_m - (HOME_ALT + 4.0)], atol=1e-6)


@pytest.mark.parametrize("frame", [Frame.MISSION, Frame.LOCAL_OFFSET_NED, Frame.BODY_NED, 21])
def test_position_to_ned_rejects_other_frames(frame):
    with pytest.raises(ValueError):
        frames.position_to_ned(frame, 0.0, 0.0, 0.0, ORIGIN, HOME_ALT, CURRENT)


def _executor_target(frame: int, x: int, y: int, z: float, current: np.ndarray) -> np.ndarray:
    """The formula MissionExecutor._target used before frames.py (reference for bit-identity)."""
    if frame in frames.GLOBAL_FRAMES:
        alt = (HOME_ALT + z) if frame not in (0, 5) else z
        if x == 0 and y == 0:
            return np.array([current[0], current[1], ORIGIN.alt_m - alt])
        ned = ORIGIN.to_ned(x / 1e7, y / 1e7, alt)
        return np.array((float(ned[0]), float(ned[1]), float(ned[2])))
    return np.array([x / 1e4, y / 1e4, z])


@pytest.mark.parametrize("frame", [*GLOBAL, Frame.LOCAL_NED, Frame.MISSION])
@pytest.mark.parametrize("x, y", [(0, 0), (473978000, 85456000), (-12345, 67890)])
def test_mission_item_to_ned_matches_the_executor_formula(frame, x, y):
    got = frames.mission_item_to_ned(frame, x, y, 2.5, ORIGIN, HOME_ALT, CURRENT)
    np.testing.assert_array_equal(got, _executor_target(frame, x, y, 2.5, CURRENT))

"""Worlds: the amphibious profile (plateau, shore, basin), registry, fields."""

import numpy as np
import pytest

from autopilot.vehicle.worlds import NO_GROUND_Z, WorldError, parse_world, world_geometry
from sitl.world import make_world, world_names


def test_amphibious_world_has_plateau_shore_and_basin():
    w = make_world()
    np.testing.assert_allclose(w.ground_height_ned(np.array([-6.0, 0.0, 2.0, 4.0, 9.0])), [0, 0, 1.5, 3.0, 3.0])
    np.testing.assert_allclose(w.ground_slope(np.array([-6.0, 2.0, 9.0])), [0.0, 0.75, 0.0])
    assert w.water_surface_z == 0.5 and w.has_water()
    assert w.ground_height_ned(w.land_start_xy[0]) < w.water_surface_z  # plateau is dry
    assert w.ground_height_ned(w.water_start_xy[0]) > w.water_surface_z + 2.0  # basin is deep


def test_registry_knows_the_worlds_and_names_them_on_error():
    assert {"amphibious", "flat", "pool", "sky"} <= set(world_names())
    assert not make_world("flat").has_water()
    assert make_world("sky").ground_height_ned(0.0) >= NO_GROUND_Z
    assert make_world("pool").ground_height_ned(0.0) > 10.0
    with pytest.raises(KeyError, match="amphibious"):
        make_world("moon")


def test_the_plant_world_is_the_shared_geometry():
    geom, w = world_geometry("amphibious"), make_world("amphibious")
    assert (w.profile_x_m, w.profile_z_m, w.water_surface_z) == (geom.ground_x_m, geom.ground_z_m, geom.water_surface_z)
    assert (w.land_start_xy, w.water_start_xy) == (geom.land_start_xy, geom.water_start_xy)
    assert w.ground_height_ned(geom.water_entry_xy[0]) > w.water_surface_z + 2.0  # missions come down on deep water


def test_malformed_worlds_are_refused_naming_the_key():
    for raw, key in (({"ground_x_m": [0.0]}, "ground_z_m"), ({"ground_x_m": [1.0, 0.0], "ground_z_m": [0, 0]},
                     "increase"), ({"water_surface_z_m": "deep"}, "water_surface_z_m"),
                     ({"land_start_xy_m": [1.0]}, "land_start_xy_m"), ({"moon_dust": 1}, "moon_dust")):
        with pytest.raises(WorldError, match=key):
            parse_world("bad", raw)


def test_current_and_wind_are_settable_and_validated():
    w = make_world()
    w.set_current(np.array([0.35, 0.1, 0.0]))
    w.set_wind([1.0, 2.0, 0.0])
    np.testing.assert_array_equal(w.current_ned(np.zeros(3)), [0.35, 0.1, 0.0])
    np.testing.assert_array_equal(w.wind_ned(), [1.0, 2.0, 0.0])
    with pytest.raises(ValueError):
        w.set_wind([np.nan, 0.0, 0.0])
    assert np.all(make_world().current_ned() == 0.0)  # fresh worlds do not share state

"""Vehicle description loader: the packaged description loads; every kind of bad field names the field."""

import copy
import math
import tomllib
from importlib import resources

import numpy as np
import pinocchio as pin
import pytest

from autopilot.vehicle.loader import DescriptionError, load_description, parse_description
from autopilot.vehicle.rigid_body import build_model


@pytest.fixture(scope="module")
def raw() -> dict:
    return tomllib.loads(resources.files("autopilot.vehicle").joinpath("avvms.toml").read_text())


def broken(raw: dict, edit) -> dict:
    doc = copy.deepcopy(raw)
    edit(doc)
    return doc


def test_packaged_description_loads_with_six_units_and_six_links():
    desc = load_description()
    assert len(desc.drives.units) == 6 and len(desc.arm.links) == 6
    assert desc.total_mass_kg == pytest.approx(desc.body.mass_kg + sum(lk.mass_kg for lk in desc.arm.links))


def test_pinocchio_model_total_mass_matches_the_description():
    desc = load_description()
    model = build_model(desc)
    assert pin.computeTotalMass(model) == pytest.approx(desc.total_mass_kg, rel=1e-12)
    assert model.nq == 13 and model.nv == 12
    np.testing.assert_allclose(model.armature[6:], [lk.armature_kg_m2 for lk in desc.arm.links])


def _set(path, value):
    def edit(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


def _delete(path):
    def edit(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return edit


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (_delete(("body", "mass_kg")), "body.mass_kg", "missing"),
        (_set(("body", "mass_kg"), "heavy"), "body.mass_kg", "number"),
        (_set(("body", "mass_kg"), True), "body.mass_kg", "number"),
        (_set(("body", "mass_kg"), -1.0), "body.mass_kg", "> 0"),
        (_set(("body", "height_m"), 0.0), "body.height_m", "> 0"),
        (_set(("body", "volume_m3"), math.nan), "body.volume_m3", "finite"),
        (_set(("body", "inertia_kg_m2"), [0.1, 0.1]), "body.inertia_kg_m2", "array of 3"),
        (_set(("body", "inertia_kg_m2"), [0.1, -0.1, 0.1]), "body.inertia_kg_m2[1]", "> 0"),
        (_set(("body", "added_mass"), [1.0, 1.0, 1.0, 0.0, -0.1, 0.0]), "body.added_mass[4]", ">= 0"),
        (_set(("body", "colour"), "red"), "body.colour", "unknown"),
        (_set(("drives", "servo_rate_rad_s"), math.inf), "drives.servo_rate_rad_s", "finite"),
        (_set(("drives", "unit"), []), "drives.unit", "array of 6"),
        (_set(("drives", "bevel_inclination_rad"), 2.0), "drives.bevel_inclination_rad", "pi/2"),
        (lambda d: d["drives"]["unit"][2].__setitem__("spin", 0), "drives.unit[2].spin", "+1 or -1"),
        (lambda d: d["drives"]["unit"][1].__setitem__("spin", 1.0), "drives.unit[1].spin", "integer"),
        (lambda d: d["arm"]["link"][3].__setitem__("q_min_rad", 5.0), "arm.link[3].q_min_rad", "< q_max"),
        (lambda d: d["arm"]["link"][0].__setitem__("radius_m", 0.0), "arm.link[0].radius_m", "> 0"),
        (lambda d: d["arm"]["link"][5].pop("length_m"), "arm.link[5].length_m", "missing"),
        (_set(("arm", "stow_rad"), [0.0, 0.0, 0.0, 0.0, 9.0, 0.0]), "arm.stow_rad[4]", "outside"),
        (_set(("environment", "gravity_m_s2"), 0), "environment.gravity_m_s2", "> 0"),
        (_set(("name",), 3), "name", "non-empty string"),
        (_set(("extras",), {}), "extras", "unknown section"),
    ],
)
def test_each_kind_of_bad_field_is_named(raw, edit, field, words):
    with pytest.raises(DescriptionError) as err:
        parse_description(broken(raw, edit))
    assert err.value.field == field
    assert field in str(err.value) and words in str(err.value)


def test_invalid_toml_file_is_reported(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[body\nmass_kg = 1")
    with pytest.raises(DescriptionError, match="not valid TOML"):
        load_description(path)

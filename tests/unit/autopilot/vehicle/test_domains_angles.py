"""The shared enums (numbered as the dialect) and angle helpers of autopilot/vehicle."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.vehicle.angles import wrap_angle, yaw_of, yaw_of_rotation
from autopilot.vehicle.domains import DOMAIN_KEYS, ROLE_OF_DOMAIN, Domain, DriveRole
from autopilot.vehicle.loader import load_description
from mav_bridge import dialect


def test_enums_carry_the_dialect_values():
    m = dialect.load()
    for d in Domain:
        assert d == getattr(m, f"AVVMS_DOMAIN_{d.name}")
    for r in DriveRole:
        assert r == getattr(m, f"AVVMS_DRIVE_ROLE_{r.name}")
    assert (Domain.DRIVE, Domain.FLY, Domain.SWIM) == (1, 2, 3)  # docs/interfaces.md §3
    assert ROLE_OF_DOMAIN[Domain.FLY] == DriveRole.ROTOR


def test_domain_parse_takes_members_and_flag_names():
    assert DOMAIN_KEYS == ("drive", "fly", "swim")
    assert Domain.parse("swim") is Domain.SWIM and Domain.parse(Domain.FLY) is Domain.FLY
    assert Domain.SWIM.key == "swim"
    with pytest.raises(ValueError, match="drive"):
        Domain.parse("dig")
    assert DriveRole.parse("thruster") is DriveRole.THRUSTER and DriveRole.parse(2) is DriveRole.WHEEL
    with pytest.raises(ValueError):
        DriveRole.parse("propeller")


def test_bevels_by_domain_member_or_name():
    drives = load_description().drives
    np.testing.assert_array_equal(drives.bevel_for_domain(Domain.FLY), drives.bevel_fly_rad)
    np.testing.assert_array_equal(drives.bevel_for_domain("swim"), drives.bevel_swim_rad)


def test_wrap_angle_is_half_open_and_keeps_the_shape():
    np.testing.assert_allclose(wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.1, -7.0])),
                               [-np.pi, -np.pi, -np.pi, 0.1, -7.0 + 2 * np.pi])
    assert isinstance(wrap_angle(4.0), float) and wrap_angle(4.0) == pytest.approx(4.0 - 2 * np.pi)


def test_yaw_of_quaternion_and_rotation_agree():
    psi = 2.5
    quat = np.array([0.0, 0.0, np.sin(psi / 2), np.cos(psi / 2)])
    rot = np.array([[np.cos(psi), -np.sin(psi), 0.0], [np.sin(psi), np.cos(psi), 0.0], [0.0, 0.0, 1.0]])
    assert yaw_of(quat) == pytest.approx(psi) and yaw_of_rotation(rot) == pytest.approx(psi)

"""Domain transition guards."""

from __future__ import annotations

from autopilot.modes.domain import DomainSituation, check_transition
from autopilot.modes.navigation import Domain


def sit(domain, contact=False, landed=False, submerged=0.0, busy=False):
    return DomainSituation(domain, busy, contact, landed, submerged)


def test_drive_needs_ground_contact():
    assert not check_transition(Domain.DRIVE, sit(Domain.SWIM, submerged=1.0)).allowed
    assert "ground contact" in check_transition(Domain.DRIVE, sit(Domain.SWIM, submerged=1.0)).reason
    assert check_transition(Domain.DRIVE, sit(Domain.SWIM, contact=True, submerged=0.3)).allowed


def test_swim_needs_water():
    r = check_transition(Domain.SWIM, sit(Domain.DRIVE, contact=True, submerged=0.1))
    assert not r.allowed and "water surface" in r.reason
    assert check_transition(Domain.SWIM, sit(Domain.DRIVE, contact=True, submerged=0.6)).allowed
    assert not check_transition(Domain.SWIM, sit(Domain.DRIVE, submerged=0.6), swim_submerged_fraction=0.8).allowed


def test_leaving_fly_needs_landed_or_on_water():
    r = check_transition(Domain.DRIVE, sit(Domain.FLY))
    assert not r.allowed and "landed or on water" in r.reason
    assert check_transition(Domain.DRIVE, sit(Domain.FLY, contact=True, landed=True)).allowed
    assert check_transition(Domain.SWIM, sit(Domain.FLY, submerged=0.7)).allowed
    assert check_transition(Domain.FLY, sit(Domain.DRIVE, contact=True)).allowed


def test_busy_is_temporary_and_same_domain_allowed():
    r = check_transition(Domain.FLY, sit(Domain.DRIVE, busy=True))
    assert not r.allowed and r.temporary
    assert check_transition(Domain.FLY, sit(Domain.FLY)).allowed

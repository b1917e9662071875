"""Domain transition guards and the one landed rule."""

from __future__ import annotations

from autopilot.modes.domain import DomainSituation, check_transition, landed
from autopilot.modes.navigation import Domain

SWIM_SUBM = 0.5  # DOM_SWIM_SUBM default


def sit(domain, contact=False, landed=False, submerged=0.0, busy=False):
    return DomainSituation(domain, busy, contact, landed, submerged)


def guard(target, situation, swim_submerged_fraction=SWIM_SUBM):
    return check_transition(target, situation, swim_submerged_fraction)


def test_drive_needs_ground_contact():
    assert not guard(Domain.DRIVE, sit(Domain.SWIM, submerged=1.0)).allowed
    assert "ground contact" in guard(Domain.DRIVE, sit(Domain.SWIM, submerged=1.0)).reason
    assert guard(Domain.DRIVE, sit(Domain.SWIM, contact=True, submerged=0.3)).allowed


def test_swim_needs_water():
    r = guard(Domain.SWIM, sit(Domain.DRIVE, contact=True, submerged=0.1))
    assert not r.allowed and "water surface" in r.reason
    assert guard(Domain.SWIM, sit(Domain.DRIVE, contact=True, submerged=0.6)).allowed
    assert not guard(Domain.SWIM, sit(Domain.DRIVE, submerged=0.6), swim_submerged_fraction=0.8).allowed


def test_leaving_fly_needs_landed_or_on_water():
    r = guard(Domain.DRIVE, sit(Domain.FLY))
    assert not r.allowed and "landed or on water" in r.reason
    assert guard(Domain.DRIVE, sit(Domain.FLY, contact=True, landed=True)).allowed
    assert guard(Domain.SWIM, sit(Domain.FLY, submerged=0.7)).allowed
    assert guard(Domain.FLY, sit(Domain.DRIVE, contact=True)).allowed


def test_busy_is_temporary_and_same_domain_allowed():
    r = guard(Domain.FLY, sit(Domain.DRIVE, busy=True))
    assert not r.allowed and r.temporary
    assert guard(Domain.FLY, sit(Domain.FLY)).allowed


def test_landed_rule_outside_fly_always_in_fly_on_contact_or_water():
    assert landed(Domain.DRIVE, False, 0.0) and landed(Domain.SWIM, False, 1.0)
    assert not landed(Domain.FLY, False, 0.0)
    assert landed(Domain.FLY, True, 0.0) and landed(Domain.FLY, False, 0.2)


def test_situation_of_applies_the_landed_rule():
    assert not DomainSituation.of(Domain.FLY, False, False, 0.0).landed
    assert DomainSituation.of(Domain.FLY, False, True, 0.0).landed
    assert not guard(Domain.DRIVE, DomainSituation.of(Domain.FLY, False, False, 0.0)).allowed
    assert guard(Domain.DRIVE, DomainSituation.of(Domain.FLY, False, True, 0.0)).allowed

"""DRIVE / FLY / SWIM transition guards (docs/interfaces.md §3): pure checks on the vehicle's situation.

A domain change turns the six bevel servos and changes the motors' role, so it is refused when unsafe:
DRIVE needs ground contact, SWIM needs the vehicle at or below the water surface (submerged at least the
DOM_SWIM_SUBM fraction), leaving FLY needs the vehicle landed or on the water. `check_transition` is the one
guard every caller uses (navigator, commander, mission executor, GCS commands); `landed` is the one rule of
"on the ground". No MAVLink, no physics here.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.modes.navigation import Domain


def landed(domain: Domain, in_contact: bool, submerged_fraction: float) -> bool:
    """The one "landed" rule: outside FLY always (wheels or hull carry it); in FLY on ground contact or on water."""
    return domain != Domain.FLY or in_contact or submerged_fraction > 0.0


@dataclass(frozen=True)
class DomainSituation:
    """What the guards look at. `submerged_fraction` 0..1 of the hull volume; `landed` as `landed()` decides."""

    domain: Domain
    transition_in_progress: bool
    ground_contact: bool
    landed: bool
    submerged_fraction: float

    @classmethod
    def of(cls, domain: Domain, transition_in_progress: bool, ground_contact: bool,
           submerged_fraction: float) -> DomainSituation:
        """The situation of a vehicle, `landed` by the one rule."""
        return cls(domain, transition_in_progress, ground_contact, landed(domain, ground_contact, submerged_fraction),
                   submerged_fraction)


@dataclass(frozen=True)
class GuardResult:
    """Whether a transition may start; `temporary` marks a refusal that may pass later by itself."""

    allowed: bool
    reason: str = ""
    temporary: bool = False


def check_transition(target: Domain, situation: DomainSituation, swim_submerged_fraction: float) -> GuardResult:
    """May the vehicle start changing from `situation.domain` to `target`? Reasons are user-facing text.

    `swim_submerged_fraction` is the DOM_SWIM_SUBM parameter: SWIM needs at least this submerged fraction.
    """
    if situation.transition_in_progress:
        return GuardResult(False, "domain transition already in progress", temporary=True)
    if target == situation.domain:
        return GuardResult(True, f"already in {target.name}")
    on_water = situation.submerged_fraction > 0.0
    if situation.domain == Domain.FLY and not (situation.landed or on_water):
        return GuardResult(False, f"leaving FLY needs the vehicle landed or on water (to {target.name})")
    if target == Domain.DRIVE and not situation.ground_contact:
        return GuardResult(False, "DRIVE needs ground contact")
    if target == Domain.SWIM and situation.submerged_fraction < swim_submerged_fraction:
        return GuardResult(False, f"SWIM needs the vehicle at or below the water surface "
                                  f"(submerged {situation.submerged_fraction:.2f} < {swim_submerged_fraction:.2f})")
    return GuardResult(True)

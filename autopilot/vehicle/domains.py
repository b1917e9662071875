"""The vehicle's domains and its drive units' roles, as the dialect numbers them (docs/interfaces.md §3, §4).

`Domain` values are the dialect's AVVMS_DOMAIN (and the domain byte of `custom_mode`); `DriveRole` values are
AVVMS_DRIVE_ROLE. Both are a MAVLink contract: do not renumber. The lower-case names ("drive", "fly",
"swim") are the spelling of the `--domain` flag and of the description's `bevel_<name>_rad` fields.
"""

from __future__ import annotations

from enum import IntEnum


class Domain(IntEnum):
    """Bevel configuration of the vehicle (the dialect's AVVMS_DOMAIN)."""

    DRIVE = 1  # land: the units are wheels
    FLY = 2  # air: the units are rotors
    SWIM = 3  # water: the units are thrusters

    @property
    def key(self) -> str:
        """Lower-case name, as the `--domain` flag spells it."""
        return self.name.lower()

    @classmethod
    def parse(cls, value: Domain | str) -> Domain:
        """The domain of a member or its flag name ("drive", "fly", "swim"); raises ValueError naming the choices."""
        if isinstance(value, Domain):
            return value
        try:
            return cls[str(value).upper()]
        except KeyError:
            raise ValueError(f"unknown domain {value!r}; expected one of {DOMAIN_KEYS}") from None


DOMAIN_KEYS: tuple[str, ...] = tuple(d.key for d in Domain)


class DriveRole(IntEnum):
    """What one drive unit is doing (the dialect's AVVMS_DRIVE_ROLE)."""

    TRANSITION = 0  # bevel turning between configurations, motor stopped
    ROTOR = 1  # unidirectional thrust in air
    WHEEL = 2  # axle lateral, rolling on the ground
    THRUSTER = 3  # bidirectional thrust in water

    @classmethod
    def parse(cls, value: DriveRole | str | int) -> DriveRole:
        """The role of a member, its value or its lower-case name ("rotor", ...); raises ValueError otherwise."""
        if isinstance(value, str):
            try:
                return cls[value.upper()]
            except KeyError:
                raise ValueError(f"unknown drive role {value!r}; expected one of "
                                 f"{[r.name.lower() for r in cls]}") from None
        return cls(value)


ROLE_OF_DOMAIN: dict[Domain, DriveRole] = {Domain.DRIVE: DriveRole.WHEEL, Domain.FLY: DriveRole.ROTOR,
                                           Domain.SWIM: DriveRole.THRUSTER}

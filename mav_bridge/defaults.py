"""Defaults shared by every process (docs/interfaces.md §2): home and control rate.

`mav_bridge` imports none of our packages, so the autopilot, the plant and the composition root all take
these from here. The default link endpoints live beside their URL parser in `mav_bridge.links`.
"""

from __future__ import annotations

DEFAULT_HOME: tuple[float, float, float] = (47.397742, 8.545594, 488.0)
"""Geodetic origin of the world NED frame: (lat deg, lon deg, alt m AMSL) of PX4 SITL, which MAVSDK and the
PX4 example scripts assume (`--home`)."""

DEFAULT_CONTROL_RATE_HZ: float = 125.0
"""Control loop rate (Hz): one autopilot step and one plant control period per lockstep frame."""

DEFAULT_CONTROL_PERIOD_S: float = 1.0 / DEFAULT_CONTROL_RATE_HZ
"""Control period (s) of `DEFAULT_CONTROL_RATE_HZ` (8 ms)."""

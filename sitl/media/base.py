"""What every medium provides: the wrenches it applies to the 7 bodies, given their kinematics."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sitl.dynamics import BodyKinematics
from sitl.world import World


@dataclass(frozen=True)
class FluidLoads:
    """Fluid loads on the bodies for one evaluation."""

    wrenches: np.ndarray  # (7, 6) applied wrenches, LOCAL joint frames (N, N m)
    added_mass: np.ndarray | None  # (7, 6, 6) effective added mass (LOCAL), None when negligible
    submerged: np.ndarray  # (7,) submerged fraction of each body


class Medium(Protocol):
    def body_wrenches(self, kin: BodyKinematics, submerged: np.ndarray, world: World) -> np.ndarray:
        """(7, 6) applied wrenches (LOCAL frames) of this medium on the bodies' shares in it."""
        ...

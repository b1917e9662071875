"""Socket-free harness: a real Commander + Navigator over a point vehicle that tracks every reference exactly.

No plant, no sockets, no processes. Each `step` feeds the navigator and the commander one `VehicleEstimate`
built from the vehicle's state, then moves the vehicle to the commander's reference configuration (perfect
tracking) and its bevels to the commanded angles (instant servos). Ground contact when the hull is at or
below `ground_z` (NED, m); the submerged fraction and GPS fix are set by the test.
"""

from __future__ import annotations

import numpy as np

from autopilot.commander import Commander
from autopilot.estimation.base import StateEstimate, VehicleEstimate
from autopilot.mission.store import MissionStore
from autopilot.modes.navigation import Domain
from autopilot.navigation.navigator import Navigator
from autopilot.params.store import ParamStore, default_specs
from autopilot.stack import StackOutput
from autopilot.vehicle.loader import load_description
from autopilot.vehicle_api import GeoPoint

DESC = load_description()
DT_S = 0.02
HOME = GeoPoint(47.397742, 8.545594, 488.0)


class FakeStack:
    """Stands in for the ControlStack: motors off, bevels as commanded; counts the calls."""

    def __init__(self) -> None:
        self.steps = 0
        self.idles = 0
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def step(self, domain, estimate, reference, bevel_command_rad, *, in_transition: bool = False) -> StackOutput:
        self.steps += 1
        return StackOutput(np.zeros(6), np.asarray(bevel_command_rad, float), np.zeros(6))

    def idle(self, domain, estimate, reference, bevel_command_rad) -> StackOutput:
        self.idles += 1
        return StackOutput(np.zeros(6), np.asarray(bevel_command_rad, float), np.zeros(6))


def make_estimate(q: np.ndarray, t: float, domain: Domain = Domain.DRIVE, *, contact: bool = True,
                  submerged: float = 0.0, gps: bool = True, bevel: np.ndarray | None = None,
                  v: np.ndarray | None = None) -> VehicleEstimate:
    bevel = DESC.drives.bevel_for_domain(domain) if bevel is None else bevel
    return VehicleEstimate(StateEstimate(np.asarray(q, float), np.zeros(12) if v is None else v, t),
                           np.asarray(bevel, float), np.zeros(6), (0,) * 6, bool(contact),
                           submerged, np.zeros(6), gps, np.zeros(3))


def level_q(p_ned=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    return np.r_[p_ned, 0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2), np.array(DESC.arm.stow_rad)]


class PointVehicle:
    """Commander + Navigator (their plain constructors) over a perfectly tracking point vehicle."""

    def __init__(self, domain: Domain = Domain.DRIVE, p_ned=(0.0, 0.0, 0.0), *, submerged: float = 0.0,
                 gps: bool = True, ground_z: float = 0.0):
        self.params = ParamStore(default_specs())
        self.missions = MissionStore()
        self.stack = FakeStack()
        self.commander = Commander(DESC, self.stack, domain,
                                   swim_submerged_fraction=lambda: self.params.get("DOM_SWIM_SUBM"))
        self.texts: list[str] = []
        self.navigator = Navigator(self.commander, self.params, self.missions, HOME, DT_S, self.texts.append)
        self.tasks: list[str] = []
        start_task = self.commander.start_task
        self.commander.start_task = lambda task: (self.tasks.append(task.name), start_task(task))[1]
        self.q = level_q(p_ned)
        self.t = 0.0
        self.bevel = np.asarray(DESC.drives.bevel_for_domain(domain), float)
        self.submerged, self.gps, self.ground_z = submerged, gps, ground_z
        self.contact: bool | None = None  # None: from the height

    def estimate(self) -> VehicleEstimate:
        contact = self.q[2] >= self.ground_z - 1e-3 if self.contact is None else self.contact
        return make_estimate(self.q, self.t, self.commander.domain, contact=contact, submerged=self.submerged,
                             gps=self.gps, bevel=self.bevel)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            est = self.estimate()
            self.navigator.step(est)
            out, reference = self.commander.step(est)
            if self.commander.armed and reference is not None:
                self.q = reference.q.copy()
                self.q[2] = min(self.q[2], self.ground_z)  # the ground holds the hull
            self.bevel = np.asarray(out.bevel_rad, float)
            self.t = round(self.t + DT_S, 9)

    def run_until(self, predicate, max_s: float) -> bool:
        """Step until `predicate()` holds (True) or `max_s` of vehicle time passed (False)."""
        for _ in range(int(max_s / DT_S)):
            if predicate():
                return True
            self.step()
        return predicate()

"""Allocator interface: effectiveness matrix + thrust limits + wrench -> thrusts and unallocated wrench.

The allocator never sees geometry (docs/allocation.md): it takes B (6 x n), bounds and tau = [F; M]
(body FRD, about the CG) and returns an `AllocationResult`. Implementations: `QpAllocator` (qp.py, the
production method: the priority-group QP, solved exactly by a compiled active-set method) and
`PseudoInverseAllocator` (pinv.py, pseudo-inverse + clip baseline).

Saturation design (docs/allocation.md §3).
- Fast path: if the minimum-norm exact solution B^+ tau respects the bounds it is the answer (the QP's
  optimum for a feasible wrench, to machine precision).
- Otherwise a QP. A weighted slack ||B f - tau||_S alone lets the largest residual (usually thrust)
  dominate and flips the sign of small axes (seen: -6.5 N m of yaw for a +0.3 N m request when thrust
  saturates). So the wrench is split into priority groups, each scaled by its own alpha_k in [0, 1]:
    group 0 (high): thrust Fz and roll/pitch torque Mx, My (altitude/depth and attitude);
    group 1 (low):  horizontal forces Fx, Fy and yaw torque Mz (position and heading).
  Scaling a group keeps its direction; the low group is given up before the high one (PX4's
  SequentialDesaturation also gives up yaw first). A small slack sigma (weights S per axis) remains
  for wrenches that no positive scale can reach within the bounds (e.g. a roll torque when a rotor is
  already at zero thrust), so the result degrades gracefully instead of dropping the whole group.
- The part of tau outside the range of B (a lateral force with all rotors vertical, rank 4) cannot be
  produced at any scale; it is removed first and reported as unallocated.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from autopilot.allocation._kernels import finish

log = logging.getLogger(__name__)

# priority group per wrench axis [Fx, Fy, Fz, Mx, My, Mz]: 0 = high, 1 = low
DEFAULT_AXIS_GROUP = (1, 1, 0, 0, 0, 1)
N_WRENCH = 6  # [Fx, Fy, Fz, Mx, My, Mz]


@dataclass(frozen=True)
class AllocationWeights:
    """QP weights (saturated case only; see the module docstring).

    Cost: 1/2 effort |f|^2 + 1/2 sigma' diag(slack * axis_slack) sigma + sum_k 1/2 p_k (alpha_k - 2)^2,
    p_k = reward[k] * tau_k' S tau_k. The target 2 puts alpha_k = 1 on its bound whenever it is reachable;
    reward[k] is about the fraction of group k that leaks into the slack instead of being scaled.
    """

    effort: float = 1e-8  # N^-2: only picks among equivalent solutions
    slack: float = 1e2
    axis_slack: tuple[float, ...] = (1.0, 1.0, 1.0, 10.0, 10.0, 10.0)  # moments ~ force / lever arm
    reward: tuple[float, float] = (1e-3, 1e-5)
    axis_group: tuple[int, ...] = DEFAULT_AXIS_GROUP
    range_tol: float = 1e-6  # singular values below range_tol * s_max count as zero

    def slack_diagonal(self) -> np.ndarray:
        return self.slack * np.asarray(self.axis_slack, dtype=float)

    def group_masks(self) -> tuple[np.ndarray, np.ndarray]:
        g = np.asarray(self.axis_group)
        return g == 0, g == 1


@dataclass(frozen=True)
class AllocationResult:
    """Thrust per unit (N), the wrench not produced (tau - B f, [N; N m]) and saturation flags.

    `saturation_mask` bit i is set when unit i sits at one of its bounds (failed units excluded);
    `saturated` is True when the unallocated wrench is non-negligible (for anti-windup upstream).
    `status`: "exact" (B^+ tau within the bounds), "solved" (the QP), "max_iter_reached", "pinv" (the baseline) or
    "rejected_input" when the inputs were not finite or min > max; `iterations`: the QP's active-set steps.
    """

    thrust_n: np.ndarray
    unallocated: np.ndarray
    saturation_mask: int
    saturated: bool
    status: str
    iterations: int = 0
    allocated: np.ndarray = field(default_factory=lambda: np.zeros(6))  # B f, the wrench produced
    scale: tuple[float, float] = (1.0, 1.0)  # alpha of the high and low priority group


class Allocator(Protocol):
    def allocate(self, effectiveness: np.ndarray, thrust_min_n: np.ndarray, thrust_max_n: np.ndarray,
                 wrench: np.ndarray) -> AllocationResult: ...


def build_result(effectiveness: np.ndarray, thrust_min_n: np.ndarray, thrust_max_n: np.ndarray,
                 wrench: np.ndarray, thrust_n: np.ndarray, status: str, iterations: int = 0,
                 scale: tuple[float, float] = (1.0, 1.0)) -> AllocationResult:
    """Clip to the bounds, compute the achieved/unallocated wrench and the saturation flags (`_kernels.finish`)."""
    f, achieved, unallocated = np.empty(thrust_n.size), np.empty(N_WRENCH), np.empty(N_WRENCH)
    mask, saturated = finish(effectiveness, thrust_min_n, thrust_max_n, wrench, thrust_n, f, achieved, unallocated)
    return AllocationResult(f, unallocated, mask, saturated, status, iterations, achieved, scale)


def inputs_finite(*arrays: np.ndarray) -> bool:
    ok = all(np.isfinite(a).all() for a in arrays)
    if not ok:
        log.warning("allocation input not finite; keeping the previous thrusts")
    return ok

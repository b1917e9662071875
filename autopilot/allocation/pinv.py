"""Pseudo-inverse allocation: f = clip(B^+ tau) (PX4 ControlAllocationPseudoInverse).

B^+ is the truncated-SVD pseudo-inverse of `_kernels.exact_solution` (failed units' columns zeroed; singular
values below rel_tol * s_max count as zero), so a rank-deficient B (all rotors vertical, rank 4) gives the
minimum-norm solution of the reachable part.
"""

from __future__ import annotations

import numpy as np

from autopilot.allocation._kernels import exact_solution
from autopilot.allocation.allocator import N_WRENCH, AllocationResult, build_result, inputs_finite


class PseudoInverseAllocator:
    """Clipped pseudo-inverse; exact while no bound binds, no priorities under saturation."""

    def __init__(self, n_units: int = 6, range_tol: float = 1e-6) -> None:
        self.n_units = n_units
        self.range_tol = range_tol

    def allocate(self, effectiveness: np.ndarray, thrust_min_n: np.ndarray, thrust_max_n: np.ndarray,
                 wrench: np.ndarray) -> AllocationResult:
        # fresh C-contiguous writable float64 copies: one compiled signature whatever the caller passes
        b, lo, hi, tau = (np.array(x, dtype=float) for x in (effectiveness, thrust_min_n, thrust_max_n, wrench))
        valid_shapes = b.shape == (N_WRENCH, self.n_units) and lo.shape == hi.shape == (self.n_units,)
        if not valid_shapes or tau.shape != (N_WRENCH,) or not inputs_finite(b, lo, hi, tau):
            return AllocationResult(np.zeros(self.n_units), np.zeros(N_WRENCH), 0, True, "rejected_input")
        reachable, f = np.empty(N_WRENCH), np.empty(self.n_units)
        exact_solution(b, lo, hi, tau, self.range_tol, reachable, f)
        return build_result(b, lo, hi, tau, f, "pinv")

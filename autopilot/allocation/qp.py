"""Bounded QP allocation: the priority-group QP, solved exactly by a compiled active-set method (docs/allocation.md
§3, §5).

    min  1/2 effort |f|^2 + 1/2 sigma' S sigma + sum_k 1/2 p_k (alpha_k - 2)^2
    s.t. B f - sigma - alpha_0 tau_0 - alpha_1 tau_1 = 0,   f_min <= f <= f_max,   0 <= alpha_k <= 1

tau_k are the priority groups of the reachable wrench (allocator.py explains the design). The slack is
eliminated (sigma = B f - G alpha), which leaves a strictly convex QP in z = [f; alpha] with box bounds only;
`_kernels.solve_box_qp` ends on its unique minimiser in a few active-set steps, warm-started from the previous
call's working set. A failed unit is excluded by the caller's bounds (0..0) and the others take over its share.
"""

from __future__ import annotations

import functools
import logging

import numpy as np

from autopilot.allocation._kernels import EXACT, MAX_ITER_REACHED, REJECTED, allocate_qp
from autopilot.allocation.allocator import N_WRENCH, AllocationResult, AllocationWeights

log = logging.getLogger(__name__)

N_GROUPS = 2


@functools.cache
def _load_kernel(n_units: int) -> None:
    """Load (or, with a cold cache, compile) the kernel now, once per process, not in the first control step: one
    saturated call on a dummy problem (unit B, bounds 0..1, a wrench of 2 N per axis)."""
    n = n_units
    allocate_qp(np.eye(N_WRENCH, n), np.zeros(n), np.ones(n), np.full(N_WRENCH, 2.0), 1e-6, np.ones(N_WRENCH),
                np.ones(N_WRENCH), np.ones(N_GROUPS), 1e-8, 100, False, np.zeros(n + N_GROUPS), np.zeros(n + N_GROUPS),
                np.empty(n), np.empty(N_WRENCH), np.empty(N_WRENCH))


class QpAllocator:
    """Active-set QP allocator for n units, warm-started from the previous QP's working set."""

    def __init__(self, n_units: int = 6, weights: AllocationWeights | None = None, *, max_iter: int = 100) -> None:
        self.n_units = n_units
        self.weights = weights or AllocationWeights()
        self.max_iter = max_iter
        self._slack = self.weights.slack_diagonal()
        self._high_mask = self.weights.group_masks()[0].astype(float)  # 1.0 on the high-priority axes
        self._reward = np.asarray(self.weights.reward, dtype=float)
        # warm start: z = [f; alpha] and its working set (-1 lower bound, +1 upper bound, 0 free)
        self._z = np.zeros(n_units + N_GROUPS)
        self._state = np.zeros(n_units + N_GROUPS)
        self._warm = False  # the previous call solved the QP (else start from the clipped exact solution)
        self._last: AllocationResult | None = None
        _load_kernel(n_units)

    def allocate(self, effectiveness: np.ndarray, thrust_min_n: np.ndarray, thrust_max_n: np.ndarray,
                 wrench: np.ndarray) -> AllocationResult:
        """Thrusts (N) that produce `wrench` ([N; N m], FRD about the CG) as well as the bounds allow."""
        # fresh C-contiguous writable float64 copies: one compiled signature whatever the caller passes
        b = np.array(effectiveness, dtype=float)
        lo, hi = np.array(thrust_min_n, dtype=float), np.array(thrust_max_n, dtype=float)
        tau = np.array(wrench, dtype=float)
        n = self.n_units
        if b.shape != (N_WRENCH, n) or lo.shape != (n,) or hi.shape != (n,) or tau.shape != (N_WRENCH,):
            return self._rejected(b.shape)
        thrust, achieved, unallocated = np.empty(n), np.empty(N_WRENCH), np.empty(N_WRENCH)
        w = self.weights
        code, mask, saturated = allocate_qp(b, lo, hi, tau, w.range_tol, self._slack, self._high_mask, self._reward,
                                            w.effort, self.max_iter, self._warm, self._z, self._state, thrust,
                                            achieved, unallocated)
        if code == REJECTED:
            return self._rejected(b.shape)
        self._warm = code > 0
        if code == EXACT:
            result = AllocationResult(thrust, unallocated, mask, saturated, "exact", 0, achieved)
        else:
            status, iterations = "solved", code
            if code == MAX_ITER_REACHED:
                log.warning("allocation QP: %d active-set iterations reached; keeping the last feasible point",
                            self.max_iter)
                status, iterations = "max_iter_reached", self.max_iter
            scale = (float(self._z[n]), float(self._z[n + 1]))
            result = AllocationResult(thrust, unallocated, mask, saturated, status, iterations, achieved, scale)
        self._last = result
        return result

    def _rejected(self, shape: tuple[int, ...]) -> AllocationResult:
        log.warning("allocation input rejected (shape %s; non-finite values or min > max)", shape)
        thrust = self._last.thrust_n if self._last is not None else np.zeros(self.n_units)
        return AllocationResult(thrust, np.zeros(N_WRENCH), 0, True, "rejected_input")

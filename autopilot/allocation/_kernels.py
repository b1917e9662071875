"""Compiled kernels of the allocators (docs/allocation.md §3, §5): the exact solution, the box QP, the result flags.

`allocate_qp` is the whole `QpAllocator.allocate` after the shape checks: input checks, the truncated-SVD exact
solution (§3 items 1-2), the QP when a bound binds, the result fields. `solve_box_qp` solves (3.1) of
docs/allocation.md with the slack eliminated (sigma = B f - G alpha):

    min_z 1/2 z' H z + c' z   s.t.  z_lo <= z <= z_hi,   z = [f (n); alpha (2)],
    H = M' S M + diag(effort (n), p),   M = [B, -G],   c = [0 (n); -2 p],   p_k = max(reward_k tau_k' S tau_k, 1e-9)

G = [tau_0, tau_1] are the priority groups of the reachable wrench. H is positive definite (effort > 0, p > 0),
so the minimiser is unique; the primal active-set method (Nocedal & Wright, Numerical Optimization, 2nd ed.,
§16.5) ends on it in a finite number of steps, each an equality-constrained solve on the free variables by
Cholesky.
"""

from __future__ import annotations

import numba
import numpy as np

# unallocated wrench below this (max over axes, relative to max(1, |tau|_inf)) counts as fully allocated
UNALLOCATED_TOL = 1e-4
BOUND_TOL_N = 1e-4  # a unit within this of a bound is saturated; bounds closer than this: a failed unit
FAST_PATH_TOL_N = 1e-9  # the exact solution may exceed a bound by this and still be the answer
# a bound multiplier counts as negative below -MULTIPLIER_TOL * (gradient scale)
MULTIPLIER_TOL = 1e-12
# allocate_qp's codes besides the QP's iteration count (> 0)
EXACT = 0
MAX_ITER_REACHED = -1
REJECTED = -2


@numba.njit(cache=True)
def svd_jacobi(a: np.ndarray, u: np.ndarray, s: np.ndarray, v: np.ndarray) -> None:  # pragma: no cover - compiled
    """Thin SVD a = u diag(s) v' of a (m, n), m >= n, by one-sided Jacobi rotations (Hestenes; Demmel & Veselic,
    SIAM J. Matrix Anal. Appl. 13(4), 1992) into u (m, n), s (n,), v (n, n); unsorted, u's columns of zero
    singular values are zero. A few small loops instead of LAPACK's gesdd: the same singular values to rounding,
    ~4 µs for 6 x 6 and little code to fetch when the caches are cold (the control loop's case)."""
    m, n = a.shape
    u[:, :] = a
    v[:, :] = 0.0
    for j in range(n):
        v[j, j] = 1.0
    for _sweep in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(m):
                    alpha += u[i, p] * u[i, p]
                    beta += u[i, q] * u[i, q]
                    gamma += u[i, p] * u[i, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                sn = c * t
                for i in range(m):
                    up = u[i, p]
                    u[i, p] = c * up - sn * u[i, q]
                    u[i, q] = sn * up + c * u[i, q]
                for i in range(n):
                    vp = v[i, p]
                    v[i, p] = c * vp - sn * v[i, q]
                    v[i, q] = sn * vp + c * v[i, q]
        if not rotated:
            break
    for j in range(n):
        norm = 0.0
        for i in range(m):
            norm += u[i, j] * u[i, j]
        s[j] = np.sqrt(norm)
        for i in range(m):
            u[i, j] = u[i, j] / s[j] if s[j] > 0.0 else 0.0


@numba.njit(cache=True)
def exact_solution(b: np.ndarray, lo: np.ndarray, hi: np.ndarray, tau: np.ndarray, rel_tol: float,
                   reachable: np.ndarray, f: np.ndarray) -> None:  # pragma: no cover - compiled
    """Reachable part of tau (6,) and the minimum-norm exact thrusts B^+ tau (n,), into `reachable` and `f`.

    Columns of failed units (hi - lo <= BOUND_TOL_N) are zeroed; B^+ is the truncated-SVD pseudo-inverse,
    singular values below rel_tol * s_max count as zero (a rank-4 B gives the reachable part's solution).
    """
    n = b.shape[1]
    u = np.empty((6, n))
    s = np.empty(n)
    v = np.empty((n, n))
    active = b.copy()
    for j in range(n):
        if hi[j] - lo[j] <= BOUND_TOL_N:
            active[:, j] = 0.0
    svd_jacobi(active, u, s, v)
    cutoff = rel_tol * max(s.max(), 1e-300)
    reachable[:] = 0.0
    f[:] = 0.0
    for k in range(n):
        if s[k] > cutoff:
            coeff = 0.0
            for i in range(6):
                coeff += u[i, k] * tau[i]
            for i in range(6):
                reachable[i] += u[i, k] * coeff
            for j in range(n):
                f[j] += v[j, k] * (coeff / s[k])


@numba.njit(cache=True)
def finish(b: np.ndarray, lo: np.ndarray, hi: np.ndarray, tau: np.ndarray, f: np.ndarray, thrust: np.ndarray,
           achieved: np.ndarray, unallocated: np.ndarray) -> tuple[int, bool]:  # pragma: no cover - compiled
    """Clip f to the bounds into `thrust` (N), B thrust into `achieved`, tau - achieved into `unallocated`;
    returns (saturation mask: bit i when unit i is at a bound, failed units excluded; saturated flag)."""
    n = b.shape[1]
    for j in range(n):
        thrust[j] = min(max(f[j], lo[j]), hi[j])
    mask = 0
    for j in range(n):
        failed = hi[j] - lo[j] <= BOUND_TOL_N
        if not failed and (thrust[j] <= lo[j] + BOUND_TOL_N or thrust[j] >= hi[j] - BOUND_TOL_N):
            mask |= 1 << j
    worst = 0.0
    size = 1.0
    for i in range(6):
        acc = 0.0
        for j in range(n):
            acc += b[i, j] * thrust[j]
        achieved[i] = acc
        unallocated[i] = tau[i] - acc
        worst = max(worst, abs(unallocated[i]))
        size = max(size, abs(tau[i]))
    return mask, worst > UNALLOCATED_TOL * size


@numba.njit(cache=True)
def allocate_qp(b: np.ndarray, lo: np.ndarray, hi: np.ndarray, tau: np.ndarray, rel_tol: float,
                slack: np.ndarray, high_mask: np.ndarray, reward: np.ndarray, effort: float, max_iter: int,
                warm: bool, z: np.ndarray, state: np.ndarray, thrust: np.ndarray, achieved: np.ndarray,
                unallocated: np.ndarray) -> tuple[int, int, bool]:  # pragma: no cover - compiled
    """One QpAllocator.allocate: (code, saturation mask, saturated); code EXACT, the QP's iterations (> 0),
    MAX_ITER_REACHED (z feasible) or REJECTED (non-finite input or lo > hi: nothing written).

    Shapes and units as in `solve_box_qp` and `finish`; `warm` False starts the QP from the exact solution
    clipped to the bounds with both groups in full, True from z and state (the previous QP's solution).
    """
    n = b.shape[1]
    for i in range(6):
        if not np.isfinite(tau[i]):
            return REJECTED, 0, True
        for j in range(n):
            if not np.isfinite(b[i, j]):
                return REJECTED, 0, True
    for j in range(n):
        if not (np.isfinite(lo[j]) and np.isfinite(hi[j])) or lo[j] > hi[j]:
            return REJECTED, 0, True
    reachable = np.empty(6)
    f = np.empty(n)
    exact_solution(b, lo, hi, tau, rel_tol, reachable, f)
    within = True  # the exact solution respects the bounds: it is the answer (the fast path)
    for j in range(n):
        if f[j] < lo[j] - FAST_PATH_TOL_N or f[j] > hi[j] + FAST_PATH_TOL_N:
            within = False
    code = EXACT
    if not within:
        if not warm:
            for j in range(n):
                z[j] = f[j]
                state[j] = -1.0 if f[j] < lo[j] else (1.0 if f[j] > hi[j] else 0.0)
            z[n:] = 1.0
            state[n:] = 1.0
        code = solve_box_qp(b, lo, hi, reachable, slack, high_mask, reward, effort, max_iter, z, state)
        f[:] = z[:n]
    mask, saturated = finish(b, lo, hi, tau, f, thrust, achieved, unallocated)
    return code, mask, saturated


@numba.njit(cache=True)
def solve_box_qp(b: np.ndarray, lo: np.ndarray, hi: np.ndarray, tau: np.ndarray, slack: np.ndarray,
                 high_mask: np.ndarray, reward: np.ndarray, effort: float, max_iter: int,
                 z: np.ndarray, state: np.ndarray) -> int:  # pragma: no cover - compiled
    """Minimise the box QP above in place; returns the iterations (MAX_ITER_REACHED: z feasible, not optimal).

    b (6, n), lo/hi (n,) N, tau (6,) the reachable wrench, slack (6,) diag S, high_mask (6,) 1.0 on the
    high-priority axes, reward (2,), effort N^-2. z (n + 2,) is the warm start on entry (made feasible here)
    and the solution on exit; state (n + 2,) the working set in and out: -1 at the lower bound, +1 at the
    upper one, 0 free (a unit with lo == hi is always fixed).
    """
    n = b.shape[1]
    m = n + 2
    mat = np.empty((6, m))  # M = [B, -G]
    for i in range(6):
        for j in range(n):
            mat[i, j] = b[i, j]
        mat[i, n] = -tau[i] * high_mask[i]
        mat[i, n + 1] = -tau[i] * (1.0 - high_mask[i])
    h = np.zeros((m, m))
    for j in range(m):
        for k in range(j, m):
            acc = 0.0
            for i in range(6):
                acc += mat[i, j] * slack[i] * mat[i, k]
            h[j, k] = acc
            h[k, j] = acc
    c = np.zeros(m)
    z_lo = np.empty(m)
    z_hi = np.empty(m)
    for j in range(n):
        h[j, j] += effort
        z_lo[j] = lo[j]
        z_hi[j] = hi[j]
    for k in range(2):
        p = 0.0
        for i in range(6):
            g_ik = tau[i] * (high_mask[i] if k == 0 else 1.0 - high_mask[i])
            p += g_ik * slack[i] * g_ik
        p = max(reward[k] * p, 1e-9)  # an empty group keeps a strictly convex alpha term
        h[n + k, n + k] += p
        c[n + k] = -2.0 * p
        z_lo[n + k] = 0.0
        z_hi[n + k] = 1.0
    # feasible start on the warm working set
    for j in range(m):
        if z_hi[j] - z_lo[j] <= 0.0:
            state[j] = 2.0  # fixed for this call
            z[j] = z_lo[j]
        elif state[j] < 0.0:
            z[j] = z_lo[j]
        elif state[j] > 0.0:
            z[j] = z_hi[j]
        else:
            z[j] = min(max(z[j], z_lo[j]), z_hi[j])
    scale = 0.0
    for j in range(m):
        scale = max(scale, h[j, j] * max(abs(z_lo[j]), abs(z_hi[j])) + abs(c[j]))
    tol = MULTIPLIER_TOL * scale
    grad = np.empty(m)
    free = np.empty(m, dtype=np.int64)
    chol = np.empty((m, m))
    step = np.empty(m)
    iterations = MAX_ITER_REACHED
    for it in range(max_iter):
        for j in range(m):
            acc = c[j]
            for k in range(m):
                acc += h[j, k] * z[k]
            grad[j] = acc
        nf = 0
        for j in range(m):
            if state[j] == 0.0:
                free[nf] = j
                nf += 1
        # Newton step on the free variables: H_FF d = -grad_F (Cholesky, H_FF positive definite)
        for a in range(nf):
            for e in range(a + 1):
                acc = h[free[a], free[e]]
                for k in range(e):
                    acc -= chol[a, k] * chol[e, k]
                chol[a, e] = np.sqrt(max(acc, 1e-300)) if a == e else acc / chol[e, e]
        for a in range(nf):
            acc = -grad[free[a]]
            for k in range(a):
                acc -= chol[a, k] * step[k]
            step[a] = acc / chol[a, a]
        for a in range(nf - 1, -1, -1):
            acc = step[a]
            for k in range(a + 1, nf):
                acc -= chol[k, a] * step[k]
            step[a] = acc / chol[a, a]
        # longest feasible step along d, up to 1
        t = 1.0
        blocking = -1
        blocking_side = 0.0
        for a in range(nf):
            j = free[a]
            if step[a] < 0.0 and z[j] + step[a] < z_lo[j]:
                t_j = (z_lo[j] - z[j]) / step[a]
            elif step[a] > 0.0 and z[j] + step[a] > z_hi[j]:
                t_j = (z_hi[j] - z[j]) / step[a]
            else:
                continue
            if t_j < t:
                t = t_j
                blocking = j
                blocking_side = -1.0 if step[a] < 0.0 else 1.0
        for a in range(nf):
            z[free[a]] += t * step[a]
        if blocking >= 0:
            z[blocking] = z_lo[blocking] if blocking_side < 0.0 else z_hi[blocking]
            state[blocking] = blocking_side
            continue
        # minimiser on this face: release the bound with the most negative multiplier, or stop
        worst = -tol
        release = -1
        for j in range(m):
            if state[j] == -1.0 or state[j] == 1.0:
                acc = c[j]
                for k in range(m):
                    acc += h[j, k] * z[k]
                multiplier = acc if state[j] < 0.0 else -acc
                if multiplier < worst:
                    worst = multiplier
                    release = j
        if release < 0:
            iterations = it + 1
            break
        state[release] = 0.0
    for j in range(m):
        if state[j] == 2.0:
            state[j] = 0.0
    return iterations

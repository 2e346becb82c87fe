"""Warm start by active set for a diagonal-Hessian QP whose data change a little between calls (control ticks).

The statics QP has a diagonal Hessian (a weighted sum of squares). For a guessed active set — the
variables fixed at a bound (F), the inequality rows ``C x ≤ u`` at their bound (a) — the KKT system
reduces, through ``x_f = −D (g_f + M_fᵀ λ)`` with ``D = H_ff⁻¹`` and ``M = [A; C_a]``, to the small
Schur system ``(M_f D M_fᵀ) λ = −(b_M − M_F x_F) − M_f D g_f`` (size n_eq + |a|, Cholesky). The result is
accepted only if it satisfies every KKT condition to ``tol``: free variables within their bounds,
inactive rows ``≤ u``, active-row multipliers ``z ≥ 0``, and the fixed variables' bound multipliers of
the right sign (ProxSuite's convention ``Hx + g + Aᵀy + Cᵀz + z_box = 0``). It is then the exact
solution of the QP (strictly convex: unique). Otherwise the caller solves with ProxSuite and takes the
new active set from its multipliers (:func:`active_set_from_multipliers`). Along a smooth trajectory
the active set rarely changes, so most ticks cost one small Cholesky instead of an interior solve.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["ActiveSetWorkspace", "active_set_from_multipliers", "solve_active_set_iterating", "solve_with_active_set",
           "sweep_right_hand_sides"]

_REFINE = 3  # refinement steps of the multipliers


@njit(cache=True)
def _chol_solve(L, k, rhs, out):
    """Solve ``L Lᵀ out = rhs`` (``L`` lower triangle of the first k rows; ``out`` may be ``rhs``)."""
    for p in range(k):
        acc = rhs[p]
        for t in range(p):
            acc -= L[p, t] * out[t]
        out[p] = acc / L[p, p]
    for p in range(k - 1, -1, -1):
        acc = out[p]
        for t in range(p + 1, k):
            acc -= L[t, p] * out[t]
        out[p] = acc / L[p, p]


@njit(cache=True)
def active_set_from_multipliers(z, z_box, lb, ub, threshold, fixed, active):
    """Active set of a solution: ``fixed`` (n,) −1 at lb / +1 at ub / 0 free; ``active`` (n_in,) rows at u."""
    for j in range(fixed.shape[0]):
        if z_box[j] < -threshold and math.isfinite(lb[j]):
            fixed[j] = -1
        elif z_box[j] > threshold and math.isfinite(ub[j]):
            fixed[j] = 1
        else:
            fixed[j] = 0
    for i in range(active.shape[0]):
        active[i] = z[i] > threshold


@njit(cache=True)
def solve_with_active_set(h, g, A, b, C, u, lb, ub, fixed, active, tol, x, lam, z, z_box, rows, W, S, r, factor_state):
    """Solve the QP (diagonal ``h`` (n,)) on the given active set; True if every KKT condition holds.

    See :func:`_solve_on_set` for the arrays.
    """
    return _solve_on_set(h, g, A, b, C, u, lb, ub, fixed, active, tol, x, lam, z, z_box, rows, W, S, r,
                         factor_state) == 1


@njit(cache=True)
def _solve_on_set(h, g, A, b, C, u, lb, ub, fixed, active, tol, x, lam, z, z_box, rows, W, S, r, factor_state):
    """Solve on the active set: 1 if every KKT condition holds, 0 if not, −1 if the system is singular.

    ``factor_state`` (1,) int: 1 when ``S`` already holds the Cholesky factor of this active set and these
    matrices (then only the right-hand side is new: a load sweep); set to 1 after factorizing.

    Outputs ``x`` (n,), ``z`` (n_in,), ``z_box`` (n,); scratch ``lam`` (n_eq + n_in,), ``rows``
    (n_eq + n_in,) int, ``W`` (n_eq + n_in, n), ``S`` (n_eq + n_in, n_eq + n_in), ``r`` (n_eq + n_in,).
    """
    n, n_eq, n_in = h.shape[0], A.shape[0], C.shape[0]
    for j in range(n):
        # a variable is fixed only at a finite bound: a bound that became infinite since the active set was
        # taken (a contact allowed again) frees the variable, so no infinite value enters the KKT system
        if fixed[j] == -1 and not math.isfinite(lb[j]):
            fixed[j] = 0
        elif fixed[j] == 1 and not math.isfinite(ub[j]):
            fixed[j] = 0
        if fixed[j] == -1:
            x[j] = lb[j]
        elif fixed[j] == 1:
            x[j] = ub[j]
        else:
            x[j] = 0.0
            if not h[j] > 0.0:
                return -1
    k = 0
    for i in range(n_eq):
        rows[k] = i
        k += 1
    for i in range(n_in):
        if active[i]:
            rows[k] = n_eq + i
            k += 1
    reuse = factor_state[0] == 1
    # W = M_f D^½ (rows of M over the free columns), S = W Wᵀ, r = −(c − M_F x_F) − M_f D g_f
    for p in range(k):
        ip = rows[p]
        c = b[ip] if ip < n_eq else u[ip - n_eq]
        acc = -c
        for j in range(n):
            mp = A[ip, j] if ip < n_eq else C[ip - n_eq, j]
            if fixed[j] == 0:
                if not reuse:
                    W[p, j] = mp / math.sqrt(h[j])
                acc -= mp * g[j] / h[j]
            else:
                if not reuse:
                    W[p, j] = 0.0
                acc += mp * x[j]
        r[p] = acc
    if not reuse:
        for p in range(k):
            for q in range(p + 1):
                acc = 0.0
                for j in range(n):
                    acc += W[p, j] * W[q, j]
                S[p, q] = acc
        # Cholesky S = L Lᵀ in place (lower triangle); a tiny pivot means dependent rows: give up
        for p in range(k):
            for q in range(p + 1):
                acc = S[p, q]
                for t in range(q):
                    acc -= S[p, t] * S[q, t]
                if p == q:
                    if not acc > 1e-14 * max(1.0, abs(S[p, p])):
                        return -1
                    S[p, p] = math.sqrt(acc)
                else:
                    S[p, q] = acc / S[q, q]
        factor_state[0] = 1
    _chol_solve(S, k, r, lam)
    for j in range(n):  # x_f = −D (g_f + M_fᵀ λ)
        if fixed[j] == 0:
            acc = g[j]
            for p in range(k):
                ip = rows[p]
                acc += (A[ip, j] if ip < n_eq else C[ip - n_eq, j]) * lam[p]
            x[j] = -acc / h[j]
    # iterative refinement against M x = c, updating x by increments: the contact columns' tiny
    # regularisation makes D span ~10 orders, and x_f recomputed from scratch loses ~1e-7 N·m to cancellation
    for _ in range(_REFINE):
        for p in range(k):
            ip = rows[p]
            acc = -(b[ip] if ip < n_eq else u[ip - n_eq])
            for j in range(n):
                acc += (A[ip, j] if ip < n_eq else C[ip - n_eq, j]) * x[j]
            r[p] = acc
        _chol_solve(S, k, r, r)
        for p in range(k):
            lam[p] += r[p]
        for j in range(n):
            if fixed[j] == 0:
                acc = 0.0
                for p in range(k):
                    ip = rows[p]
                    acc += (A[ip, j] if ip < n_eq else C[ip - n_eq, j]) * r[p]
                x[j] -= acc / h[j]
    for i in range(n_in):
        z[i] = 0.0
    for p in range(k):
        if rows[p] >= n_eq:
            z[rows[p] - n_eq] = lam[p]
    for j in range(n):  # z_box_F = −(h x + g + Mᵀ λ) on F
        if fixed[j] == 0:
            z_box[j] = 0.0
        else:
            acc = g[j] + h[j] * x[j]
            for p in range(k):
                ip = rows[p]
                acc += (A[ip, j] if ip < n_eq else C[ip - n_eq, j]) * lam[p]
            z_box[j] = -acc
    for j in range(n):  # a non-finite iterate (NaN data, overflow) is a failure, never a solution
        if not (math.isfinite(x[j]) and math.isfinite(z_box[j])):
            return -1
    for i in range(n_in):
        if not math.isfinite(z[i]):
            return -1
    return 1 if _worst_violation(C, u, lb, ub, fixed, active, tol, x, z, z_box) == 0 else 0


@njit(cache=True)
def _worst_violation(C, u, lb, ub, fixed, active, tol, x, z, z_box):
    """0 if the KKT conditions hold to ``tol``; else the largest violation, coded ``±(1 + index)``:
    variable j (``1 + j``: a free variable out of its bounds or a fixed one with a wrong-sign multiplier)
    or inequality row i (``−(1 + i)``: an inactive row above u or an active row with z < 0).

    NaN-safe: a condition whose violation is not a number counts as violated (``not v <= worst``), so a
    NaN never passes the check."""
    n, n_in = x.shape[0], C.shape[0]
    worst, code = tol, 0
    for j in range(n):
        if fixed[j] == 0:
            v = max(lb[j] - x[j], x[j] - ub[j])
        elif fixed[j] == -1:
            v = z_box[j]
        else:
            v = -z_box[j]
        if not v <= worst:
            if v != v:  # NaN: the worst there is
                return 1 + j
            worst, code = v, 1 + j
    for i in range(n_in):
        if active[i]:
            v = -z[i]
        else:
            acc = -u[i]
            for j in range(n):
                acc += C[i, j] * x[j]
            v = acc
        if not v <= worst:
            if v != v:
                return -(1 + i)
            worst, code = v, -(1 + i)
    return code


@njit(cache=True)
def solve_active_set_iterating(h, g, A, b, C, u, lb, ub, fixed, active, tol, max_changes, x, lam, z, z_box, rows,
                               W, S, r, factor_state):
    """:func:`solve_with_active_set` from the given active set, changing it one condition at a time.

    While the KKT check fails, the most violated condition is corrected (a variable out of its bounds
    is fixed at the violated bound, a fixed variable pulled away from it is freed, a violated row is
    activated, an active row with z < 0 released) and the system solved again, at most ``max_changes``
    times (a primal–dual active-set walk; it does not guard against cycling, hence the cap). Returns the
    number of changes made (≥ 0) on success, −1 on failure (the active set is then left as it ended).
    """
    for it in range(max_changes + 1):
        state = _solve_on_set(h, g, A, b, C, u, lb, ub, fixed, active, tol, x, lam, z, z_box, rows, W, S, r,
                              factor_state)
        if state == 1:
            return it
        if state == -1 or it == max_changes:  # singular (dependent active rows) or out of changes
            return -1
        code = _worst_violation(C, u, lb, ub, fixed, active, tol, x, z, z_box)
        factor_state[0] = 0  # the active set changes
        if code > 0:
            j = code - 1
            if fixed[j] == 0:
                fixed[j] = -1 if x[j] < lb[j] else 1
            else:
                fixed[j] = 0
        else:
            i = -code - 1
            active[i] = not active[i]
    return -1


@njit(cache=True)
def sweep_right_hand_sides(h, g, A, b0, db, C, u0, du, lb, ub, F, start, fixed, active, tol, max_changes, X, b, u,
                           lam, z, z_box, rows, W, S, r, factor_state):
    """Solve the QP for right-hand sides ``b = b0 + db f_k``, ``u = u0 + du f_k`` (``F`` (K, p)), k ≥ ``start``.

    Each point starts from the previous point's active set (:func:`solve_active_set_iterating`); the
    solutions go to ``X`` (K, n). Returns K when all are solved, else the first k that failed (the
    caller solves it another way, sets the active set from that solution and calls again from k + 1).
    """
    K, p = F.shape[0], F.shape[1]
    for k in range(start, K):
        for i in range(b.shape[0]):
            acc = b0[i]
            for c in range(p):
                acc += db[i, c] * F[k, c]
            b[i] = acc
        for i in range(u.shape[0]):
            acc = u0[i]
            for c in range(p):
                acc += du[i, c] * F[k, c]
            u[i] = acc
        if solve_active_set_iterating(h, g, A, b, C, u, lb, ub, fixed, active, tol, max_changes, X[k], lam,
                                      z, z_box, rows, W, S, r, factor_state) < 0:
            return k
    return K


class ActiveSetWorkspace:
    """Scratch arrays of the active-set solver for a QP of dimensions ``(n, n_eq, n_in)``."""

    def __init__(self, n: int, n_eq: int, n_in: int):
        k = n_eq + n_in
        self.fixed, self.active = np.zeros(n, dtype=np.int8), np.zeros(n_in, dtype=np.bool_)
        self.lam, self.rows = np.zeros(k), np.zeros(k, dtype=np.int64)
        self.W, self.S, self.r = np.zeros((k, n)), np.zeros((k, k)), np.zeros(k)
        self.z, self.z_box = np.zeros(n_in), np.zeros(n)
        self.b, self.u = np.zeros(n_eq), np.zeros(n_in)
        self.factor_state = np.zeros(1, dtype=np.int64)  # 1: S holds the factor of the current active set

"""Parametric active-set continuation for a QP whose right-hand side ``b`` alone changes.

For a strictly convex QP and a fixed active set (variables at a bound, inequality rows at their upper
side), the solution is affine in ``b``: it solves the equality-constrained KKT system

.. math::

    \\begin{bmatrix} H_{ff} & A_f^T & C_{af}^T \\\\ A_f & 0 & 0 \\\\ C_{af} & 0 & 0 \\end{bmatrix}
    \\begin{bmatrix} x_f \\\\ y \\\\ z_a \\end{bmatrix} =
    \\begin{bmatrix} -g_f - H_{fF} x_F \\\\ b - A_F x_F \\\\ u_a - C_{aF} x_F \\end{bmatrix}

(f: free variables, F: variables fixed at their bound, a: active inequality rows). Along a sweep the
inverse of that matrix is kept, and each new ``b`` costs one matrix–vector product plus a KKT check:
free variables inside their bounds, inactive rows satisfied, active-row multipliers ``z_a ≥ 0`` and
the fixed variables' bound multipliers of the right sign (ProxSuite's convention
``Hx + g + Aᵀy + Cᵀz + z_box = 0``). When the check fails the active set has changed: the fast path
(:class:`~shoulder_pin.solvers.proxqp.ProxQPSolver`, warm-started) solves that point and its active
set is taken for the next ones. Every returned solution satisfies the KKT conditions to ``tol``.
Only inequality rows of the form ``C x ≤ u`` (``l = −inf``) are supported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoulder_pin.errors import SolverError
from shoulder_pin.solvers.problem import QPProblem
from shoulder_pin.solvers.proxqp import ProxQPSolver

__all__ = ["ContinuationResult", "RhsContinuation"]


@dataclass(frozen=True)
class ContinuationResult:
    """One point of the continuation: the primal solution and how it was obtained."""

    x: np.ndarray
    status: str  # "optimal", or the fast path's status when it failed
    from_active_set: bool  # True: the KKT system of the known active set; False: the QP solver
    primal_residual: float


class RhsContinuation:
    """Solve ``problem`` for a sequence of right-hand sides ``b`` (see the module docstring).

    Args:
        problem: the QP (its ``b`` is the starting value); ``l`` must be −inf on every inequality row.
        tol: KKT check tolerance (feasibility and multiplier signs), same units as the rows.
        **solver_options: options of the fallback :class:`ProxQPSolver`.
    """

    def __init__(self, problem: QPProblem, *, tol: float = 1e-9, **solver_options):
        if problem.n_in and np.any(np.isfinite(problem.l)):
            raise SolverError("RhsContinuation supports only C x ≤ u rows (l = −inf)")
        self.problem = problem
        self.tol = float(tol)
        self._H, self._g, self._A, self._C = (np.asarray(problem.H), np.asarray(problem.g), np.asarray(problem.A),
                                               np.asarray(problem.C))
        self._u, self._lb, self._ub = np.asarray(problem.u), np.asarray(problem.lb), np.asarray(problem.ub)
        self._fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in, **solver_options)
        self._fast.setup(problem)
        self._kkt: tuple | None = None
        self.n_fallbacks = 0
        self.n_solves = 0

    def _factor(self, x: np.ndarray, z: np.ndarray, z_box: np.ndarray) -> None:
        """Take the active set of a solution (multipliers with a clear sign) and precompute, as affine
        maps of ``b``, everything the KKT check needs: x, the active-row multipliers, the fixed
        variables' bound multipliers and the inactive rows' values."""
        t = 1e-9
        lower = (z_box < -t) & np.isfinite(self._lb)
        upper = (z_box > t) & np.isfinite(self._ub)
        fixed = lower | upper
        free = ~fixed
        act = z > t if self.problem.n_in else np.zeros(0, bool)
        H, g, A, C = self._H, self._g, self._A, self._C
        fi, Fi, ai = np.flatnonzero(free), np.flatnonzero(fixed), np.flatnonzero(act)
        nf, ne, na = len(fi), A.shape[0], len(ai)
        Hf = H[fi]  # rows of the free variables
        Af, AF = A[:, fi], A[:, Fi]
        Ca = C[ai] if na else np.zeros((0, len(g)))
        K = np.zeros((nf + ne + na, nf + ne + na))
        K[:nf, :nf] = Hf[:, fi]
        K[:nf, nf:nf + ne] = Af.T
        K[nf:nf + ne, :nf] = Af
        if na:
            Caf = Ca[:, fi]
            K[:nf, nf + ne:] = Caf.T
            K[nf + ne:, :nf] = Caf
        try:
            Kinv = np.linalg.inv(K)
        except np.linalg.LinAlgError:
            self._kkt = None
            return
        x_fixed = np.where(lower, self._lb, self._ub)[Fi]
        r0 = np.zeros(nf + ne + na)
        r0[:nf] = -g[fi] - Hf[:, Fi] @ x_fixed
        r0[nf:nf + ne] = -AF @ x_fixed
        if na:
            r0[nf + ne:] = self._u[ai] - Ca[:, Fi] @ x_fixed
        s0, Sb = Kinv @ r0, Kinv[:, nf:nf + ne]  # solution = s0 + Sb b
        n = len(g)
        X0, Xb = np.zeros(n), np.zeros((n, ne))
        X0[fi], Xb[fi] = s0[:nf], Sb[:nf]
        X0[Fi] = x_fixed
        Y0, Yb = s0[nf:nf + ne], Sb[nf:nf + ne]
        Z0, Zb = s0[nf + ne:], Sb[nf + ne:]
        # bound multipliers of the fixed variables: z_box = −(H x + g + Aᵀ y + C_aᵀ z_a) on F
        HF = H[Fi]
        B0 = -(HF @ X0 + g[Fi] + AF.T @ Y0)
        Bb = -(HF @ Xb + AF.T @ Yb)
        if na:
            CaF = Ca[:, Fi].T
            B0 -= CaF @ Z0
            Bb -= CaF @ Zb
        inact = ~act
        Ci = C[inact] if self.problem.n_in else np.zeros((0, n))
        Q0, Qb = Ci @ X0, Ci @ Xb
        # one affine map V = V0 + Vb b of everything checked, with bounds lo ≤ V ≤ hi:
        # x (free: inside their bounds), inactive rows (≤ u), active multipliers (≥ 0), fixed bound
        # multipliers (≤ 0 at a lower bound, ≥ 0 at an upper bound)
        t, inf = self.tol, np.inf
        lo_x = np.where(free, self._lb - t, -inf)
        hi_x = np.where(free, self._ub + t, inf)
        low_F, up_F = lower[Fi], upper[Fi]
        V0 = np.concatenate([X0, Q0, Z0, B0])
        Vb = np.vstack([Xb, Qb, Zb, Bb])
        lo = np.concatenate([lo_x, np.full(len(Q0), -inf), np.full(len(Z0), -t), np.where(up_F, -t, -inf)])
        hi = np.concatenate([hi_x, self._u[inact] + t, np.full(len(Z0), inf), np.where(low_F, t, inf)])
        self._kkt = (V0, Vb, lo, hi, n)

    def _try_active_set(self, b: np.ndarray) -> np.ndarray | None:
        if self._kkt is None:
            return None
        V0, Vb, lo, hi, n = self._kkt
        v = V0 + Vb @ b
        if not ((v >= lo) & (v <= hi)).all():
            return None
        return v[:n]

    def solve(self, b: np.ndarray) -> ContinuationResult:
        """The solution for right-hand side ``b``."""
        b = np.asarray(b, dtype=float)
        self.n_solves += 1
        x = self._try_active_set(b)
        if x is not None:
            return ContinuationResult(x, "optimal", True, float(np.max(np.abs(self._A @ x - b), initial=0.0)))
        self.n_fallbacks += 1
        self._fast.update(b=b)
        res = self._fast.solve(warm_start=True)
        if res.status == "optimal":
            self._factor(np.asarray(res.x), np.asarray(res.z), np.asarray(res.z_box))
        else:
            self._kkt = None
        return ContinuationResult(np.array(res.x), res.status, False, float(res.primal_residual))

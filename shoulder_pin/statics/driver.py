"""The one driver of the pose QP: previous active set, then ProxSuite (warm, then cold), then another solver.

:class:`QPDriver` solves the QP held in a :class:`~shoulder_pin.statics.layout.PoseQP`'s arrays, in
place, for :func:`shoulder_pin.statics.solve`, trajectories, sweeps' set-up and
:class:`shoulder_pin.realtime.solver.RealtimeSolver` alike:

1. **active set**: if the Hessian is diagonal, the previous solve's active set (variables at a bound,
   cone rows at their bound) is tried first — a small Cholesky solve of the KKT system
   (:mod:`shoulder_pin.solvers.active_set`), corrected up to ``max_changes`` times, accepted only if
   every KKT condition holds to ``tol``;
2. **ProxSuite**, warm-started from the last point, then cold if the warm answer is not optimal; an
   "optimal" answer is re-solved on the active set its multipliers give, which must pass the same check
   (a stale warm start was seen to stop 1e-3 off the optimum);
3. **fallback**: the installed solvers of :data:`~shoulder_pin.statics.solution.FALLBACK_SOLVERS`
   through qpsolvers, when ProxSuite fails.

Whatever answered, the result is accepted only if it is finite, within its bounds and in
equilibrium to :data:`~shoulder_pin.statics.solution.RESIDUAL_TOL` (NaN-safe comparisons: a NaN
never passes); otherwise the status says what went wrong and the caller never sees "optimal".
Infinite bounds never enter the active-set KKT system (a contact allowed again frees its variable).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from shoulder_pin.errors import SolverError
from shoulder_pin.solvers import ProxQPSolver, QPProblem, QPResult
from shoulder_pin.solvers.active_set import (
    active_set_from_multipliers,
    solve_active_set_iterating,
)
from shoulder_pin.statics.layout import PoseQP
from shoulder_pin.statics.options import PROXQP_DEFAULTS
from shoulder_pin.statics.solution import RESIDUAL_TOL, first_fallback

__all__ = ["ACTIVE_SET_MAX_CHANGES", "ACTIVE_SET_TOL", "BOUND_TOL", "QPDriver"]

#: KKT tolerance of the active-set solves (rows in N·m, multipliers in their units), as ProxSuite's eps_abs
ACTIVE_SET_TOL = 1e-9
#: active-set changes a solve may make before it hands the QP to ProxSuite
ACTIVE_SET_MAX_CHANGES = 8
#: how far an accepted x may lie outside its bounds (activations, kN, N·m)
BOUND_TOL = 1e-7


class QPDriver:
    """Solves the QP of ``problem`` (a :class:`PoseQP`, filled) into :attr:`x`; see the module docstring.

    Args:
        problem: the pose QP whose arrays each :meth:`solve` reads (after its ``fill``).
        max_iter: ProxSuite's iteration cap per solve.
        fallback: try the installed fallback solvers when ProxSuite fails.
        fallback_on_infeasible: also when ProxSuite reports "infeasible" with a certificate (a few ms with
            qpsolvers' back-ends; :class:`~shoulder_pin.realtime.solver.RealtimeSolver` turns it off to keep
            infeasible ticks short and reports ProxSuite's certificate).

    Attributes after :meth:`solve`: ``x`` (n,), ``method`` ("active_set", "proxsuite", "proxsuite_cold" or
    a qpsolvers name), ``n_active_set`` (solves answered by the active set).
    """

    def __init__(self, problem: PoseQP, *, max_iter: int = int(PROXQP_DEFAULTS["max_iter"]), fallback: bool = True,
                 fallback_on_infeasible: bool = True):
        pr = self.problem = problem
        n, n_eq, n_in = pr.n, pr.n_eq, pr.n_in
        self.fallback = fallback
        self.fallback_on_infeasible = fallback_on_infeasible
        settings: dict[str, Any] = {**PROXQP_DEFAULTS, "max_iter": int(max_iter)}
        self._solver = ProxQPSolver(n, n_eq, n_in, **settings)
        self._set_up = False
        self.x = np.zeros(n)
        self._x_proxsuite = np.zeros(n)
        self.use_active_set = bool(np.all(pr.H == np.diag(np.diag(pr.H)))) and bool(np.all(np.isneginf(pr.l)))
        self.fixed, self.active = np.zeros(n, dtype=np.int8), np.zeros(n_in, dtype=np.bool_)
        self.have_active_set = False
        self._h = np.zeros(n)
        self._z_all = np.zeros(n_in + n)
        k = n_eq + n_in
        self._lam, self._rows = np.zeros(k), np.zeros(k, dtype=np.int64)
        self._W, self._S, self._r = np.zeros((k, n)), np.zeros((k, k)), np.zeros(k)
        self._factor_state = np.zeros(1, dtype=np.int64)
        self._Ax = np.zeros(n_eq)
        self._gap = np.zeros(n)
        self.method = ""
        self.n_active_set = 0
        self.max_changes = ACTIVE_SET_MAX_CHANGES  # active-set corrections per solve before ProxSuite
        self.residual = math.nan

    # -- the driver ------------------------------------------------------------------------------
    def solve(self) -> tuple[str, int]:
        """Solve the filled QP; ``(status, ProxSuite iterations)``, ``self.x`` the solution.

        "optimal" only if :meth:`accept` passes; otherwise ProxSuite's or the fallback's status, or "error"
        for an answer that failed the checks.
        """
        pr = self.problem
        if not self.data_finite():  # no solver is given NaN or inf data (they iterate to their cap on it)
            self.x[:] = math.nan
            self.residual = math.nan
            self.have_active_set = False
            self.method = "not_solved"
            return "error", 0
        if self.use_active_set:
            np.copyto(self._h, np.diagonal(pr.H))
            if self.have_active_set and self._active_set_solve() >= 0 and self.accept():
                self.n_active_set += 1
                self.method = "active_set"
                return "optimal", 0
        status, iterations = self._proxsuite()
        if status == "optimal" and self.accept():
            return status, iterations
        if status == "optimal":  # ProxSuite said optimal, the checks disagree
            status = "error"
        self.have_active_set = False
        if self.fallback and (status != "infeasible" or self.fallback_on_infeasible):
            try:
                qp = QPProblem.build(pr.H, pr.g, A=pr.A, b=pr.b, C=pr.C, l=pr.l, u=pr.u, lb=pr.lb, ub=pr.ub)
            except SolverError:  # data no back-end accepts (e.g. bounds crossing): nothing to fall back on
                return status, iterations

            def take(res: QPResult) -> bool:  # the driver's own checks, bounds included, on self.x
                if res.status != "optimal":
                    return False
                np.copyto(self.x, res.x)
                return self.accept()

            res = first_fallback(qp, take)
            if res is not None:
                self.method = res.solver
                return "optimal", iterations
        return status, iterations

    def data_finite(self) -> bool:
        """True if the QP's data are finite (the sums of H, g, A, b, C and u: a NaN or inf anywhere makes
        its array's sum non-finite; no temporaries)."""
        pr = self.problem
        total = float(pr.H.sum()) + float(pr.g.sum()) + float(pr.A.sum()) + float(pr.b.sum())
        if pr.n_in:
            total += float(pr.C.sum()) + float(pr.u.sum())
        return math.isfinite(total)

    def accept(self) -> bool:
        """The checks of every answer: ``x`` finite, within its bounds to :data:`BOUND_TOL` and in
        equilibrium to :data:`RESIDUAL_TOL` (NaN-safe); sets :attr:`residual`."""
        pr, x = self.problem, self.x
        if not math.isfinite(float(x.sum())):  # a NaN or inf anywhere (no temporaries)
            self.residual = math.nan
            return False
        if pr.n_eq:
            np.matmul(pr.A, x, out=self._Ax)
            self._Ax -= pr.b
            np.abs(self._Ax, out=self._Ax)
            self.residual = float(self._Ax.max())
        else:
            self.residual = 0.0
        if not self.residual <= RESIDUAL_TOL:
            return False
        gap = self._gap  # x − lb and ub − x into one buffer: ≥ −BOUND_TOL (−inf − x and inf − x are ±inf)
        np.subtract(x, pr.lb, out=gap)
        if not float(gap.min()) >= -BOUND_TOL:
            return False
        np.subtract(pr.ub, x, out=gap)
        return float(gap.min()) >= -BOUND_TOL

    def forget(self) -> None:
        """Drop the warm start (the next solve starts from ProxSuite's cold start)."""
        self.have_active_set = False
        self._set_up = False

    # -- the pieces ------------------------------------------------------------------------------
    def _proxsuite(self) -> tuple[str, int]:
        pr = self.problem
        solver = self._solver
        self.method = "proxsuite"
        if not self._set_up:
            solver.setup(QPProblem.build(pr.H, pr.g, A=pr.A, b=pr.b, C=pr.C, l=pr.l, u=pr.u, lb=pr.lb, ub=pr.ub))
            self._set_up = True
        else:
            solver.update_trusted(pr.H, pr.g, pr.A, pr.b, pr.C, pr.l, pr.u, pr.lb, pr.ub)
        # ProxSuite's "optimal" is accepted once the active set its multipliers give passes the exact KKT
        # check; if it does not, once more from a cold start. A warm solve that does not end optimal was
        # already retried cold inside solve_into.
        status, iterations = solver.solve_into(self.x, warm_start=True, z_out=self._z_all)
        self.have_active_set = False
        if status == "optimal" and self.use_active_set and not self._verified():
            status, its = solver.solve_into(self.x, warm_start=False, z_out=self._z_all)
            iterations += its
            self.method = "proxsuite_cold"
            if status == "optimal":
                self._verified()
        return status, iterations

    def _verified(self) -> bool:
        """Take the active set of ProxSuite's multipliers; True (and ``self.x`` exact) if it passes, else
        ``self.x`` stays ProxSuite's solution."""
        pr = self.problem
        np.copyto(self._x_proxsuite, self.x)
        if not np.isfinite(self._z_all).all():
            return False
        active_set_from_multipliers(self._z_all[:pr.n_in], self._z_all[pr.n_in:], pr.lb, pr.ub, ACTIVE_SET_TOL,
                                    self.fixed, self.active)
        self.have_active_set = self._active_set_solve() >= 0
        if not self.have_active_set:
            np.copyto(self.x, self._x_proxsuite)
        return self.have_active_set

    def _active_set_solve(self) -> int:
        """The KKT system on the current active set, corrected up to ``max_changes`` times
        (``self.x`` on success); the number of changes, or −1."""
        pr = self.problem
        self._factor_state[0] = 0  # new matrices every solve
        return solve_active_set_iterating(self._h, pr.g, pr.A, pr.b, pr.C, pr.u, pr.lb, pr.ub, self.fixed, self.active,
                                          ACTIVE_SET_TOL, self.max_changes, self.x, self._lam,
                                          self._z_all[:pr.n_in], self._z_all[pr.n_in:], self._rows, self._W, self._S,
                                          self._r, self._factor_state)

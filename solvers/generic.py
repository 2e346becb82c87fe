"""Solve a :class:`QPProblem` with any installed solver, by name.

``"proxqp"`` goes to the fast path (:class:`~shoulder_pin.solvers.proxqp.ProxQPSolver`, one-shot);
every other name goes through qpsolvers (``quadprog``, ``daqp``, ``highs``, ``osqp``, …). The
conversion to qpsolvers' form ``min ½xᵀPx + qᵀx  s.t.  Gx ≤ h, Ax = b, lb ≤ x ≤ ub`` keeps the
finite sides of ``l ≤ Cx ≤ u`` as rows ``C_i x ≤ u_i`` and ``−C_i x ≤ −l_i``; qpsolvers' multipliers
(z ≥ 0 per row, z_box signed) come back in ProxSuite's convention (``z_i = z_upper,i − z_lower,i``).

HiGHS regularizes the Hessian by ``qp_regularization_value = 1e-7`` by default, which shows as a
stationarity residual of about 1e-7; pass ``qp_regularization_value=0`` for a positive definite H.

qpsolvers only says whether a solution was found. When it was not, the constraints alone are checked
with an LP (:func:`~shoulder_pin.solvers.linear.solve_lp_problem`): "infeasible" if they admit no
point, "error" otherwise (e.g. an iteration limit).
"""

from __future__ import annotations

import time
import warnings
from importlib import metadata
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from shoulder_pin.errors import SolverError
from shoulder_pin.solvers.linear import solve_lp_problem
from shoulder_pin.solvers.problem import QPProblem, QPResult, kkt_residuals
from shoulder_pin.solvers.proxqp import ProxQPSolver

__all__ = [
    "available_solvers",
    "solve_qp",
]


def available_solvers() -> tuple[str, ...]:
    """``"proxqp"`` (the fast path) followed by the other solvers qpsolvers finds installed, sorted."""
    return ("proxqp", *sorted(set(qpsolvers.available_solvers) - {"proxqp"}))


def solve_qp(problem: QPProblem, solver: str = "proxqp", **options: Any) -> QPResult:
    """Solve ``problem`` with the named solver.

    Args:
        problem: The QP.
        solver: One of :func:`available_solvers`.
        **options: For "proxqp", fields of :class:`~shoulder_pin.solvers.proxqp.ProxQPOptions`
            (e.g. ``eps_abs``); otherwise passed to the solver through qpsolvers (e.g. DAQP's
            ``primal_tol``, HiGHS's ``primal_feasibility_tolerance``).

    Returns:
        A :class:`QPResult` (status "optimal", "infeasible", "max_iter", "unbounded" or "error").

    Raises:
        SolverError: the solver is unknown or not installed (the message lists the installed ones
            and the pip command), or it refused the problem (e.g. quadprog with a singular H).
    """
    valid = available_solvers()
    if solver not in valid:
        installable = _qpsolvers_extras()
        if solver in installable:
            hint = f"{solver!r} is supported but not installed: `pip install qpsolvers[{solver}]`"
        else:
            hint = (f"{solver!r} is not a qpsolvers solver; installable ones: {', '.join(installable)} "
                    f"(`pip install qpsolvers[<name>]`)")
        raise SolverError(f"unknown or not installed QP solver {solver!r}; installed solvers are: "
                          f"{', '.join(valid)}. {hint}")
    if solver == "proxqp":
        fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in, **options)
        fast.setup(problem)
        return fast.solve(warm_start=False)
    return _solve_with_qpsolvers(problem, solver, options)


def _solve_with_qpsolvers(problem: QPProblem, solver: str, options: dict[str, Any]) -> QPResult:
    C, l, u = problem.C, problem.l, problem.u  # noqa: E741
    upper = np.flatnonzero(np.isfinite(u))
    lower = np.flatnonzero(np.isfinite(l))
    G = np.vstack([C[upper], -C[lower]])
    h = np.concatenate([u[upper], -l[lower]])
    has_box = bool(np.any(np.isfinite(problem.lb)) or np.any(np.isfinite(problem.ub)))
    P, A = np.array(problem.H), np.array(problem.A)  # writable copies: DAQP refuses read-only buffers
    if solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers:
        P, A, G = sp.csc_matrix(P), sp.csc_matrix(A), sp.csc_matrix(G)  # type: ignore[assignment]
    qp = qpsolvers.Problem(
        P,
        np.array(problem.g),
        G if h.size else None,
        h if h.size else None,
        A if problem.n_eq else None,
        np.array(problem.b) if problem.n_eq else None,
        np.array(problem.lb) if has_box else None,
        np.array(problem.ub) if has_box else None,
    )
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # quadprog's "constraints are inconsistent" is the status below
            warnings.filterwarnings("ignore", message="quadprog raised a ValueError")
            solution = qpsolvers.solve_problem(qp, solver=solver, **options)
    except qpsolvers.QPError as exc:
        raise SolverError(f"{solver} refused the problem: {exc}") from exc
    elapsed = time.perf_counter() - t0
    n, n_eq, n_in = problem.n, problem.n_eq, problem.n_in
    iterations = _iterations(solution.extras)
    if not solution.found or solution.x is None:
        feasibility = solve_lp_problem(problem.replace(H=np.zeros((n, n)), g=np.zeros(n)))
        status = "infeasible" if feasibility.status == "infeasible" else "error"
        nan = np.nan
        return QPResult(
            x=np.full(n, nan), y=np.full(n_eq, nan), z=np.full(n_in, nan), z_box=np.full(n, nan),
            status=status, iterations=iterations, solve_time_s=elapsed, primal_residual=np.inf,
            dual_residual=np.inf, objective=nan, solver=solver,
        )
    z = np.zeros(n_in)
    z_rows = _vector_or_zeros(solution.z, h.size) if h.size else np.zeros(0)  # quadprog adds a dummy row
    np.add.at(z, upper, z_rows[: upper.size])
    np.subtract.at(z, lower, z_rows[upper.size :])
    draft = QPResult(
        x=np.asarray(solution.x, dtype=np.float64),
        y=_vector_or_zeros(solution.y, n_eq) if n_eq else np.zeros(0),
        z=z,
        z_box=_vector_or_zeros(solution.z_box, n) if has_box else np.zeros(n),
        status="optimal",
        iterations=iterations,
        solve_time_s=elapsed,
        primal_residual=np.nan,
        dual_residual=np.nan,
        objective=problem.objective(solution.x),
        solver=solver,
    )
    r = kkt_residuals(problem, draft)
    return QPResult(
        x=draft.x, y=draft.y, z=draft.z, z_box=draft.z_box, status="optimal", iterations=iterations,
        solve_time_s=elapsed, primal_residual=r["primal"], dual_residual=r["stationarity"],
        objective=draft.objective, solver=solver,
    )


def _qpsolvers_extras() -> list[str]:
    """Solver names qpsolvers declares as pip extras (read from its installed metadata)."""
    try:
        extras = metadata.metadata("qpsolvers").get_all("Provides-Extra") or []
    except metadata.PackageNotFoundError:  # pragma: no cover - qpsolvers is a dependency
        return []
    groups = {"open-source-solvers", "wheels-only", "all", "dev", "test", "docs"}
    return sorted(e for e in extras if e not in groups)


def _vector_or_zeros(value: Any, size: int) -> np.ndarray:
    if value is None or np.size(value) == 0:
        return np.zeros(size)
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.size != size:
        raise SolverError(f"solver returned {v.size} multipliers where {size} were expected")
    return v


def _iterations(extras: dict[str, Any] | None) -> int:
    if not extras:
        return 0
    for key in ("iterations", "iter"):
        value = extras.get(key)
        if value is not None:
            try:
                return int(np.ravel(value)[0])  # quadprog reports [iterations, constraints dropped]
            except (TypeError, ValueError, IndexError):
                return 0
    return 0

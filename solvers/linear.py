"""Linear programs through SciPy's HiGHS (``scipy.optimize.linprog(method="highs")``).

Three uses in the statics: the p = 1 criterion (:func:`solve_lp`), the min/max criterion
(:func:`solve_minmax`) and the largest load a pose can carry (:func:`largest_feasible_scale`).
Results are :class:`~shoulder_pin.solvers.problem.QPResult` with the QP module's sign convention
(``c + A_eqᵀy + Cᵀz + z_box = 0``; z > 0 at an upper side, < 0 at a lower side), converted from
SciPy's marginals (which are sensitivities ∂f*/∂b, the opposite sign).

Tolerance: HiGHS's primal and dual feasibility tolerances are set to :data:`LP_TOL` = 1e-9 (HiGHS's
default is 1e-7), so LP results carry the same absolute residual bound as the QP fast path.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linprog

from shoulder_pin.errors import SolverError
from shoulder_pin.solvers.problem import FloatArray, QPProblem, QPResult, kkt_residuals

__all__ = [
    "LP_TOL",
    "largest_feasible_scale",
    "solve_lp",
    "solve_lp_problem",
    "solve_minmax",
]

LP_TOL = 1e-9

_STATUS = {0: "optimal", 1: "max_iter", 2: "infeasible", 3: "unbounded"}


def solve_lp(
    c: ArrayLike,
    A_eq: ArrayLike | None = None,
    b_eq: ArrayLike | None = None,
    A_ub: ArrayLike | None = None,
    b_ub: ArrayLike | None = None,
    bounds: tuple[ArrayLike, ArrayLike] | None = None,
    *,
    tol: float = LP_TOL,
) -> QPResult:
    """Minimise ``cᵀx`` s.t. ``A_eq x = b_eq``, ``A_ub x ≤ b_ub``, ``lb ≤ x ≤ ub``.

    Args:
        c: Cost (n,).
        A_eq, b_eq: Equality rows (m_eq, n), (m_eq,); both or neither.
        A_ub, b_ub: Inequality rows (m_ub, n), (m_ub,); both or neither.
        bounds: ``(lb, ub)``, each a scalar or an (n,) array, ±inf for none. Unlike ``linprog``,
            whose default is x ≥ 0, ``None`` means free variables; and it is one pair of arrays, not a
            list of per-variable pairs.
        tol: HiGHS primal and dual feasibility tolerance.

    Returns:
        A :class:`QPResult` with ``z`` the multipliers of the ``A_ub`` rows (≥ 0) and residuals
        recomputed from the data.
    """
    c = np.asarray(c, dtype=np.float64)
    if c.ndim != 1 or c.size == 0:
        raise SolverError(f"c must be a non-empty vector (n,); got shape {c.shape}")
    n = c.size
    if bounds is not None and len(bounds) != 2:
        raise SolverError(f"bounds must be one pair (lb, ub) of scalars or ({n},) arrays; got {len(bounds)} items")
    lb, ub = (-np.inf, np.inf) if bounds is None else bounds
    if (A_ub is None) != (b_ub is None):
        raise SolverError("pass A_ub and b_ub together (or neither)")
    problem = QPProblem.build(
        np.zeros((n, n)), c, A=A_eq, b=b_eq,
        C=A_ub, u=b_ub, lb=lb, ub=ub,
    )
    return solve_lp_problem(problem, tol=tol)


def solve_lp_problem(problem: QPProblem, *, tol: float = LP_TOL) -> QPResult:
    """Solve ``problem`` as an LP (its ``H`` must be zero): the QP form with two-sided rows."""
    if np.any(problem.H != 0.0):
        raise SolverError("solve_lp_problem needs H = 0; use solve_qp for a quadratic cost")
    C, l, u = problem.C, problem.l, problem.u  # noqa: E741
    upper = np.flatnonzero(np.isfinite(u))
    lower = np.flatnonzero(np.isfinite(l))
    A_ub = np.vstack([C[upper], -C[lower]])
    b_ub = np.concatenate([u[upper], -l[lower]])
    t0 = time.perf_counter()
    res = linprog(
        problem.g,
        A_ub=A_ub if A_ub.shape[0] else None,
        b_ub=b_ub if b_ub.shape[0] else None,
        A_eq=problem.A if problem.n_eq else None,
        b_eq=problem.b if problem.n_eq else None,
        bounds=np.column_stack([problem.lb, problem.ub]),
        method="highs",
        options={"primal_feasibility_tolerance": tol, "dual_feasibility_tolerance": tol},
    )
    elapsed = time.perf_counter() - t0
    status = _STATUS.get(int(res.status), "error")
    n = problem.n
    if res.x is None:
        return QPResult(
            x=np.full(n, np.nan), y=np.full(problem.n_eq, np.nan), z=np.full(problem.n_in, np.nan),
            z_box=np.full(n, np.nan),
            status=status, iterations=int(getattr(res, "nit", 0) or 0), solve_time_s=elapsed,
            primal_residual=np.inf, dual_residual=np.inf, objective=np.nan, solver="highs-lp",
        )
    z = np.zeros(problem.n_in)
    marg_ub = -np.asarray(res.ineqlin.marginals) if A_ub.shape[0] else np.zeros(0)
    np.add.at(z, upper, marg_ub[: upper.size])
    np.subtract.at(z, lower, marg_ub[upper.size :])
    y = -np.asarray(res.eqlin.marginals) if problem.n_eq else np.zeros(0)
    z_box = -(np.asarray(res.lower.marginals) + np.asarray(res.upper.marginals))
    draft = QPResult(
        x=res.x, y=y, z=z, z_box=z_box, status=status, iterations=int(res.nit), solve_time_s=elapsed,
        primal_residual=np.nan, dual_residual=np.nan, objective=float(res.fun), solver="highs-lp",
    )
    r = kkt_residuals(problem, draft)
    return QPResult(
        x=draft.x, y=draft.y, z=draft.z, z_box=draft.z_box, status=status, iterations=draft.iterations,
        solve_time_s=elapsed, primal_residual=r["primal"], dual_residual=r["stationarity"],
        objective=draft.objective, solver="highs-lp",
    )


def _matrix(name: str, value: ArrayLike | None, rows: int | None, cols: int) -> FloatArray:
    m = np.asarray(value, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] != cols or (rows is not None and m.shape[0] != rows):
        raise SolverError(f"{name} has shape {m.shape}; expected ({'m' if rows is None else rows}, {cols})")
    return m


def largest_feasible_scale(
    A_eq_x: ArrayLike,
    b_fixed: ArrayLike,
    b_load: ArrayLike,
    lb: ArrayLike,
    ub: ArrayLike,
    C: ArrayLike | None = None,
    l: ArrayLike | None = None,  # noqa: E741
    u: ArrayLike | None = None,
    *,
    tol: float = LP_TOL,
) -> float:
    """The largest s ≥ 0 for which ``A_eq_x x = b_fixed + s·b_load`` has a solution within the bounds.

    The LP in (x, s): maximise s s.t. ``A_eq_x x − s b_load = b_fixed``, ``lb ≤ x ≤ ub``,
    ``l ≤ Cx ≤ u``, ``s ≥ 0``. For the statics: ``b_fixed`` the part that does not scale (gravity of
    the arm), ``b_load`` the part of one unit of external load; s = 1 is the load as given.

    Returns:
        s* (accurate to about ``tol`` relative to the data scale); ``inf`` if every s ≥ 0 is feasible
        (the LP is unbounded); ``0.0`` if no s ≥ 0 is feasible, i.e. even the fixed part alone
        cannot be balanced. A result of exactly 0 therefore means "no positive load"; whether s = 0
        itself is feasible can be told by solving with ``b_load = 0``.

    Raises:
        SolverError: on bad shapes or if HiGHS fails.
    """
    A = np.asarray(A_eq_x, dtype=np.float64)
    if A.ndim != 2:
        raise SolverError(f"A_eq_x must be a matrix (m, n); got shape {A.shape}")
    m, n = A.shape
    b0 = np.asarray(b_fixed, dtype=np.float64).reshape(-1)
    b1 = np.asarray(b_load, dtype=np.float64).reshape(-1)
    if b0.shape != (m,) or b1.shape != (m,):
        raise SolverError(f"b_fixed {b0.shape} and b_load {b1.shape} must both have shape ({m},)")
    lo = np.broadcast_to(np.asarray(lb, dtype=np.float64), (n,))
    hi = np.broadcast_to(np.asarray(ub, dtype=np.float64), (n,))
    if C is not None:
        Cm = _matrix("C", C, None, n)
        C_ext = np.hstack([Cm, np.zeros((Cm.shape[0], 1))])
    elif l is not None or u is not None:
        raise SolverError("l and u need C")
    problem = QPProblem.build(
        np.zeros((n + 1, n + 1)),
        np.concatenate([np.zeros(n), [-1.0]]),
        A=np.hstack([A, -b1[:, None]]),
        b=b0,
        C=None if C is None else C_ext,
        l=None if C is None else (-np.inf if l is None else l),
        u=None if C is None else (np.inf if u is None else u),
        lb=np.concatenate([lo, [0.0]]),
        ub=np.concatenate([hi, [np.inf]]),
    )
    result = solve_lp_problem(problem, tol=tol)
    if result.status == "unbounded":
        return float("inf")
    if result.status == "infeasible":
        return 0.0
    if result.status != "optimal":
        raise SolverError(f"HiGHS could not find the largest feasible scale (status {result.status!r})")
    return max(0.0, float(result.x[-1]))


def solve_minmax(
    w: ArrayLike,
    A_eq: ArrayLike | None = None,
    b_eq: ArrayLike | None = None,
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
    C: ArrayLike | None = None,
    l: ArrayLike | None = None,  # noqa: E741
    u: ArrayLike | None = None,
    *,
    tol: float = LP_TOL,
) -> QPResult:
    """Minimise ``max_i w_i x_i`` subject to the constraints (the min/max criterion), as an LP.

    The LP in (x, t): minimise t s.t. ``w_i x_i ≤ t`` for every i with ``w_i ≠ 0`` (variables with
    ``w_i = 0``, e.g. contact forces, do not enter the maximum), ``A_eq x = b_eq``, ``l ≤ Cx ≤ u``,
    ``lb ≤ x ≤ ub``; t is free. For muscle stress, ``w_i = F0_i / PCSA_i`` with x the activations.

    Returns:
        A :class:`QPResult` for x (n,): ``objective`` is the minimal max t; ``y``, ``z``, ``z_box`` are
        the multipliers of the original constraints (those of the max rows are dropped). The minimiser
        is usually not unique: only the largest term is pinned down.
    """
    w = np.asarray(w, dtype=np.float64)
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)):
        raise SolverError(f"w must be a finite non-empty vector (n,); got shape {w.shape}")
    n = w.size
    rows = np.flatnonzero(w != 0.0)
    if rows.size == 0:
        raise SolverError("every weight is zero: nothing to minimise")
    W = np.zeros((rows.size, n + 1))
    W[np.arange(rows.size), rows] = w[rows]
    W[:, -1] = -1.0
    blocks = [W]
    lows, highs = [np.full(rows.size, -np.inf)], [np.zeros(rows.size)]
    n_in = 0
    if C is not None:
        Cm = _matrix("C", C, None, n)
        n_in = Cm.shape[0]
        blocks.append(np.hstack([Cm, np.zeros((n_in, 1))]))
        lows.append(np.broadcast_to(np.asarray(-np.inf if l is None else l, dtype=np.float64), (n_in,)))
        highs.append(np.broadcast_to(np.asarray(np.inf if u is None else u, dtype=np.float64), (n_in,)))
    elif l is not None or u is not None:
        raise SolverError("l and u need C")
    if (A_eq is None) != (b_eq is None):
        raise SolverError("pass A_eq and b_eq together (or neither)")
    A_ext = None if A_eq is None else np.hstack([_matrix("A_eq", A_eq, None, n), np.zeros((np.shape(A_eq)[0], 1))])
    problem = QPProblem.build(
        np.zeros((n + 1, n + 1)),
        np.concatenate([np.zeros(n), [1.0]]),
        A=A_ext,
        b=b_eq,
        C=np.vstack(blocks),
        l=np.concatenate(lows),
        u=np.concatenate(highs),
        lb=np.concatenate([np.broadcast_to(np.asarray(-np.inf if lb is None else lb, dtype=np.float64), (n,)), [-np.inf]]),
        ub=np.concatenate([np.broadcast_to(np.asarray(np.inf if ub is None else ub, dtype=np.float64), (n,)), [np.inf]]),
    )
    r = solve_lp_problem(problem, tol=tol)
    return QPResult(
        x=r.x[:n], y=r.y, z=r.z[rows.size : rows.size + n_in], z_box=r.z_box[:n], status=r.status,
        iterations=r.iterations, solve_time_s=r.solve_time_s, primal_residual=r.primal_residual,
        dual_residual=r.dual_residual, objective=r.objective, solver=r.solver,
    )

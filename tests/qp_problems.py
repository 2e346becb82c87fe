"""Hand-checked QPs with their analytic solutions, and the error bound the tests derive from a tolerance.

Each :class:`KnownQP` carries the solution worked out by hand in its comment (x*, the multipliers in
ProxSuite's convention ``Hx + g + Aᵀy + Cᵀz + z_box = 0``, the objective); ``test_solvers`` checks
that the stored answers satisfy the KKT conditions exactly, so a slip in the arithmetic shows up.

All problems are non-degenerate: the active constraints are linearly independent and every active
multiplier is clearly non-zero (strict complementarity). That is what makes :func:`x_tolerance` a
valid a-priori bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoulder_pin.solvers import QPProblem

INF = np.inf


@dataclass(frozen=True)
class KnownQP:
    """A QP and its analytic primal-dual solution."""

    name: str
    problem: QPProblem
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    z_box: np.ndarray
    objective: float


def _known(name, problem, x, y=(), z=(), z_box=None, objective=0.0) -> KnownQP:
    as_f = lambda v: np.asarray(v, dtype=float)  # noqa: E731
    z_box = np.zeros(problem.n) if z_box is None else z_box
    return KnownQP(name, problem, as_f(x), as_f(y), as_f(z), as_f(z_box), float(objective))


# Unconstrained: x* = −H⁻¹g. H⁻¹ = (1/7)[[2, −1], [−1, 4]], g = (1, −1) ⇒ x* = (−3/7, 5/7);
# f* = ½ gᵀx* = ½(−3/7 − 5/7) = −4/7.
UNCONSTRAINED = _known(
    "unconstrained",
    QPProblem.build([[4.0, 1.0], [1.0, 2.0]], [1.0, -1.0]),
    x=[-3 / 7, 5 / 7],
    objective=-4 / 7,
)

# Equality only: H = diag(1, 2, 4), g = (−1, 0, 1), rows x1 + x2 + x3 = 1 and x1 − x2 = 0.
# x = H⁻¹(−g − Aᵀy) gives x1 = 1 − y1 − y2, x2 = (y2 − y1)/2, x3 = (−1 − y1)/4; the two rows give
# 2 − y1 − 3y2 = 0 and 3 − 9y1 − 8y2 = 0 ⇒ y = (−7/19, 15/19), x* = (11/19, 11/19, −3/19),
# f* = ½(121 + 242 + 36)/361 − 14/19 = −7/38.
EQUALITY = _known(
    "equality",
    QPProblem.build(np.diag([1.0, 2.0, 4.0]), [-1.0, 0.0, 1.0], A=[[1.0, 1.0, 1.0], [1.0, -1.0, 0.0]], b=[1.0, 0.0]),
    x=[11 / 19, 11 / 19, -3 / 19],
    y=[-7 / 19, 15 / 19],
    objective=-7 / 38,
)

# Active bounds (separable): H = diag(1, 1, 2), g = (−3, 1, −1), 0 ≤ x ≤ 1. Unconstrained minimiser
# (3, −1, 0.5) clips to x* = (1, 0, 0.5); z_box = −(Hx* + g) = (2, −1, 0): upper active (> 0), lower
# active (< 0), inactive. f* = ½(1 + 0 + 0.5) − 3 − 0.5 = −2.75.
ACTIVE_BOUNDS = _known(
    "active_bounds",
    QPProblem.build(np.diag([1.0, 1.0, 2.0]), [-3.0, 1.0, -1.0], lb=0.0, ub=1.0),
    x=[1.0, 0.0, 0.5],
    z_box=[2.0, -1.0, 0.0],
    objective=-2.75,
)

# Inequalities: H = I, g = (−2, −2), x1 + x2 ≤ 2 and 0.5 ≤ x1 − x2 ≤ 3, 0 ≤ x1 ≤ 10, x2 ≥ 0.
# Both rows active: x1 + x2 = 2, x1 − x2 = 0.5 ⇒ x* = (1.25, 0.75); stationarity x − 2 + z1(1, 1) +
# z2(1, −1) = 0 ⇒ z1 + z2 = 0.75, z1 − z2 = 1.25 ⇒ z = (1, −0.25) (upper side, lower side).
# f* = ½(1.5625 + 0.5625) − 4 = −2.9375.
INEQUALITIES = _known(
    "inequalities",
    QPProblem.build(
        np.eye(2), [-2.0, -2.0], C=[[1.0, 1.0], [1.0, -1.0]], l=[-INF, 0.5], u=[2.0, 3.0], lb=0.0, ub=[10.0, INF]
    ),
    x=[1.25, 0.75],
    z=[1.0, -0.25],
    objective=-2.9375,
)

# Shoulder-like: two activations a ∈ [0, 1] and a contact force c ≥ 0 balance one moment,
# a1 + 2 a2 + c = 4, cost ½(a1² + a2² + 0.5 c²). Without bounds a2 = 8/7 > 1, so a2 = 1 (upper
# active); then a1 + y = 0, 0.5c + y = 0, a1 + c = 2 ⇒ y = −2/3, x* = (2/3, 1, 4/3);
# z_box2 = −(1 + 2y) = 1/3. f* = ½(4/9 + 1 + 8/9) = 7/6.
SHOULDER_LIKE = _known(
    "shoulder_like",
    QPProblem.build(np.diag([1.0, 1.0, 0.5]), np.zeros(3), A=[[1.0, 2.0, 1.0]], b=[4.0], lb=0.0, ub=[1.0, 1.0, INF]),
    x=[2 / 3, 1.0, 4 / 3],
    y=[-2 / 3],
    z_box=[0.0, 1 / 3, 0.0],
    objective=7 / 6,
)

KNOWN_QPS = (UNCONSTRAINED, EQUALITY, ACTIVE_BOUNDS, INEQUALITIES, SHOULDER_LIKE)

# Infeasible: x ∈ [0, 1]² cannot reach x1 + x2 = 3 (equality against bounds) nor x1 + x2 ≥ 3
# (inequality against bounds).
INFEASIBLE_QPS = {
    "equality_vs_bounds": QPProblem.build(np.eye(2), [1.0, 1.0], A=[[1.0, 1.0]], b=[3.0], lb=0.0, ub=1.0),
    "inequality_vs_bounds": QPProblem.build(np.eye(2), [1.0, 1.0], C=[[1.0, 1.0]], l=[3.0], lb=0.0, ub=1.0),
}


def complementarity_bound(known: KnownQP, eps: float) -> float:
    """A-priori bound on each complementarity product when the solver stops at tolerance ``eps``.

    With stationarity residual r_d, equality residual r_p (both ≤ eps) and duality gap ≤ eps, the
    identity ``gap = r_dᵀx + yᵀ(b − Ax) + Σ complementarity products`` and the bound violations
    (≤ eps) give each product ≤ eps·(1 + ‖x‖₁ + ‖y‖₁ + ‖z‖₁ + ‖z_box‖₁). The solver's iterates are
    taken within a factor 2 of the solution's norms.
    """
    norms = sum(float(np.abs(v).sum()) for v in (known.x, known.y, known.z, known.z_box))
    return eps * (1.0 + 2.0 * norms)


def x_tolerance(known: KnownQP, eps: float) -> float:
    """A-priori bound on ‖(x, y, z_active) − (x*, y*, z*_active)‖∞ at solver tolerance ``eps``.

    First-order perturbation of the KKT system of the active set: the error is at most
    ‖K⁻¹‖∞ times the largest perturbation, which is eps for stationarity and the equalities, and for
    an active inequality its slack, ≤ (complementarity bound) / (½ min |active multiplier|) + eps.
    K = [[H, Gᵀ], [G, 0]] with G the equality rows and the active rows of C and of the identity.
    """
    p = known.problem
    active_C = np.flatnonzero(known.z != 0.0)
    active_box = np.flatnonzero(known.z_box != 0.0)
    G = np.vstack([p.A, p.C[active_C], np.eye(p.n)[active_box]])
    m = G.shape[0]
    K = np.block([[p.H, G.T], [G, np.zeros((m, m))]])
    k_inv = float(np.abs(np.linalg.inv(K)).sum(axis=1).max())
    active = np.concatenate([known.z[active_C], known.z_box[active_box]])
    slack = complementarity_bound(known, eps) / (0.5 * float(np.abs(active).min())) + eps if active.size else 0.0
    return k_inv * max(eps, slack)


def objective_tolerance(known: KnownQP, x_tol: float) -> float:
    """|f(x) − f*| for ‖x − x*‖∞ ≤ x_tol: ``f(x* + d) − f* = (Hx* + g)ᵀd + ½dᵀHd``."""
    p = known.problem
    grad = p.H @ known.x + p.g
    return float(np.abs(grad).sum() * x_tol + 0.5 * np.abs(p.H).sum() * x_tol**2)


def shoulder_shaped_problem(seed: int = 0, n_eq: int = 9, n_in: int = 12) -> tuple[QPProblem, np.ndarray, np.ndarray]:
    """A random QP shaped like the shoulder's: 33 activations in [0, 1], 2 contact forces ≥ 0,
    ``n_eq`` moment rows, ``n_in`` two-sided rows, diagonal positive H.

    Returns ``(problem, x0, directions)``: ``b = A x0`` for an interior ``x0``, and two directions
    (2, 35) so that ``x0 + r(cos φ d1 + sin φ d2)`` stays interior for r ≤ 1: a load sweep
    ``b(φ) = A x(φ)`` is feasible for every φ.
    """
    rng = np.random.default_rng(seed)
    n = 35
    H = np.diag(rng.uniform(0.5, 2.0, n))
    g = rng.normal(scale=0.2, size=n)
    A = rng.normal(size=(n_eq, n))
    x0 = np.concatenate([rng.uniform(0.3, 0.6, 33), rng.uniform(1.0, 2.0, 2)])
    d = rng.uniform(-0.2, 0.2, size=(2, n))
    C = rng.normal(size=(n_in, n))
    Cx0 = C @ x0
    spread = np.abs(C) @ np.full(n, 0.3)  # |C (x − x0)| ≤ spread on the sweep
    l = Cx0 - spread - rng.uniform(0.0, 0.5, n_in)  # noqa: E741
    u = Cx0 + spread + rng.uniform(0.0, 0.5, n_in)
    lb = np.zeros(n)
    ub = np.concatenate([np.ones(33), np.full(2, INF)])
    return QPProblem(H, g, A, A @ x0, C, l, u, lb, ub), x0, d

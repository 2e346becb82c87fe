"""QP back-ends of shoulder_pin: the ProxSuite fast path, any qpsolvers solver by name, LPs.

Build the problem in one place (:class:`QPProblem`, ProxSuite's form), solve it in another::

    from shoulder_pin.solvers import QPProblem, ProxQPSolver, solve_qp

    problem = QPProblem.build(H, g, A=A, b=b, lb=lb, ub=ub)
    result = solve_qp(problem, solver="quadprog")      # any installed solver, one shot

    fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    fast.setup(problem)
    for b_k in loads:                                  # a load sweep changes only b
        fast.update(b=b_k)
        result = fast.solve()                          # warm start from the previous solution
        if not result.ok:
            fast.problem.save("failed_pose.npz")       # replay later with QPProblem.load

Multipliers follow ProxSuite's convention ``Hx + g + Aᵀy + Cᵀz + z_box = 0`` (see
:mod:`shoulder_pin.solvers.problem`).
"""

from shoulder_pin.solvers.generic import available_solvers, solve_qp
from shoulder_pin.solvers.linear import LP_TOL, largest_feasible_scale, solve_lp, solve_lp_problem, solve_minmax
from shoulder_pin.solvers.parametric import ContinuationResult, RhsContinuation
from shoulder_pin.solvers.problem import STATUSES, QPProblem, QPResult, kkt_residuals
from shoulder_pin.solvers.proxqp import DENSE_BACKENDS, HESSIAN_TYPES, ProxQPOptions, ProxQPSolver

__all__ = [
    "ContinuationResult",
    "DENSE_BACKENDS",
    "HESSIAN_TYPES",
    "LP_TOL",
    "ProxQPOptions",
    "ProxQPSolver",
    "QPProblem",
    "QPResult",
    "RhsContinuation",
    "STATUSES",
    "available_solvers",
    "kkt_residuals",
    "largest_feasible_scale",
    "solve_lp",
    "solve_lp_problem",
    "solve_minmax",
    "solve_qp",
]

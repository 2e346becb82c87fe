"""QP back-ends: known answers, optimality residuals, warm starts, infeasibility, bad input, LPs.

Tolerances all follow from the solver tolerance set here, :data:`EPS_ABS`:

* residuals (primal, stationarity): ``RESIDUAL_TOL = EPS_ABS`` plus float64 rounding of recomputing
  them (ProxSuite stops at ≤ eps_abs with eps_rel = 0; quadprog and DAQP are direct active-set
  methods whose residuals are rounding errors, DAQP's feasibility tolerance is set to EPS_ABS);
* complementarity: :func:`qp_problems.complementarity_bound` (the duality gap is ≤ EPS_ABS);
* x, multipliers, objective of the known problems: :func:`qp_problems.x_tolerance` and
  :func:`qp_problems.objective_tolerance`, first-order bounds from the KKT matrix of the active set;
* warm vs cold on the shoulder-shaped sweep: :data:`WARM_COLD_TOL`.
"""

from __future__ import annotations

import numpy as np
import pytest
from qp_problems import (
    INEQUALITIES,
    INFEASIBLE_QPS,
    KNOWN_QPS,
    SHOULDER_LIKE,
    complementarity_bound,
    objective_tolerance,
    shoulder_shaped_problem,
    x_tolerance,
)

import shoulder_pin.solvers as solvers
from shoulder_pin.errors import SolverError
from shoulder_pin.solvers import (
    LP_TOL,
    ProxQPOptions,
    ProxQPSolver,
    QPProblem,
    QPResult,
    available_solvers,
    kkt_residuals,
    largest_feasible_scale,
    solve_lp,
    solve_minmax,
    solve_qp,
)

#: The solver tolerance every test tolerance derives from (ProxSuite eps_abs = duality-gap eps).
EPS_ABS = 1e-9
#: Float64 rounding when the residuals are recomputed from data of magnitude ≤ ~10.
ROUNDING = 64 * np.finfo(float).eps * 10
RESIDUAL_TOL = EPS_ABS + ROUNDING
#: Warm vs cold on the shoulder-shaped sweep. On its non-degenerate steps the first-order bound is
#: ‖K⁻¹‖·EPS_ABS/z_min ≈ 1e-9 (1.6e-9 measured against quadprog); at a step where the active set
#: changes the error can grow like sqrt(gap), hence the factor 100 of headroom.
WARM_COLD_TOL = 100 * EPS_ABS

QP_SOLVERS = ("proxqp", "quadprog", "daqp")
SOLVER_OPTIONS = {
    "proxqp": {"eps_abs": EPS_ABS},
    "quadprog": {},
    "daqp": {"primal_tol": EPS_ABS, "dual_tol": EPS_ABS},
}


def _solve(known_problem: QPProblem, solver: str) -> QPResult:
    return solve_qp(known_problem, solver, **SOLVER_OPTIONS[solver])


def _assert_close(actual, expected, tol, what):
    actual, expected = np.asarray(actual), np.asarray(expected)
    err = float(np.max(np.abs(actual - expected))) if actual.size else 0.0
    assert err <= tol, f"{what}: max error {err:.3e} > {tol:.3e}\n actual   {actual}\n expected {expected}"


def _assert_kkt(problem: QPProblem, result: QPResult, comp_tol: float) -> None:
    r = kkt_residuals(problem, result)
    for key in ("primal", "stationarity", "dual_sign"):
        assert r[key] <= RESIDUAL_TOL, f"{key} residual {r[key]:.3e} > {RESIDUAL_TOL:.3e}: {r}"
    assert r["complementarity"] <= comp_tol, f"complementarity {r['complementarity']:.3e} > {comp_tol:.3e}"


# --- public API ---------------------------------------------------------------------------------


def test_every_name_in_all_exists_and_all_is_sorted():
    assert list(solvers.__all__) == sorted(solvers.__all__)
    for name in solvers.__all__:
        assert hasattr(solvers, name), name


def test_default_tolerance_is_the_one_the_tests_assume():
    assert ProxQPOptions().eps_abs == EPS_ABS
    assert ProxQPOptions().eps_rel == 0.0
    assert ProxQPOptions().check_duality_gap


def test_available_solvers_starts_with_proxqp_and_lists_the_test_solvers():
    names = available_solvers()
    assert names[0] == "proxqp"
    assert set(QP_SOLVERS) <= set(names)
    assert len(set(names)) == len(names)


# --- known answers ------------------------------------------------------------------------------


@pytest.mark.parametrize("known", KNOWN_QPS, ids=lambda k: k.name)
def test_stored_answers_satisfy_kkt_exactly(known):
    result = QPResult(known.x, known.y, known.z, known.z_box, "optimal", 0, 0.0, 0.0, 0.0, known.objective, "hand")
    r = kkt_residuals(known.problem, result)
    assert max(r.values()) <= ROUNDING, r
    assert abs(known.problem.objective(known.x) - known.objective) <= ROUNDING


@pytest.mark.parametrize("solver", QP_SOLVERS)
@pytest.mark.parametrize("known", KNOWN_QPS, ids=lambda k: k.name)
def test_known_answer(known, solver):
    result = _solve(known.problem, solver)
    assert result.status == "optimal", result
    assert result.solver == solver
    tol = x_tolerance(known, EPS_ABS)
    _assert_close(result.x, known.x, tol, f"{solver} x")
    _assert_close(result.y, known.y, tol, f"{solver} y")
    _assert_close(result.z, known.z, tol, f"{solver} z")
    _assert_close(result.z_box, known.z_box, tol, f"{solver} z_box")
    assert abs(result.objective - known.objective) <= objective_tolerance(known, tol) + ROUNDING


@pytest.mark.parametrize("solver", QP_SOLVERS)
@pytest.mark.parametrize("known", KNOWN_QPS, ids=lambda k: k.name)
def test_kkt_residuals_within_tolerance(known, solver):
    result = _solve(known.problem, solver)
    _assert_kkt(known.problem, result, complementarity_bound(known, EPS_ABS) + ROUNDING)


@pytest.mark.parametrize("known", KNOWN_QPS, ids=lambda k: k.name)
def test_proxqp_reported_residuals_are_the_kkt_residuals(known):
    result = _solve(known.problem, "proxqp")
    r = kkt_residuals(known.problem, result)
    assert result.primal_residual <= RESIDUAL_TOL and result.dual_residual <= RESIDUAL_TOL
    assert abs(result.primal_residual - r["primal"]) <= ROUNDING
    assert abs(result.dual_residual - r["stationarity"]) <= ROUNDING


def test_highs_through_qpsolvers_with_its_tolerances_set():
    if "highs" not in available_solvers():
        pytest.skip("highspy not installed")
    tol = 1e-9
    result = solve_qp(
        SHOULDER_LIKE.problem,
        "highs",
        primal_feasibility_tolerance=tol,
        dual_feasibility_tolerance=tol,
        qp_regularization_value=0.0,  # HiGHS adds 1e-7·I to H by default
    )
    assert result.status == "optimal"
    r = kkt_residuals(SHOULDER_LIKE.problem, result)
    assert r["primal"] <= tol + ROUNDING and r["stationarity"] <= tol + ROUNDING, r
    _assert_close(result.x, SHOULDER_LIKE.x, x_tolerance(SHOULDER_LIKE, tol), "highs x")


# --- infeasibility and iteration limits ---------------------------------------------------------


@pytest.mark.parametrize("solver", QP_SOLVERS)
@pytest.mark.parametrize("name", sorted(INFEASIBLE_QPS))
def test_infeasible_problem_is_reported(name, solver):
    result = _solve(INFEASIBLE_QPS[name], solver)
    assert result.status == "infeasible"
    assert not result.ok


def test_proxqp_warm_solver_recovers_after_an_infeasible_load():
    problem = SHOULDER_LIKE.problem
    fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    fast.setup(problem)
    assert fast.solve().ok
    fast.update(b=[10.0])  # a1 + 2 a2 + c = 10 is feasible (c is unbounded) ...
    assert fast.solve().ok
    fast.update(b=[-1.0])  # ... but -1 is not: every term is ≥ 0
    assert fast.solve().status == "infeasible"
    fast.update(b=[4.0])
    result = fast.solve()
    assert result.ok
    _assert_close(result.x, SHOULDER_LIKE.x, x_tolerance(SHOULDER_LIKE, EPS_ABS), "x after recovery")


def test_max_iter_is_reported():
    problem, _, _ = shoulder_shaped_problem(seed=3)
    result = solve_qp(problem, "proxqp", max_iter=1)
    assert result.status == "max_iter"
    assert result.iterations == 1


# --- the fast path: updates and warm starts -----------------------------------------------------


def _sweep_b(problem, x0, d, steps, step_deg):
    for k in range(steps):
        phi = np.deg2rad(step_deg * k)
        yield problem.A @ (x0 + np.cos(phi) * d[0] + np.sin(phi) * d[1])


def test_warm_resolve_after_updating_b_matches_cold_solve():
    problem, x0, d = shoulder_shaped_problem(seed=0)
    warm = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    warm.setup(problem)
    warm.solve()
    warm_iters, cold_iters = [], []
    for b in _sweep_b(problem, x0, d, steps=30, step_deg=3.0):
        warm.update(b=b)
        rw = warm.solve()
        cold = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
        cold.setup(problem.replace(b=b))
        rc = cold.solve(warm_start=False)
        ref = solve_qp(problem.replace(b=b), "quadprog")
        assert rw.status == rc.status == ref.status == "optimal"
        _assert_close(rw.x, rc.x, WARM_COLD_TOL, "warm vs cold x")
        _assert_close(rw.x, ref.x, WARM_COLD_TOL, "warm vs quadprog x")
        assert kkt_residuals(problem.replace(b=b), rw)["equality"] <= RESIDUAL_TOL
        warm_iters.append(rw.iterations)
        cold_iters.append(rc.iterations)
    assert np.mean(warm_iters) < np.mean(cold_iters), (warm_iters, cold_iters)


def test_resolving_an_unchanged_problem_takes_no_iterations():
    problem, _, _ = shoulder_shaped_problem(seed=1)
    fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    fast.setup(problem)
    first = fast.solve()
    again = fast.solve()
    assert again.iterations == 0
    _assert_close(again.x, first.x, 0.0, "re-solve x")


@pytest.mark.parametrize("name", ["g", "b", "l", "u", "lb", "ub", "H", "A", "C"])
def test_update_of_any_array_matches_a_cold_solve(name):
    """Every array can be updated in place; in particular ``u`` (stale multipliers, see proxqp.py)."""
    problem, x0, _ = shoulder_shaped_problem(seed=2)
    rng = np.random.default_rng(7)
    if name in ("H",):
        new = np.diag(np.diag(problem.H) * rng.uniform(0.5, 2.0, problem.n))
    elif name in ("A", "C"):
        new = getattr(problem, name) + rng.normal(scale=0.1, size=getattr(problem, name).shape)
    elif name == "b":
        new = problem.A @ (x0 + rng.uniform(-0.1, 0.1, problem.n))
    elif name == "g":
        new = problem.g + rng.normal(scale=0.5, size=problem.n)
    elif name in ("l", "u"):
        new = getattr(problem, name) + (0.3 if name == "l" else -0.3)  # tighten
    elif name == "lb":
        new = np.concatenate([np.full(33, 0.05), [0.5, 0.5]])
    else:  # ub
        new = np.concatenate([np.full(33, 0.55), [3.0, 3.0]])
    changed = problem.replace(**{name: new})
    if name in ("A",):  # keep the equality consistent with an interior point
        changed = changed.replace(b=changed.A @ x0)
    fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    fast.setup(problem)
    assert fast.solve().ok
    fast.update(**{name: new}, **({"b": changed.b} if name == "A" else {}))
    rw = fast.solve()
    rc = solve_qp(changed, "quadprog")
    assert rw.status == rc.status == "optimal"
    _assert_close(rw.x, rc.x, WARM_COLD_TOL, f"x after update of {name}")
    assert np.array_equal(getattr(fast.problem, name), getattr(changed, name))  # the snapshot follows


def test_cold_solve_on_a_used_solver_matches_a_fresh_solver():
    problem, x0, d = shoulder_shaped_problem(seed=4)
    fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    fast.setup(problem)
    fast.solve()
    b = next(_sweep_b(problem, x0 + 0.05, d, 1, 0.0))
    fast.update(b=b)
    used = fast.solve(warm_start=False)
    fresh = solve_qp(problem.replace(b=b), "proxqp")
    assert used.iterations == fresh.iterations
    _assert_close(used.x, fresh.x, WARM_COLD_TOL, "cold x")
    assert fast.solve().iterations == 0  # and the warm mode is back


def test_explicit_warm_start_from_a_result():
    problem, _, _ = shoulder_shaped_problem(seed=5)
    reference = solve_qp(problem, "proxqp")
    fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    fast.setup(problem)
    started = fast.solve(warm_start=reference)
    assert started.ok
    assert started.iterations < reference.iterations
    _assert_close(started.x, reference.x, WARM_COLD_TOL, "x from an explicit warm start")
    with pytest.raises(SolverError, match="warm start shapes"):
        fast.solve(warm_start=solve_qp(SHOULDER_LIKE.problem, "proxqp"))


def test_results_are_copies_not_views_of_the_solver_memory():
    problem, x0, d = shoulder_shaped_problem(seed=6)
    fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    fast.setup(problem)
    first = fast.solve()
    kept = first.x.copy()
    fast.update(b=problem.A @ (x0 + d[0]))
    fast.solve()
    assert np.array_equal(first.x, kept)
    with pytest.raises(ValueError):
        first.x[0] = 1.0
    with pytest.raises(AttributeError):
        first.status = "error"  # type: ignore[misc]


def test_solver_refuses_bad_updates_and_keeps_the_problem():
    problem = SHOULDER_LIKE.problem
    fast = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
    assert not fast.ready
    with pytest.raises(SolverError, match="setup"):
        fast.solve()
    fast.setup(problem)
    assert fast.ready
    for kwargs, pattern in [
        ({"b": [1.0, 2.0]}, "b has shape"),
        ({"b": [np.nan]}, "b contains NaN"),
        ({"g": [0.0, np.inf, 0.0]}, "g contains NaN or infinite"),
        ({"b": [np.inf]}, "b contains NaN or infinite"),
        ({"lb": [2.0, 0.0, 0.0]}, "empty interval lb <= ub"),
        ({"H": [[1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}, "not symmetric"),
        ({"ub": [np.nan, 1.0, 1.0]}, "ub contains NaN"),
    ]:
        with pytest.raises(SolverError, match=pattern):
            fast.update(**kwargs)
    assert np.array_equal(fast.problem.b, problem.b) and np.array_equal(fast.problem.lb, problem.lb)
    with pytest.raises(SolverError, match=r"built for \(3, 1, 0\)"):
        fast.setup(INEQUALITIES.problem)


def test_unknown_options_are_refused_with_the_valid_names():
    with pytest.raises(SolverError, match="valid options are: eps_abs"):
        ProxQPSolver(3, 1, 0, eps_abss=1e-9)
    with pytest.raises(SolverError, match="primal_dual_ldlt"):
        ProxQPSolver(3, 1, 0, dense_backend="cholesky")
    with pytest.raises(SolverError, match="eps_abs must be > 0"):
        ProxQPOptions(eps_abs=0.0)


@pytest.mark.parametrize("backend", ["primal_dual_ldlt", "primal_ldlt"])
@pytest.mark.parametrize("hessian_type", ["dense", "diagonal"])
def test_backends_and_hessian_types_give_the_known_answer(backend, hessian_type):
    known = SHOULDER_LIKE  # H is diagonal
    fast = ProxQPSolver(3, 1, 0, dense_backend=backend, hessian_type=hessian_type)
    fast.setup(known.problem)
    assert fast.dense_backend == backend
    result = fast.solve()
    assert result.ok
    _assert_close(result.x, known.x, x_tolerance(known, EPS_ABS), f"{backend}/{hessian_type} x")


# --- bad problems and names ---------------------------------------------------------------------

_H2 = np.eye(2)
_BAD_PROBLEMS = [
    (dict(H=np.eye(3), g=[0.0, 0.0]), "H has shape"),
    (dict(H=[[1.0, 2.0], [0.0, 1.0]], g=[0.0, 0.0]), "H is not symmetric"),
    (dict(H=[[1.0, np.nan], [np.nan, 1.0]], g=[0.0, 0.0]), "H contains NaN"),
    (dict(H=_H2, g=[0.0, np.inf]), "g contains infinite"),
    (dict(H=_H2, g=[[0.0, 0.0]]), "g must be a non-empty vector"),
    (dict(H=_H2, g=[0.0, 0.0], A=[[1.0, 1.0, 1.0]], b=[1.0]), "A has shape"),
    (dict(H=_H2, g=[0.0, 0.0], A=[[1.0, 1.0]], b=[1.0, 2.0]), "b has shape"),
    (dict(H=_H2, g=[0.0, 0.0], A=[[1.0, 1.0]], b=[np.nan]), "b contains"),
    (dict(H=_H2, g=[0.0, 0.0], C=[[1.0, 0.0]], l=[2.0], u=[1.0]), "empty interval at row 0: l"),
    (dict(H=_H2, g=[0.0, 0.0], C=[[1.0, 0.0]], l=[np.inf]), "empty interval"),
    (dict(H=_H2, g=[0.0, 0.0], lb=[0.0, np.nan]), "lb contains NaN"),
    (dict(H=_H2, g=[0.0, 0.0], lb=[0.0, 2.0], ub=1.0), "empty interval at row 1: lb"),
    (dict(H=_H2, g=[0.0, 0.0], A=[[1.0, 1.0]]), "pass A and b together"),
    (dict(H=_H2, g=[0.0, 0.0], C=[[1.0, 1.0]]), "C needs at least one of l and u"),
]


@pytest.mark.parametrize("parts, pattern", _BAD_PROBLEMS, ids=[p for _, p in _BAD_PROBLEMS])
def test_bad_problems_raise_solver_error(parts, pattern):
    with pytest.raises(SolverError, match=pattern):
        QPProblem.build(**parts)


def test_unknown_solver_lists_the_valid_names_and_the_pip_command():
    with pytest.raises(SolverError) as info:
        solve_qp(SHOULDER_LIKE.problem, "quadprogg")
    message = str(info.value)
    for name in available_solvers():
        assert name in message
    assert "pip install" in message
    with pytest.raises(SolverError, match="not installed"):
        solve_qp(SHOULDER_LIKE.problem, "gurobi" if "gurobi" not in available_solvers() else "quadprogg")


def test_quadprog_refusing_a_singular_hessian_is_a_solver_error():
    singular = QPProblem.build(np.diag([1.0, 0.0]), [0.0, 1.0], lb=0.0, ub=1.0)
    with pytest.raises(SolverError, match="quadprog"):
        solve_qp(singular, "quadprog")


# --- save / load --------------------------------------------------------------------------------


def test_save_load_round_trip(tmp_path):
    for known in KNOWN_QPS:
        path = known.problem.save(tmp_path / known.name)  # suffix added
        assert path.suffix == ".npz" and path.exists()
        loaded = QPProblem.load(path)
        for name in ("H", "g", "A", "b", "C", "l", "u", "lb", "ub"):
            assert np.array_equal(getattr(loaded, name), getattr(known.problem, name)), (known.name, name)
    replayed = solve_qp(QPProblem.load(tmp_path / "inequalities.npz"), "proxqp")
    _assert_close(replayed.x, INEQUALITIES.x, x_tolerance(INEQUALITIES, EPS_ABS), "replayed x")


def test_load_refuses_other_files(tmp_path):
    np.savez(tmp_path / "other.npz", H=np.eye(2))
    with pytest.raises(SolverError, match="not a saved QPProblem"):
        QPProblem.load(tmp_path / "other.npz")
    with pytest.raises(SolverError, match="cannot read"):
        QPProblem.load(tmp_path / "missing.npz")


# --- linear programs ----------------------------------------------------------------------------

LP_RESIDUAL_TOL = LP_TOL + ROUNDING


def test_solve_lp_known_answer_and_multipliers():
    # max x1 + x2 s.t. x1 + 2x2 ≤ 4, 3x1 + x2 ≤ 6, x ≥ 0: vertex (1.6, 1.2), value 2.8;
    # stationarity −1 + z1 + 3 z2 = 0, −1 + 2 z1 + z2 = 0 ⇒ z = (0.4, 0.2).
    result = solve_lp([-1.0, -1.0], A_ub=[[1.0, 2.0], [3.0, 1.0]], b_ub=[4.0, 6.0], bounds=(0.0, np.inf))
    assert result.status == "optimal"
    _assert_close(result.x, [1.6, 1.2], LP_RESIDUAL_TOL, "LP x")
    _assert_close(result.z, [0.4, 0.2], LP_RESIDUAL_TOL, "LP z")
    assert abs(result.objective + 2.8) <= LP_RESIDUAL_TOL
    assert result.primal_residual <= LP_RESIDUAL_TOL and result.dual_residual <= LP_RESIDUAL_TOL


def test_solve_lp_sign_convention_on_equalities_and_bounds():
    # min x1 + 2 x2 s.t. x1 + x2 = 1, 0 ≤ x ≤ 1: x = (1, 0); 1 + y + zb1 = 0, 2 + y + zb2 = 0 with
    # x1 = 1 at its upper bound and x2 = 0 at its lower bound: any y in [-2, -1] works; HiGHS picks
    # one, the signs must agree: zb1 ≥ 0 (upper), zb2 ≤ 0 (lower).
    result = solve_lp([1.0, 2.0], A_eq=[[1.0, 1.0]], b_eq=[1.0], bounds=(0.0, 1.0))
    assert result.status == "optimal"
    _assert_close(result.x, [1.0, 0.0], LP_RESIDUAL_TOL, "LP x")
    assert result.z_box[0] >= -LP_RESIDUAL_TOL and result.z_box[1] <= LP_RESIDUAL_TOL
    assert result.dual_residual <= LP_RESIDUAL_TOL


def test_solve_lp_reports_infeasible_and_unbounded():
    assert solve_lp([1.0], A_eq=[[1.0]], b_eq=[2.0], bounds=(0.0, 1.0)).status == "infeasible"
    assert solve_lp([-1.0], bounds=(0.0, np.inf)).status == "unbounded"


@pytest.mark.parametrize(
    "case, expected",
    [
        # x ∈ [0, 1]², x1 + x2 = 0.5 + s ⇒ s* = 1.5
        (dict(A_eq_x=[[1.0, 1.0]], b_fixed=[0.5], b_load=[1.0], lb=0.0, ub=1.0), 1.5),
        # plus x1 − x2 ≥ 0.5 ⇒ x2 ≤ 0.5, x1 + x2 ≤ 1.5 ⇒ s* = 1.0
        (dict(A_eq_x=[[1.0, 1.0]], b_fixed=[0.5], b_load=[1.0], lb=0.0, ub=1.0, C=[[1.0, -1.0]], l=[0.5]), 1.0),
        # x1 = 0.2 + 0.5 s, x2 = 0.1 + 0.3 s, x ≤ 1 ⇒ s ≤ 1.6 and s ≤ 3 ⇒ s* = 1.6
        (dict(A_eq_x=np.eye(2), b_fixed=[0.2, 0.1], b_load=[0.5, 0.3], lb=0.0, ub=1.0), 1.6),
        # the fixed part is already at the limit: x1 + x2 = 2 + s ⇒ s* = 0
        (dict(A_eq_x=[[1.0, 1.0]], b_fixed=[2.0], b_load=[1.0], lb=0.0, ub=1.0), 0.0),
        # even s = 0 is infeasible ⇒ 0 by convention
        (dict(A_eq_x=[[1.0, 1.0]], b_fixed=[3.0], b_load=[1.0], lb=0.0, ub=1.0), 0.0),
        # an unbounded contact force carries any load ⇒ inf
        (dict(A_eq_x=[[1.0, 1.0]], b_fixed=[0.5], b_load=[1.0], lb=0.0, ub=[1.0, np.inf]), np.inf),
    ],
)
def test_largest_feasible_scale_known_answers(case, expected):
    s = largest_feasible_scale(**case)
    if np.isinf(expected):
        assert s == np.inf
    else:
        assert abs(s - expected) <= LP_RESIDUAL_TOL * (1.0 + expected), s


def test_minmax_known_answers():
    # min max(x1, 2 x2) s.t. x1 + x2 = 3, x ≥ 0 ⇒ x1 = 2 x2 ⇒ x = (2, 1), t = 2
    r = solve_minmax([1.0, 2.0], A_eq=[[1.0, 1.0]], b_eq=[3.0], lb=0.0)
    assert r.status == "optimal"
    _assert_close(r.x, [2.0, 1.0], LP_RESIDUAL_TOL, "minmax x")
    assert abs(r.objective - 2.0) <= LP_RESIDUAL_TOL
    # a zero weight keeps x3 out of the max; x3 ≤ 0.6 takes its share ⇒ x = (1.6, 0.8, 0.6), t = 1.6
    r = solve_minmax([1.0, 2.0, 0.0], A_eq=[[1.0, 1.0, 1.0]], b_eq=[3.0], lb=0.0, ub=[np.inf, np.inf, 0.6])
    _assert_close(r.x, [1.6, 0.8, 0.6], LP_RESIDUAL_TOL, "minmax x with a free share")
    assert abs(r.objective - 1.6) <= LP_RESIDUAL_TOL
    with pytest.raises(SolverError, match="every weight is zero"):
        solve_minmax([0.0, 0.0], A_eq=[[1.0, 1.0]], b_eq=[1.0])


def test_setup_again_replaces_the_whole_problem():
    fast = ProxQPSolver(3, 1, 0)
    fast.setup(SHOULDER_LIKE.problem.replace(b=[2.0]))
    assert fast.solve().ok
    fast.setup(SHOULDER_LIKE.problem)
    result = fast.solve()
    _assert_close(result.x, SHOULDER_LIKE.x, x_tolerance(SHOULDER_LIKE, EPS_ABS), "x after a second setup")
    with pytest.raises(SolverError, match="warm_start must be"):
        fast.solve(warm_start="previous")  # type: ignore[arg-type]


def test_result_and_residual_inputs_are_checked():
    with pytest.raises(SolverError, match="unknown status 'solved'; valid statuses are: optimal"):
        QPResult(np.zeros(1), np.zeros(0), np.zeros(0), np.zeros(1), "solved", 0, 0.0, 0.0, 0.0, 0.0, "x")
    wrong = solve_qp(INEQUALITIES.problem, "proxqp")
    with pytest.raises(SolverError, match="do not fit"):
        kkt_residuals(SHOULDER_LIKE.problem, wrong)
    with pytest.raises(SolverError, match="unknown QP array"):
        SHOULDER_LIKE.problem.replace(B=[1.0])


def test_infeasibility_proxsuite_misses_is_classified_by_the_lp_check():
    """ProxSuite 0.8 does not detect a conflict among inequality rows and bounds (see proxqp.py)."""
    problem, _, _ = shoulder_shaped_problem(seed=0)
    l = problem.l.copy()  # noqa: E741
    u = problem.u.copy()
    l[0], u[0] = 1e3, np.inf  # C_0 x ≥ 1000 is out of reach with x in its bounds
    bad = problem.replace(l=l, u=u)
    assert solve_qp(bad, "proxqp", max_iter=20, feasibility_check_on_max_iter=False).status == "max_iter"
    assert solve_qp(bad, "proxqp", max_iter=20).status == "infeasible"
    assert solve_qp(bad, "quadprog").status == "infeasible"


def test_update_before_first_solve_does_not_crash_and_is_applied():
    """ProxSuite 0.8 segfaults on solve() after update() before the first solve; the wrapper re-inits."""
    import numpy as np

    from shoulder_pin.solvers import ProxQPSolver, QPProblem, solve_qp

    H = np.diag([2.0, 4.0, 6.0])
    problem = QPProblem.build(H, np.zeros(3), A=np.ones((1, 3)), b=[1.0], C=np.array([[1.0, -1.0, 0.0]]),
                              l=[-np.inf], u=[0.5], lb=0.0, ub=1.0)
    fast = ProxQPSolver(3, 1, 1)
    fast.setup(problem)
    fast.update(b=[2.0], u=[0.25])
    warm = fast.solve()
    cold = solve_qp(problem.replace(b=[2.0], u=[0.25]), "quadprog")
    assert warm.status == "optimal"
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-7)


def test_rhs_continuation_equals_independent_solves():
    """The active-set walk returns the QP optimum for each b (checked against quadprog)."""
    import numpy as np

    from shoulder_pin.solvers import QPProblem, RhsContinuation, solve_qp

    rng = np.random.default_rng(3)
    n, k, m_in = 12, 3, 4
    H = np.diag(rng.uniform(0.5, 2.0, n))
    A = rng.normal(size=(k, n))
    C = rng.normal(size=(m_in, n))
    x0 = rng.uniform(0.2, 0.8, n)
    problem = QPProblem.build(H, rng.normal(size=n), A=A, b=A @ x0, C=C, u=C @ x0 + 0.3, lb=0.0, ub=1.0)
    walk = RhsContinuation(problem)
    for t in np.linspace(0, 2 * np.pi, 60):
        b = A @ (x0 + 0.25 * np.sin(t + np.arange(n)))
        got = walk.solve(b)
        ref = solve_qp(problem.replace(b=b), "quadprog")
        assert got.status == ref.status == "optimal"
        np.testing.assert_allclose(got.x, ref.x, atol=1e-7)
    assert walk.n_fallbacks < walk.n_solves  # the walk reused active sets

"""Fuzz of the statics over postures and loads (issue 18): no raw exception, no non-finite number in an
optimal result, and "infeasible" exactly when an independent feasibility LP (scipy's HiGHS on the numpy
reference problem) finds no point.

The default run draws a few hundred cases with a fixed seed (hypothesis ``derandomize``); ``-m slow``
runs a larger draw. Tolerances: an optimal solution's equilibrium residual ≤ 1e-6 N·m (the driver's
RESIDUAL_TOL); the LP is asked for feasibility to 1e-9 and cases whose feasibility margin is within
1e-6 of the boundary (the largest feasible load scale within 1e-6 of 1) are not judged: there the two
solvers' own tolerances decide.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import shoulder_pin as sp
from shoulder_pin.errors import ShoulderPinError
from shoulder_pin.statics import StaticsOptions, build_problem_reference

RESIDUAL_TOL = 1e-6
BOUNDARY = 1e-6


def _lp_feasible(problem) -> bool:
    qp = problem.qp
    bounds = list(zip(np.where(np.isinf(qp.lb), None, qp.lb), np.where(np.isinf(qp.ub), None, qp.ub)))
    res = linprog(np.zeros(qp.n), A_ub=qp.C if qp.n_in else None, b_ub=qp.u if qp.n_in else None,
                  A_eq=qp.A, b_eq=qp.b, bounds=bounds, method="highs",
                  options={"primal_feasibility_tolerance": 1e-9})
    return res.status == 0


_case = st.tuples(
    st.floats(0.0, 150.0),  # elevation [deg]
    st.floats(-30.0, 120.0),  # plane [deg]
    st.floats(-60.0, 60.0),  # axial [deg]
    st.floats(0.0, 8.0),  # hand load [kg]
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),  # elbow force direction
    st.sampled_from([0.0, 10.0, 100.0, 1000.0]),  # elbow force magnitude [N]
    st.sampled_from(["kian2019", "none", "rmr"]),
)


def _check(model, data, case):
    elevation, plane, axial, kg, direction, newtons, cone = case
    try:
        posture = model.rhythm_posture(elevation, plane, axial)
    except ShoulderPinError:
        return "bad_posture"  # e.g. a rhythm closure that does not converge: refused with our error
    d = np.asarray(direction)
    force = newtons * d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.zeros(3)
    loads = [sp.HandLoad(kg), sp.PointForce("centelbow", force)]
    sol = sp.solve(model, posture, loads, gh_stability=cone, data=data)
    assert sol.status in ("optimal", "infeasible"), (case, sol.status, sol.message)
    if sol.status == "optimal":
        for value in (sol.activations, sol.forces, sol.contact_forces, sol.reactions["gh"]["thorax"]):
            assert np.isfinite(value).all(), case
        assert np.isfinite(sol.gh_force_bw) and sol.residual <= RESIDUAL_TOL, case
    reference = build_problem_reference(model, posture, loads, StaticsOptions(gh_stability=cone))
    feasible = _lp_feasible(reference)
    near_boundary = sol.max_load_scale is not None and abs(sol.max_load_scale - 1.0) < BOUNDARY
    if not near_boundary:
        assert feasible == (sol.status == "optimal"), (case, sol.status, sol.message, feasible)
    if sol.status == "infeasible":
        assert sol.infeasible_axes, case  # it names what cannot be met
        if sol.max_load_scale is not None:
            assert 0.0 <= sol.max_load_scale <= 1.0 + BOUNDARY, (case, sol.max_load_scale)
    return sol.status


_DATA: dict = {}


def _run(model, case):
    data = _DATA.setdefault("data", model.create_data())
    return _check(model, data, case)


@settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(_case)
def test_fuzz_postures_and_loads(model, case):
    _run(model, case)


@pytest.mark.slow
@settings(max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(_case)
def test_fuzz_postures_and_loads_long(model, case):
    _run(model, case)


def test_fuzz_draw_covers_both_outcomes(model):
    """The default draw must contain optimal and infeasible cases, or the fuzz would test one branch."""
    rng = np.random.default_rng(0)
    outcomes = set()
    data = model.create_data()
    for newtons in (0.0, 5000.0):
        case = (90.0, 30.0, 0.0, 1.0, tuple(rng.normal(size=3)), newtons, "kian2019")
        outcomes.add(_check(model, data, case))
    assert outcomes == {"optimal", "infeasible"}

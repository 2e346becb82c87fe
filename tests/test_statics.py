"""Static optimization: equilibrium, KKT, solver agreement, hand-derived QPs, validation rows V1–V4 and V8,
loads, criteria, infeasibility, and a property test against an LP feasibility check.

Tolerances and where they come from (``EPS = statics.PROXQP_DEFAULTS["eps_abs"] = 1e-9``; ProxSuite runs
with eps_rel = 0, so its stopping test is absolute, in the units of the rows):

* equilibrium residual: the library's own contract, ``StaticSolution.residual ≤ 1e-6`` N·m
  (:data:`RESIDUAL_TOL`); the QP itself is solved to ``EPS``.
* KKT of the ProxSuite result (:func:`_check_kkt`): primal (equalities, cone rows, bounds) and
  stationarity ``≤ EPS + rounding`` with ``rounding = 64 ε_mach (‖A‖∞‖x‖∞ + ‖b‖∞ + 1)``, the float64
  error of recomputing ``Ax − b`` from the data; each complementarity product
  ``≤ EPS (1 + ‖x‖₁ + ‖y‖₁ + ‖z‖₁ + ‖z_box‖₁)`` from the identity
  ``gap = r_dᵀx + yᵀ(b − Ax) + Σ complementarity`` with the duality gap, r_d and the primal
  violations each ≤ EPS (a factor 2 of headroom on the norms, as in ``qp_problems.complementarity_bound``).
* ProxSuite against quadprog and DAQP: objectives equal within a relative 1e-6. Activations: for two
  approximate KKT points x₁, x₂ of the same convex QP with diagonal H, convexity gives
  ``(x₂ − x₁)ᵀH(x₂ − x₁) ≤ κ₁ + κ₂``, where for each result
  ``κ = ‖r_d‖∞(‖x₁‖₁ + ‖x₂‖₁) + ‖y‖₁(e₁ + e₂) + (‖z‖₁ + ‖z_box‖₁)·v_other + S`` (r_d stationarity,
  e equality residuals, v primal violation of the other point, S the signed sum of its complementarity
  products); hence per activation ``|Δa_i| ≤ sqrt((κ₁ + κ₂)/H_ii)`` (:func:`_solution_distance_bound`).
  For a muscle with capacity, H_ii ≈ 2(F_act/PCSA)² ≈ 1, so the bound is ~1e-4 while the measured
  difference is ~1e-9; for a muscle with no capacity H_ii is the 2e-8 regularisation and the bound is
  loose, as it should be (its activation does not matter to the equilibrium).
* V3 cone: the polygon is inscribed in the ellipse, so the force's angle must not exceed the ellipse's
  larger half-angle atan(0.61) = 31.38°; the only tolerance is numerical (:data:`CONE_ANGLE_TOL_DEG`).
"""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from shoulder_pin import statics
from shoulder_pin.errors import ShoulderPinError, UnknownNameError
from shoulder_pin.muscles.hill import hill_parameters
from shoulder_pin.paths.arms import moment_arms
from shoulder_pin.posture.pose import forward_kinematics
from shoulder_pin.solvers import QPProblem, kkt_residuals, solve_lp, solve_qp
from shoulder_pin.statics import StaticsOptions, build_problem, solve, solve_problem
from shoulder_pin.statics.glenoid import GH_CONES, glenoid_axes
from shoulder_pin.statics.loads import HandLoad, LoadError, PointForce, Wrench

EPS = statics.PROXQP_DEFAULTS["eps_abs"]
RESIDUAL_TOL = 1e-6  # N·m, StaticSolution's contract
BOUND_TOL = 1e-9
PLANE = 30.0  # scapular plane
ELEVATIONS = tuple(range(0, 121, 15))
LOADS_KG = (0.0, 1.0)
CONES = ("kian2019", "none")
KIAN_MAX_HALF_ANGLE_DEG = math.degrees(math.atan(max(GH_CONES["kian2019"])))  # 31.38°
CONE_ANGLE_TOL_DEG = 1e-3
DLT_MIDDLE = "DeltoideusScapula_M"


# -- helpers ------------------------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _posture(model, elevation: float, plane: float = PLANE, axial: float = 0.0):
    return model.rhythm_posture(elevation, plane=plane, axial=axial)


@functools.lru_cache(maxsize=None)
def _case(model, elevation: float, load_kg: float, cone: str):
    """(problem, solution, raw ProxSuite result) at a scapular-plane rhythm posture."""
    problem = build_problem(model, _posture(model, elevation), [HandLoad(load_kg)], StaticsOptions(gh_stability=cone))
    solution = solve_problem(model, problem)
    raw = solve_qp(problem.qp, "proxqp", **statics.PROXQP_DEFAULTS)  # what solve_problem ran, with multipliers
    return problem, solution, raw


@functools.lru_cache(maxsize=None)
def _default_solve(model, elevation: float, load_kg: float):
    """The public path with default options (passive off, kian2019 cone)."""
    return solve(model, _posture(model, elevation), [HandLoad(load_kg)])


def _rounding(qp: QPProblem, x: np.ndarray) -> float:
    scale = 1.0
    if qp.n_eq:
        scale += float(np.abs(qp.A).sum(axis=1).max() * np.abs(x).max() + np.abs(qp.b).max())
    if qp.n_in:
        scale += float(np.abs(qp.C).sum(axis=1).max() * np.abs(x).max() + np.abs(qp.u[np.isfinite(qp.u)]).max(initial=0))
    return 64 * np.finfo(float).eps * scale


def _check_kkt(qp: QPProblem, res, what: str) -> dict[str, float]:
    r = kkt_residuals(qp, res)
    tol = EPS + _rounding(qp, res.x)
    norms = sum(float(np.abs(v).sum()) for v in (res.x, res.y, res.z, res.z_box))
    comp_tol = EPS * (1.0 + 2.0 * norms)
    assert r["primal"] <= tol, f"{what}: primal residual {r['primal']:.3e} > {tol:.3e} ({r})"
    assert r["stationarity"] <= tol, f"{what}: stationarity {r['stationarity']:.3e} > {tol:.3e} ({r})"
    assert r["complementarity"] <= comp_tol, f"{what}: complementarity {r['complementarity']:.3e} > {comp_tol:.3e}"
    assert r["dual_sign"] <= tol, f"{what}: multiplier on an infinite side {r['dual_sign']:.3e}"
    return r


def _signed_complementarity(qp: QPProblem, res) -> float:
    """Σ z⁺(u − Cx) + z⁻(Cx − l) + the same for the bounds, over finite sides (signed)."""
    total = 0.0
    for z, val, lo, hi in ((res.z, qp.C @ res.x, qp.l, qp.u), (res.z_box, res.x, qp.lb, qp.ub)):
        up, down = np.maximum(z, 0.0), np.maximum(-z, 0.0)
        total += float(np.sum(np.where(np.isfinite(hi), up * (np.where(np.isfinite(hi), hi, 0.0) - val), 0.0)))
        total += float(np.sum(np.where(np.isfinite(lo), down * (val - np.where(np.isfinite(lo), lo, 0.0)), 0.0)))
    return total


def _solution_distance_bound(qp: QPProblem, r1, r2) -> float:
    """κ₁ + κ₂ ≥ (x₂ − x₁)ᵀH(x₂ − x₁) for two approximate KKT points (module docstring)."""
    k1, k2 = kkt_residuals(qp, r1), kkt_residuals(qp, r2)
    x_sum = float(np.abs(r1.x).sum() + np.abs(r2.x).sum())
    kappa = 0.0
    for r, k, other in ((r1, k1, k2), (r2, k2, k1)):
        kappa += (k["stationarity"] * x_sum + float(np.abs(r.y).sum()) * (k["equality"] + other["equality"])
                  + float(np.abs(r.z).sum() + np.abs(r.z_box).sum()) * max(other["inequality"], other["bounds"])
                  + max(_signed_complementarity(qp, r), 0.0))
    return kappa


def _finite_everywhere(sol) -> list[str]:
    """Names of the StaticSolution fields that hold a NaN or an infinity."""
    bad = []
    for name in sol.__dataclass_fields__:
        value = getattr(sol, name)
        if name == "reactions":
            for joint, frames in value.items():
                for frame, vec in frames.items():
                    if not np.all(np.isfinite(vec)):
                        bad.append(f"reactions[{joint}][{frame}]")
        elif isinstance(value, (float, int, np.ndarray)) and not isinstance(value, bool):
            if not np.all(np.isfinite(np.asarray(value, dtype=float))):
                bad.append(name)
    return bad


def _lp_feasible(qp: QPProblem) -> bool:
    """The same equality, inequality and bound constraints with zero cost, through HiGHS."""
    res = solve_lp(np.zeros(qp.n), qp.A, qp.b, qp.C if qp.n_in else None, qp.u if qp.n_in else None, (qp.lb, qp.ub))
    assert np.all(np.isneginf(qp.l)), "statics' cone rows are one-sided (l = -inf)"
    return res.status == "optimal"


def _point_jacobian_force(model, data, frame: str, point: np.ndarray, force: np.ndarray) -> np.ndarray:
    """J_pᵀ f of a thorax-frame force at a thorax-frame point fixed to ``frame`` (Pinocchio Jacobian)."""
    J = pin.getFrameJacobian(model.pin_spherical, data, model.frame_ids[frame], pin.LOCAL_WORLD_ALIGNED)
    o = data.oMf[model.frame_ids[frame]].translation
    return J[:3].T @ force + J[3:].T @ np.cross(point - o, force)


def _kept_residual(model, full: np.ndarray) -> np.ndarray:
    """Residuals of the kept rows from a full 11-row residual: SC ⟂ the clavicle axis, AC, GH."""
    axis = model.joints["ac"].centre_in_parent - model.joints["sc"].centre_in_child
    axis = axis / np.linalg.norm(axis)
    sc = full[0:3] - axis * (axis @ full[0:3])
    return np.concatenate([sc, full[3:9]])


# -- 1. every optimal solution of the scapular-plane sweep --------------------------------------------

SWEEP = [(e, kg, cone) for cone in CONES for kg in LOADS_KG for e in ELEVATIONS]


@pytest.mark.parametrize("elevation,load_kg,cone", SWEEP)
def test_sweep_equilibrium_bounds_kkt_and_solver_agreement(model, elevation, load_kg, cone):
    problem, sol, raw = _case(model, elevation, load_kg, cone)
    tag = f"elev {elevation}°, {load_kg} kg, cone {cone}"
    assert sol.status == "optimal", f"{tag}: status {sol.status} ({sol.message})"
    assert sol.residual <= RESIDUAL_TOL, f"{tag}: residual {sol.residual:.3e} N·m"
    assert raw.status == "optimal"
    np.testing.assert_allclose(raw.x[problem.slices["a"]], sol.activations, atol=BOUND_TOL, rtol=0)

    # bounds on the raw QP solution
    a, c = raw.x[problem.slices["a"]], raw.x[problem.slices["c"]]
    assert a.min() >= -BOUND_TOL and a.max() <= 1 + BOUND_TOL, f"{tag}: activations in [{a.min():.3e}, {a.max():.12f}]"
    assert c.min() >= -BOUND_TOL, f"{tag}: contact forces {c} kN"
    assert np.all(sol.contact_forces >= 0)

    # equilibrium recomputed from the full generalized-force rows and the reported fields
    x = np.zeros(problem.qp.n)
    x[problem.slices["a"]] = sol.activations
    x[problem.slices["c"]] = sol.contact_forces / 1000.0  # contact unknowns are kN inside the QP
    full = problem.A_full @ x - problem.b_full
    kept = _kept_residual(model, full)
    assert np.max(np.abs(kept)) <= RESIDUAL_TOL, f"{tag}: recomputed residual {np.max(np.abs(kept)):.3e} N·m"
    axis = problem.sc_axis
    assert sol.sc_axial_moment == pytest.approx(-axis @ full[0:3], abs=1e-6)
    # muscle forces are F_act a + F_pas, and the gravity part of b_full is Pinocchio's generalized gravity
    np.testing.assert_allclose(sol.forces, problem.f_act * sol.activations + problem.f_pas, rtol=0, atol=1e-9)

    # KKT of the ProxSuite result
    _check_kkt(problem.qp, raw, tag)

    # an independent solver: same objective, same activations within the derived bound
    H = np.diag(problem.qp.H)
    assert np.count_nonzero(problem.qp.H - np.diag(H)) == 0, "stress² QP must have a diagonal H"
    for other in ("quadprog", "daqp"):
        ref = solve_qp(problem.qp, other)
        assert ref.status == "optimal", f"{tag}: {other} status {ref.status}"
        assert raw.objective == pytest.approx(ref.objective, rel=1e-6, abs=1e-12), \
            f"{tag}: objective proxqp {raw.objective!r} vs {other} {ref.objective!r}"
        kappa = _solution_distance_bound(problem.qp, raw, ref)
        d = ref.x - raw.x
        quad = float(d @ (H * d))
        assert quad <= kappa, f"{tag}: (Δx)ᵀHΔx = {quad:.3e} > κ₁+κ₂ = {kappa:.3e} ({other})"
        ia = problem.slices["a"]
        bound = np.sqrt(kappa / H[ia])
        worst = int(np.argmax(np.abs(d[ia]) / bound))
        assert np.all(np.abs(d[ia]) <= bound), (
            f"{tag}: activation of {model.muscle_names[worst]} differs by {abs(d[ia][worst]):.3e} from {other}, "
            f"bound {bound[worst]:.3e}")


def test_sweep_solution_agreement_is_tight(model):
    """Not only within the bound: on this sweep ProxSuite and quadprog agree to 1e-6 in activation."""
    worst = 0.0
    for e, kg, cone in SWEEP:
        problem, _sol, raw = _case(model, e, kg, cone)
        ref = solve_qp(problem.qp, "quadprog")
        worst = max(worst, float(np.max(np.abs(ref.x[problem.slices["a"]] - raw.x[problem.slices["a"]]))))
    assert worst <= 1e-6, f"largest activation difference proxqp vs quadprog over the sweep: {worst:.3e}"


def test_equilibrium_independent_of_the_assembly(model):
    """Rebuild the 11 generalized-force rows from moment arms, Pinocchio gravity and point Jacobians.

    Muscles: R F (R = −∂L/∂v from :func:`moment_arms`); contact: J_pᵀ n c for TS and AI with n the outward
    normal of the thorax ellipsoid at the landmark (the scaled ellipsoid through it is concentric, so the
    normal is the gradient direction R diag(1/r²) Rᵀ (p − centre)); hand mass: J_pᵀ (m g) at the hand's
    centre of mass; gravity: Pinocchio's generalized gravity. Balance ``R F + Σ J_cᵀ n c + τ_load = g(q)``.
    """
    mass = 2.0
    post = _posture(model, 75.0)
    sol = solve(model, post, [HandLoad(mass)])
    assert sol.ok
    data = forward_kinematics(model, post)
    pin.computeJointJacobians(model.pin_spherical, data, post.q)
    pin.updateFramePlacements(model.pin_spherical, data)
    gravity = pin.computeGeneralizedGravity(model.pin_spherical, data, post.q).copy()
    R = moment_arms(model, post, include_forearm=True)
    tau = R @ sol.forces
    e = model.thoracic_ellipsoid
    for k, name in enumerate(e.landmarks):
        p = data.oMf[model.frame_ids[name]].translation
        n = e.rotation @ ((e.rotation.T @ (p - e.centre)) / e.radii**2)
        tau += _point_jacobian_force(model, data, name, p, n / np.linalg.norm(n) * sol.contact_forces[k])
    hand = data.oMf[model.frame_ids["hand"]]
    com = hand.act(np.asarray(model.body_coms["hand"]))
    tau += _point_jacobian_force(model, data, "hand", com, mass * np.asarray(model.gravity))
    kept = _kept_residual(model, tau - gravity)
    assert np.max(np.abs(kept)) <= RESIDUAL_TOL, f"independent residual {np.abs(kept).max():.3e} N·m: {kept}"


def test_objective_weights_are_stress_squared(model):
    """H_ii = 2 w (F_act/(PCSA·1e6))² (+ the tiny regularisation): Σ (F/PCSA)² in MPa²."""
    problem, _sol, _raw = _case(model, 90, 1.0, "kian2019")
    p = hill_parameters(model)
    expected = 2 * (problem.f_act / (p.pcsa * 1e6)) ** 2
    got = np.diag(problem.qp.H)[problem.slices["a"]]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-7)
    assert np.all(got > expected)  # the regularisation is positive
    # the objective is Σ σ² [MPa²] of the solution (passive off: g = 0) up to the regularisation
    stress = _sol.forces / (p.pcsa * 1e6)
    assert _sol.objective == pytest.approx(np.sum(stress**2), rel=1e-6)


# -- 2. hand-derived QPs ----------------------------------------------------------------------------------

_SIGMA = 1e6  # statics' stress unit: MPa


def _string_qp(points, directions, f_max, pcsa, tau):
    """The statics formulation for one ball joint at the origin: x = activations, F = a F_max,
    rows Σ a_i F_max_i (p_i × u_i) = τ, bounds 0 ≤ a ≤ 1, objective Σ (F_i/PCSA_i)² [MPa²]
    (H_ii = 2 (F_max_i/(PCSA_i·1e6))², exactly as :func:`statics.build_problem` weights stress2)."""
    M = np.column_stack([np.cross(p, u) for p, u in zip(points, directions)])
    f_max, pcsa = np.asarray(f_max, float), np.asarray(pcsa, float)
    H = np.diag(2 * (f_max / (pcsa * _SIGMA)) ** 2)
    return QPProblem.build(H, np.zeros(len(f_max)), A=M * f_max, b=tau, lb=0.0, ub=1.0), M


def test_three_strings_unique_balance():
    """Three strings whose moments are (0.03, 0, 0), (0, 0.04, 0), (0, 0, 0.02) N·m per N.

    String 1 at p₁ = (0, 0, 0.03) pulling along u₁ = (0, −1, 0): p₁ × u₁ = (0.03, 0, 0); string 2 at
    p₂ = (0.04, 0, 0) along (0, 0, −1): (0, 0.04, 0); string 3 at p₃ = (0, 0.02, 0) along (−1, 0, 0):
    (0, 0, 0.02). The moment balance M F = τ is a diagonal 3×3 system, so the forces do not depend on the
    criterion: F = (τ_x/0.03, τ_y/0.04, τ_z/0.02). With τ = (3, 8, 1) N·m: F = (100, 200, 50) N, and with
    F_max = (500, 400, 300) N the activations are (0.2, 0.5, 1/6), inside the bounds.
    The joint reaction (force of the proximal segment on the distal one) is R = −Σ F_i u_i = (50, 100, 200) N.
    """
    points = [np.array([0, 0, 0.03]), np.array([0.04, 0, 0]), np.array([0, 0.02, 0])]
    dirs = [np.array([0, -1.0, 0]), np.array([0, 0, -1.0]), np.array([-1.0, 0, 0])]
    f_max = [500.0, 400.0, 300.0]
    pcsa = [f / 0.7e6 for f in f_max]
    qp, M = _string_qp(points, dirs, f_max, pcsa, [3.0, 8.0, 1.0])
    np.testing.assert_allclose(M, np.diag([0.03, 0.04, 0.02]), atol=1e-15)
    for solver in ("proxqp", "quadprog"):
        res = solve_qp(qp, solver)
        assert res.status == "optimal"
        F = res.x * np.array(f_max)
        np.testing.assert_allclose(F, [100.0, 200.0, 50.0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(res.x, [0.2, 0.5, 1 / 6], rtol=0, atol=1e-9)
        reaction = -sum(Fi * u for Fi, u in zip(F, dirs))
        np.testing.assert_allclose(reaction, [50.0, 100.0, 200.0], atol=1e-6)


def test_four_strings_stress_squared_closed_form():
    """Four strings: strings 2 and 3 alone balance y and z (F₂ = τ_y/0.04, F₃ = τ_z/0.02); strings 1
    (arm d₁ = 0.03 m) and 4 (p₄ = (0, 0, −0.05), u₄ = (0, 1, 0): p₄ × u₄ = (0.05, 0, 0), d₄ = 0.05 m)
    share τ_x. Minimise (F₁/A₁)² + (F₄/A₄)² s.t. d₁F₁ + d₄F₄ = τ_x: the Lagrangian
    L = F₁²/A₁² + F₄²/A₄² − λ(d₁F₁ + d₄F₄ − τ_x) gives 2F_i/A_i² = λ d_i, so F_i = λ d_i A_i²/2, and the
    constraint gives λ/2 = τ_x/(d₁²A₁² + d₄²A₄²):

        F_i = τ_x d_i A_i² / (d₁²A₁² + d₄²A₄²),  stress σ_i = F_i/A_i = τ_x d_i A_i / (d₁²A₁² + d₄²A₄²).

    With A₁ = 4 cm², A₄ = 6 cm², τ_x = 6 N·m: denominator 0.03²·(4e-4)² + 0.05²·(6e-4)² = 1.44e-10 + 9e-10
    = 1.044e-9 m⁶, F₁ = 6·0.03·16e-8/1.044e-9 = 27.586 N, F₄ = 6·0.05·36e-8/1.044e-9 = 103.448 N
    (check: 0.03·27.586 + 0.05·103.448 = 6). PCSA is deliberately not F_max/σ here: the criterion must
    use PCSA, not F_max.

    Second case, a bound active: F_max,4 = 80 N < 103.4 N, so string 4 saturates (a₄ = 1, the multiplier
    of its upper bound > 0) and string 1 takes the rest, F₁ = (τ_x − d₄·80)/d₁ = (6 − 4)/0.03 = 66.67 N.
    It is the optimum: along the constraint (F₁ = (τ_x − d₄F₄)/d₁) the derivative of the objective,
    2F₄/A₄² − (d₄/d₁)·2F₁/A₁² = 4.44e8 − 1.39e9 < 0, so it still falls towards larger F₄: the bound holds it.
    """
    points = [np.array([0, 0, 0.03]), np.array([0.04, 0, 0]), np.array([0, 0.02, 0]), np.array([0, 0, -0.05])]
    dirs = [np.array([0, -1.0, 0]), np.array([0, 0, -1.0]), np.array([-1.0, 0, 0]), np.array([0, 1.0, 0])]
    A = np.array([4e-4, 3e-4, 2e-4, 6e-4])
    tau = np.array([6.0, 8.0, 1.0])
    d1, d4 = 0.03, 0.05
    den = d1**2 * A[0] ** 2 + d4**2 * A[3] ** 2
    F_expected = np.array([tau[0] * d1 * A[0] ** 2 / den, tau[1] / 0.04, tau[2] / 0.02, tau[0] * d4 * A[3] ** 2 / den])
    np.testing.assert_allclose(F_expected[[0, 3]], [27.5862068965517, 103.448275862069], rtol=1e-12)
    f_max = np.array([300.0, 400.0, 300.0, 300.0])
    qp, _M = _string_qp(points, dirs, f_max, A, tau)
    for solver in ("proxqp", "quadprog", "daqp"):
        res = solve_qp(qp, solver)
        assert res.status == "optimal", solver
        np.testing.assert_allclose(res.x * f_max, F_expected, rtol=1e-7, atol=1e-6, err_msg=solver)
        assert res.objective == pytest.approx(np.sum((F_expected / (A * _SIGMA)) ** 2), rel=1e-7)

    f_max_sat = np.array([1500.0, 400.0, 300.0, 80.0])
    qp, _M = _string_qp(points, dirs, f_max_sat, A, tau)
    F1 = (tau[0] - d4 * 80.0) / d1
    assert F1 == pytest.approx(200.0 / 3)
    reduced_grad = 2 * 80.0 / A[3] ** 2 - (d4 / d1) * 2 * F1 / A[0] ** 2
    assert reduced_grad < 0  # the objective still falls towards larger F₄: the upper bound is active
    for solver in ("proxqp", "quadprog"):
        res = solve_qp(qp, solver)
        assert res.status == "optimal", solver
        np.testing.assert_allclose(res.x * f_max_sat, [F1, 200.0, 50.0, 80.0], rtol=1e-7, atol=1e-6, err_msg=solver)
        assert res.z_box[3] > 0, f"{solver}: upper bound of string 4 should be active, z_box = {res.z_box}"


# -- 3. validation rows (VALIDATION.md) -----------------------------------------------------------------

def test_default_options_are_the_validated_ones():
    o = StaticsOptions()
    assert (o.passive, o.gh_stability, o.criterion, o.sc_axial) == ("off", "kian2019", "stress2", "free")


def test_v1_gh_force_at_90_deg_no_load(model):
    sol = _default_solve(model, 90.0, 0.0)
    assert sol.ok
    f = float(np.linalg.norm(sol.reactions["gh"]["thorax"]))
    assert 0.4 <= sol.gh_force_bw <= 1.2, f"V1: GH force {sol.gh_force_bw:.3f} BW ({f:.1f} N) at 90°, want 0.4–1.2 BW"
    assert sol.gh_force_bw == pytest.approx(f / (model.body_mass * 9.80665), rel=1e-9)


def test_v2_gh_force_rises_to_90_deg(model):
    elev = list(range(0, 91, 15))
    bw = [_default_solve(model, float(e), 0.0).gh_force_bw for e in elev]
    table = ", ".join(f"{e}°: {b:.3f}" for e, b in zip(elev, bw))
    assert all(b2 >= 0.95 * b1 for b1, b2 in zip(bw, bw[1:])), f"V2: GH force [BW] not monotone within 5 %: {table}"
    assert bw[-1] > bw[0], f"V2: {table}"


@pytest.mark.parametrize("load_kg", LOADS_KG)
def test_v3_gh_force_inside_the_glenoid_cone(model, load_kg):
    n, s, a = glenoid_axes().T
    ratio_si, ratio_ap = GH_CONES["kian2019"]
    worst = (0.0, None)
    for e in range(0, 121, 5):
        sol = _default_solve(model, float(e), load_kg)
        assert sol.ok, f"V3: elevation {e}°, {load_kg} kg: {sol.status}"
        F = sol.reactions["gh"]["bone"]  # humerus on glenoid, scapula frame
        compression = -F @ n
        assert compression > 0, f"V3: {e}°: no compression ({compression:.2f} N)"
        ts, ta = F @ s / compression, F @ a / compression
        angle = math.degrees(math.atan(math.hypot(ts, ta)))
        assert sol.gh_angle_deg == pytest.approx(angle, abs=1e-6)
        ellipse = (ts / ratio_si) ** 2 + (ta / ratio_ap) ** 2
        assert ellipse <= 1 + 1e-6, f"V3: {e}°, {load_kg} kg: shear ratios ({ts:.3f}, {ta:.3f}) outside the ellipse"
        assert angle <= KIAN_MAX_HALF_ANGLE_DEG + CONE_ANGLE_TOL_DEG, (
            f"V3: {e}°, {load_kg} kg: GH force {angle:.2f}° off the glenoid axis > {KIAN_MAX_HALF_ANGLE_DEG:.2f}°")
        worst = max(worst, (angle, e))
    print(f"V3 ({load_kg} kg): largest GH angle {worst[0]:.2f}° at {worst[1]}° (bound {KIAN_MAX_HALF_ANGLE_DEG:.2f}°)")


def test_v4_middle_deltoid_and_gh_force_with_1kg(model):
    i = model.muscle_index(DLT_MIDDLE)
    rows = []
    for e in ELEVATIONS:  # on the de Groot & Brand rhythm the V4 numbers were measured on
        sol = solve(model, model.rhythm_posture(float(e), plane=PLANE, rhythm="degroot-brand"), [HandLoad(1.0)])
        assert sol.ok, f"V4: {e}°: {sol.status}"
        rows.append((e, float(sol.forces[i]), float(np.linalg.norm(sol.reactions["gh"]["thorax"]))))
    table = "; ".join(f"{e}°: DLT-M {f:.0f} N, GH {g:.0f} N" for e, f, g in rows)
    peak = max(f for _e, f, _g in rows)
    assert 80 <= peak <= 400, f"V4: peak middle-deltoid force {peak:.1f} N not in 80–400 N ({table})"
    gh_60_90 = [g for e, _f, g in rows if 60 <= e <= 90]
    assert any(450 <= g <= 1000 for g in gh_60_90), f"V4: GH force at 60–90° {gh_60_90} not in 450–1000 N ({table})"


def test_v8_arm_mass_and_gravity_in_the_gh_reaction(model):
    frac = model.arm_mass / model.body_mass
    assert 0.045 <= frac <= 0.055, f"V8: arm mass {model.arm_mass:.3f} kg = {100 * frac:.2f} % of {model.body_mass} kg"
    # with passive force off and no load, the affine GH reaction's constant part is the arm's weight
    problem, _sol, _raw = _case(model, 90, 0.0, "kian2019")
    F0, _G = problem.reactions["gh"]
    np.testing.assert_allclose(F0, model.arm_mass * np.asarray(model.gravity), rtol=1e-12, atol=1e-12)


# -- 4. loads ----------------------------------------------------------------------------------------------

def _same_solution(s1, s2, what: str) -> None:
    assert s1.ok and s2.ok, f"{what}: {s1.status}, {s2.status}"
    np.testing.assert_allclose(s1.activations, s2.activations, rtol=0, atol=1e-7, err_msg=what)
    np.testing.assert_allclose(s1.reactions["gh"]["thorax"], s2.reactions["gh"]["thorax"], rtol=0, atol=1e-4, err_msg=what)


def test_hand_load_is_a_point_force_at_the_hand_com(model):
    post = _posture(model, 60.0)
    mass = 1.5
    point = PointForce(("hand", np.asarray(model.body_coms["hand"])), mass * np.asarray(model.gravity))
    b1 = build_problem(model, post, [HandLoad(mass)]).b_full
    b2 = build_problem(model, post, [point]).b_full
    np.testing.assert_allclose(b1, b2, rtol=0, atol=1e-12)
    _same_solution(solve(model, post, [HandLoad(mass)]), solve(model, post, [point]), "HandLoad vs PointForce")
    # and the generalized force is J_pᵀ (m g) of the hand's centre of mass (Pinocchio Jacobian)
    data = forward_kinematics(model, post)
    pin.computeJointJacobians(model.pin_spherical, data, post.q)
    pin.updateFramePlacements(model.pin_spherical, data)
    com = data.oMf[model.frame_ids["hand"]].act(np.asarray(model.body_coms["hand"]))
    tau = _point_jacobian_force(model, data, "hand", com, mass * np.asarray(model.gravity))
    b0 = build_problem(model, post, []).b_full
    np.testing.assert_allclose(b0 - b1, tau, rtol=0, atol=1e-12)


def test_local_frame_force_equals_the_rotated_thorax_force(model):
    post = _posture(model, 45.0)
    body, _local = model.landmark_location("centelbow")
    R = model.body_pose(post, body)[:3, :3]
    f_local = np.array([10.0, -20.0, 15.0])
    s_local = solve(model, post, [PointForce("centelbow", f_local, frame="local")])
    s_thorax = solve(model, post, [PointForce("centelbow", R @ f_local)])
    _same_solution(s_local, s_thorax, "local vs thorax frame")
    s_wrong = solve(model, post, [PointForce("centelbow", f_local)])  # not rotated: must differ
    assert np.max(np.abs(s_wrong.activations - s_local.activations)) > 1e-3


def test_pure_couple_equals_a_force_pair(model):
    post = _posture(model, 60.0)
    M = model.body_pose(post, "humerus")
    p1, p2 = np.array([0.0, -0.10, 0.0]), np.array([0.0, -0.20, 0.03])
    f = np.array([0.0, 0.0, 25.0])
    P1, P2 = M[:3, :3] @ p1 + M[:3, 3], M[:3, :3] @ p2 + M[:3, 3]
    couple = np.cross(P1 - P2, f)  # f at P1 and −f at P2
    pair = [PointForce(("humerus", p1), f), PointForce(("humerus", p2), -f)]
    s_pair = solve(model, post, pair)
    s_couple = solve(model, post, [Wrench("humerus", moment=couple)])
    s_local = solve(model, post, [Wrench("humerus", moment=M[:3, :3].T @ couple, frame="local")])
    _same_solution(s_pair, s_couple, "force pair vs couple")
    _same_solution(s_local, s_couple, "couple in local vs thorax frame")
    # a couple has no net force: the GH reaction's constant part is only the arm's weight
    F0_couple = build_problem(model, post, [Wrench("humerus", moment=couple)]).reactions["gh"][0]
    F0_none = build_problem(model, post, []).reactions["gh"][0]
    np.testing.assert_allclose(F0_couple, F0_none, atol=1e-12)
    # and it changes the muscle solution
    s_none = solve(model, post, [])
    assert np.max(np.abs(s_couple.activations - s_none.activations)) > 1e-3


def test_bad_loads_raise_named_errors(model):
    post = _posture(model, 30.0)
    with pytest.raises(LoadError, match="mass"):
        HandLoad(float("nan"))
    with pytest.raises(LoadError, match=r"-2"):
        HandLoad(-2.0)
    with pytest.raises(LoadError, match="finite"):
        PointForce("centelbow", (0.0, float("nan"), 0.0))
    with pytest.raises(LoadError, match="3 numbers"):
        PointForce("centelbow", (1.0, 2.0))
    with pytest.raises(UnknownNameError, match="world") as info:
        PointForce("centelbow", (0.0, 0.0, 1.0), frame="world")
    assert "thorax" in str(info.value) and "local" in str(info.value)
    with pytest.raises(UnknownNameError, match="nosuchpoint") as info:
        solve(model, post, [PointForce("nosuchpoint", (0.0, 0.0, 1.0))])
    assert "centelbow" in str(info.value)  # lists the valid landmarks
    with pytest.raises(UnknownNameError, match="femur") as info:
        solve(model, post, [Wrench("femur", moment=(0.0, 0.0, 1.0))])
    assert "humerus" in str(info.value)
    with pytest.raises(LoadError, match="Wrench.moment"):
        Wrench("humerus", moment=(float("inf"), 0.0, 0.0))
    with pytest.raises(LoadError, match="unknown load"):
        solve(model, post, ["1 kg"])
    for exc in (LoadError, UnknownNameError):
        assert issubclass(exc, ShoulderPinError)


# -- 5. criteria --------------------------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _criterion(model, criterion: str, weights: tuple = ()):
    return solve(model, _posture(model, 90.0), [HandLoad(1.0)], criterion=criterion,
                 weights=dict(weights) if weights else None)


@pytest.mark.parametrize("criterion", statics.CRITERIA)
def test_each_criterion_is_optimal_and_balanced(model, criterion):
    sol = _criterion(model, criterion)
    assert sol.status == "optimal", f"{criterion}: {sol.status} {sol.message}"
    assert sol.residual <= RESIDUAL_TOL, f"{criterion}: residual {sol.residual:.3e}"
    assert np.all(sol.activations >= 0) and np.all(sol.activations <= 1)
    assert np.all(np.isfinite(sol.forces)) and np.isfinite(sol.objective)
    assert _finite_everywhere(sol) == []


def test_criteria_orderings(model):
    pcsa_mpa = hill_parameters(model).pcsa * 1e6
    stress = {c: _criterion(model, c).forces / pcsa_mpa for c in statics.CRITERIA}
    max_s2, max_mm = stress["stress2"].max(), stress["minmax"].max()
    assert max_mm <= max_s2 + 1e-9, f"minmax max stress {max_mm:.4f} MPa > stress2's {max_s2:.4f} MPa"
    assert _criterion(model, "minmax").objective == pytest.approx(max_mm, rel=1e-6)
    sum_s1, sum_s2 = stress["stress1"].sum(), stress["stress2"].sum()
    assert sum_s1 <= sum_s2 + 1e-9, f"stress1 Σσ {sum_s1:.4f} > stress2's {sum_s2:.4f} MPa"
    assert _criterion(model, "stress1").objective == pytest.approx(sum_s1, rel=1e-6)
    sq_s2 = float(np.sum(stress["stress2"] ** 2))
    for c in ("volume_stress2", "activation2", "stress1", "minmax"):
        assert sq_s2 <= float(np.sum(stress[c] ** 2)) * (1 + 1e-6), f"stress2 is not the Σσ² minimum vs {c}"
    a2 = np.sum(_criterion(model, "activation2").activations ** 2)
    for c in ("stress2", "volume_stress2"):
        assert a2 <= np.sum(_criterion(model, c).activations ** 2) * (1 + 1e-6)


def test_activation_weight_lowers_that_muscle(model):
    i = model.muscle_index("DLTa")
    a0 = _criterion(model, "activation2").activations[i]
    sol = _criterion(model, "activation2", (("DLTa", 1e3),))
    assert sol.ok and sol.residual <= RESIDUAL_TOL
    assert sol.activations[i] < 0.5 * a0, f"DLTa activation {a0:.4f} → {sol.activations[i]:.4f} with weight 1e3"


def test_unknown_criterion_lists_valid_names(model):
    with pytest.raises(UnknownNameError) as info:
        solve(model, _posture(model, 90.0), criterion="stress3")
    msg = str(info.value)
    assert "stress3" in msg and all(c in msg for c in statics.CRITERIA), msg
    with pytest.raises(UnknownNameError, match="DLTz"):
        solve(model, _posture(model, 90.0), weights={"DLTz": 2.0})


# -- 6. infeasible loads -------------------------------------------------------------------------------------

def test_huge_hand_load_is_infeasible_without_nan(model):
    problem = build_problem(model, _posture(model, 90.0), [HandLoad(200.0)])
    sol = solve_problem(model, problem)
    assert sol.status == "infeasible", f"200 kg: status {sol.status!r}, message {sol.message!r}"
    assert sol.infeasible_axes and set(sol.infeasible_axes) <= set(problem.row_names), sol.infeasible_axes
    assert all(axis in sol.message for axis in sol.infeasible_axes), sol.message
    assert _finite_everywhere(sol) == [], f"non-finite fields: {_finite_everywhere(sol)}"
    assert not _lp_feasible(problem.qp)
    json.dumps(sol.as_dict(), allow_nan=False, default=float)


def test_an_assisting_load_too_small_reports_the_scales_that_work(model):
    """Found by the long fuzz: an upward push at the elbow that assists an unholdable pose. Its feasible scales
    are an interval above 1, so no scale ≤ 1 is feasible: max_load_scale is None and the message gives the
    interval (checked at its ends by solving); a push that is too large reports its largest scale."""
    from shoulder_pin.statics.solution import largest_load_scale, smallest_load_scale

    post = model.rhythm_posture(75.0, 120.0, -29.0)
    small = build_problem(model, post, [PointForce("centelbow", np.array([0.0, 10.0, 0.0]))])
    sol = solve_problem(model, small)
    assert sol.status == "infeasible" and sol.max_load_scale is None
    low, high = smallest_load_scale(small), largest_load_scale(small)
    assert 1.0 < low < high and f"{low:.3g} to {high:.3g}" in sol.message
    for scale, ok in ((low * 1.01, True), (high * 0.99, True), (low * 0.95, False)):
        push = PointForce("centelbow", np.array([0.0, 10.0 * scale, 0.0]))
        assert solve(model, post, [push]).ok == ok, scale
    large = solve(model, post, [PointForce("centelbow", np.array([0.0, 100.0, 0.0]))])
    assert large.status == "infeasible" and 0.0 < large.max_load_scale < 1.0


def test_infeasible_through_a_generic_solver_without_nan(model):
    """quadprog returns no x for an infeasible QP (NaN inside QPResult): the solution must not show it."""
    problem = build_problem(model, _posture(model, 90.0), [HandLoad(200.0)])
    sol = solve_problem(model, problem, solver="quadprog")
    assert sol.status == "infeasible" and sol.infeasible_axes
    bad = _finite_everywhere(sol)
    assert bad == [], f"non-finite fields of an infeasible quadprog solution: {bad}"


# -- 7. property test ------------------------------------------------------------------------------------------

@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    elevation=st.floats(0.0, 150.0),
    plane=st.floats(-20.0, 100.0),
    axial=st.floats(-40.0, 40.0),
    hand_kg=st.floats(0.0, 5.0),
    elbow=st.tuples(*[st.floats(-200.0, 200.0)] * 3),  # up to ~350 N: both outcomes occur
)
def test_random_postures_and_loads(model, elevation, plane, axial, hand_kg, elbow):
    post = model.rhythm_posture(elevation, plane=plane, axial=axial)
    problem = build_problem(model, post, [HandLoad(hand_kg), PointForce("centelbow", elbow)])
    sol = solve_problem(model, problem)
    tag = f"elev {elevation}, plane {plane}, axial {axial}, hand {hand_kg} kg, elbow {elbow} N"
    assert _finite_everywhere(sol) == [], f"{tag}: non-finite {_finite_everywhere(sol)}"
    feasible = _lp_feasible(problem.qp)
    event(f"status {sol.status}")
    if sol.status == "optimal":
        assert sol.residual <= RESIDUAL_TOL, f"{tag}: residual {sol.residual:.3e}"
        assert feasible, f"{tag}: QP optimal but the LP finds the constraints infeasible"
    else:
        assert sol.status == "infeasible", f"{tag}: status {sol.status!r} ({sol.message})"
        assert sol.infeasible_axes and sol.message, f"{tag}: infeasible without a reason"
        assert not feasible, f"{tag}: QP says infeasible ({sol.infeasible_axes}) but the LP finds a feasible point"


# -- reactions with inertia, reserves with LPs ------------------------------------------------------------

def test_gh_reaction_with_acceleration_includes_inertia(model):
    """With accelerations the GH reaction must be Σ(muscle forces on the arm) − (force the scapula must
    exert on the arm per Pinocchio's RNEA, which holds m_arm (a_com − g)); statically it is the same formula."""
    post = _posture(model, 60.0)
    for acc_gh in (0.0, 20.0):
        acc = np.zeros(model.nv)
        acc[8] = acc_gh  # GH z, rad/s²
        problem = build_problem(model, post, [], StaticsOptions(gh_stability="none"), acceleration=acc)
        sol = solve_problem(model, problem)
        assert sol.ok
        data = forward_kinematics(model, post)
        pin.rnea(model.pin_spherical, data, post.q, np.zeros(model.nv), acc)
        gh = model.pin_spherical.getJointId("gh")
        from_scapula = data.oMi[gh].rotation @ data.f[gh].linear
        muscles_on_arm = problem.reactions["gh"][1][:, problem.slices["a"]] @ sol.activations
        expected = muscles_on_arm - from_scapula
        np.testing.assert_allclose(sol.reactions["gh"]["thorax"], expected, rtol=0, atol=1e-6,
                                   err_msg=f"GH reaction with GH acceleration {acc_gh} rad/s²")


@pytest.mark.parametrize("criterion", statics.LP_CRITERIA)
def test_reserves_are_not_free_with_linear_criteria(model, criterion):
    """Reserve moments must cost something (or be refused): where the muscles balance the pose alone,
    the solution must not hand the moments to the reserves."""
    post = _posture(model, 60.0)
    try:
        sol = solve(model, post, [HandLoad(1.0)], criterion=criterion, reserves=True)
    except ShoulderPinError:
        return  # refusing the combination is a valid answer
    assert np.max(np.abs(sol.reserves)) <= 1e-6, f"{criterion}: reserves {np.round(sol.reserves, 3)} N·m used for free"


def test_gh_stability_accepts_booleans():
    from shoulder_pin.statics import StaticsOptions

    assert StaticsOptions(gh_stability=True).gh_stability == "kian2019"
    assert StaticsOptions(gh_stability=False).gh_stability == "none"

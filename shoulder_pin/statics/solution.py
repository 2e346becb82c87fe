"""From a solved pose QP to a :class:`StaticSolution`: the one place that turns ``x`` into outputs.

Every driver (:func:`shoulder_pin.statics.solve`, trajectories, batches) ends here:
:func:`solution_from_problem` checks the solution (finite, equilibrium residual), computes the
activations, tensions, contact forces, SC/AC/GH reactions (thorax and bone frames, N and % BW), the GH
angle to the glenoid axis and the carried SC axial moment, and for a pose that is not solved diagnoses
which joint axes or constraints cannot be met and the largest feasible scale of the loads.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from shoulder_pin.errors import InfeasibleLoadError, OptionError, SolverError
from shoulder_pin.model.frozen import Model
from shoulder_pin.solvers import QPProblem, QPResult, solve_lp, solve_qp
from shoulder_pin.statics.options import (
    CONTACT_UNIT,
    LP_CRITERIA,
    PROXQP_DEFAULTS,
    REACTION_JOINTS,
)
from shoulder_pin.statics.problem import StaticProblem

__all__ = ["RESIDUAL_TOL", "StaticSolution", "answer_accepted", "fallback_solvers", "first_fallback", "in_equilibrium",
           "solution_from_problem", "solve_problem", "solve_with_named_solver"]

#: an equilibrium residual above this [N·m] is never reported as optimal
RESIDUAL_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class StaticSolution:
    """Result of one pose. Forces [N], moments [N·m], frames named per field."""

    status: str  # "optimal", "infeasible", "max_iter" or "error"
    activations: np.ndarray  # (m,)
    forces: np.ndarray  # (m,) muscle tension [N]
    contact_forces: np.ndarray  # (2,) thorax push on TS, AI [N]
    reactions: dict[str, dict[str, np.ndarray]]  # joint → {"thorax": F, "bone": F}: force of the distal part on the proximal bone
    gh_force_bw: float
    gh_angle_deg: float  # angle between the GH force and the glenoid axis (into the glenoid)
    residual: float  # max |equilibrium error| over the kept rows [N·m]
    sc_axial_moment: float  # moment about the clavicle axis carried by the SC joint [N·m]
    reserves: np.ndarray
    objective: float
    solve_time_s: float
    iterations: int
    muscle_names: tuple[str, ...]
    infeasible_axes: tuple[str, ...] = ()
    max_load_scale: float | None = None
    message: str = ""
    ligament_forces: dict[str, float] = field(default_factory=dict)  # ligament name → tension [N] (options.ligaments)
    qp_method: str = ""  # how the QP was solved: "active_set", "proxsuite", "proxsuite_cold", a qpsolvers name, "highs" (LP)
    # with scapula_joint="opensim" (formulation="rmr"): the load OpenSim's ScapulothoracicJoint carries — the
    # force [N] and couple [N·m] of the thorax on the scapula at its origin ``point_m`` (thorax frame), the
    # fitted ST coordinates [rad] and the fit's residual (rotation [rad], origin [m]); empty otherwise
    scapulothoracic_joint: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "optimal"

    def require(self) -> StaticSolution:
        """``self`` if optimal; else :class:`~shoulder_pin.errors.InfeasibleLoadError` (an infeasible pose or
        load: the axes that cannot be met and the largest feasible load scale) or
        :class:`~shoulder_pin.errors.SolverError` (no solver reached a checked answer)."""
        if self.status == "optimal":
            return self
        if self.status == "infeasible":
            raise InfeasibleLoadError(f"infeasible: {self.message}", self.infeasible_axes, self.max_load_scale)
        raise SolverError(f"the pose QP was not solved (status {self.status}): {self.message}")

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary with the CLI's keys."""
        return {
            "status": self.status,
            "activations": dict(zip(self.muscle_names, map(float, self.activations))),
            "forces": dict(zip(self.muscle_names, map(float, self.forces))),
            "contact_forces": {"ts": float(self.contact_forces[0]), "ai": float(self.contact_forces[1])},
            "gh_force_N": [float(v) for v in self.reactions["gh"]["thorax"]],
            "gh_force_bw": self.gh_force_bw,
            "gh_angle_deg": self.gh_angle_deg,
            "residual_Nm": self.residual,
            "sc_axial_moment_Nm": self.sc_axial_moment,
            "objective": self.objective,
            "solve_time_s": self.solve_time_s,
            "infeasible_axes": list(self.infeasible_axes),
            "max_load_scale": self.max_load_scale,
            "message": self.message,
            "qp_method": self.qp_method,
            "ligament_forces_N": dict(self.ligament_forces),
            "scapulothoracic_joint": {k: (list(map(float, v)) if isinstance(v, (tuple, list, np.ndarray)) else v)
                                      for k, v in self.scapulothoracic_joint.items()},
        }


def solve_with_named_solver(problem: StaticProblem, solver: str, **solver_options: Any) -> tuple[QPResult, np.ndarray]:
    o = problem.options
    if o.criterion in LP_CRITERIA:
        qp = problem.qp
        n = qp.n
        if o.criterion == "minmax":
            c = np.zeros(n + 1)
            c[-1] = 1.0
            A_eq = np.hstack([qp.A, np.zeros((qp.n_eq, 1))])
            if problem.lp_ub is None:
                raise OptionError("criterion 'minmax': the problem has no lp_ub rows (build it with build_problem)")
            A_ub, b_ub = problem.lp_ub
            if qp.n_in:
                A_ub = np.vstack([A_ub, np.hstack([qp.C, np.zeros((qp.n_in, 1))])])
                b_ub = np.concatenate([b_ub, qp.u])
            bounds = (np.append(qp.lb, 0.0), np.append(qp.ub, np.inf))
            res = solve_lp(c, A_eq, qp.b, A_ub, b_ub, bounds)
            return res, res.x[:n]
        if problem.lp_cost is None:
            raise OptionError(f"criterion {o.criterion!r}: the problem has no lp_cost (build it with build_problem)")
        C_in = qp.C if qp.n_in else None
        u_in = qp.u if qp.n_in else None
        res = solve_lp(problem.lp_cost, qp.A, qp.b, C_in, u_in, (qp.lb, qp.ub))
        return res, res.x
    if solver == "proxqp":
        for key, value in PROXQP_DEFAULTS.items():
            solver_options.setdefault(key, value)
    res = solve_qp(problem.qp, solver, **solver_options)
    return res, res.x


def solve_problem(model: Model, problem: StaticProblem, *, solver: str = "proxqp", diagnose: bool = True,
                  **solver_options: Any) -> StaticSolution:
    """Solve a built problem with the named solver and compute every output (reactions, residuals,
    diagnosis if infeasible).

    When ProxSuite (the default) does not end optimal, the installed :data:`FALLBACK_SOLVERS` are tried
    before anything is reported (ProxSuite was seen to return "error" on feasible problems near the
    feasibility boundary that quadprog solves to 1e-11); ``qp_method`` names the solver that answered.
    """
    t0 = time.perf_counter()
    res, x = solve_with_named_solver(problem, solver, **solver_options)
    if solver == "proxqp" and problem.options.criterion not in LP_CRITERIA and not answer_accepted(problem.qp, res):
        other = first_fallback(problem.qp)
        if other is not None:
            res, x = other, other.x
    elapsed = time.perf_counter() - t0
    return solution_from_problem(model, problem, res, x, elapsed, diagnose)


def in_equilibrium(qp: QPProblem, x: np.ndarray, b: np.ndarray | None = None) -> bool:
    """``x`` finite and ``|A x − b|`` ≤ :data:`RESIDUAL_TOL` (``b`` defaults to ``qp.b``; NaN-safe)."""
    if not np.isfinite(x).all():
        return False
    if not qp.n_eq:
        return True
    return float(np.max(np.abs(qp.A @ x - (qp.b if b is None else b)))) <= RESIDUAL_TOL


def answer_accepted(qp: QPProblem, res: QPResult) -> bool:
    """The checks of a solver's "optimal": its status, and its ``x`` finite and in equilibrium."""
    return res.status == "optimal" and in_equilibrium(qp, res.x)


def first_fallback(qp: QPProblem, accept: Callable[[QPResult], bool] | None = None) -> QPResult | None:
    """The first answer of the installed :data:`FALLBACK_SOLVERS` that ``accept`` takes (default:
    :func:`answer_accepted`); a back-end that refuses the problem counts as a failed try. None if none."""
    accept = accept or (lambda res: answer_accepted(qp, res))
    for name in fallback_solvers():
        try:
            res = solve_qp(qp, name)
        except Exception:  # noqa: BLE001
            continue
        if accept(res):
            return res
    return None


def solution_from_problem(model: Model, problem: StaticProblem, res: QPResult, x: np.ndarray, elapsed: float,
                          diagnose: bool, *, method: str = "", residual: float | None = None) -> StaticSolution:
    """The outputs of ``problem`` at ``x`` (the solver's result ``res``).

    ``status`` is "optimal" only if the solver said so, every entry of ``x`` and every output is finite,
    and the equilibrium residual is at most :data:`RESIDUAL_TOL` (NaN-safe tests: a NaN never passes).
    A pose that is not solved is diagnosed (``diagnose=True``): "infeasible" with the joint axes (and the
    glenoid cone, ``"gh_cone"``) that cannot be met, and the largest feasible scale of the loads.
    ``residual``: the equilibrium residual of ``x`` if the caller computed it already (the driver does).
    """
    sl = problem.slices
    status, message = res.status, ""
    finite_x = bool(np.all(np.isfinite(x)))
    if not finite_x:
        x = np.where(np.isfinite(x), x, 0.0)
        if status == "optimal":
            status, message = "error", f"{res.solver} returned non-finite values"
    a = np.clip(x[sl["a"]], 0.0, 1.0)
    c = np.maximum(x[sl["c"]], 0.0) * CONTACT_UNIT
    forces = problem.f_act * a + problem.f_pas
    qp = problem.qp
    if residual is None or not finite_x:
        residual = float(np.max(np.abs(qp.A @ x - qp.b))) if qp.n_eq else 0.0
    sc_axial = float(-problem.sc_axis @ (problem.A_full[0:3] @ x - problem.b_full[0:3]))
    if status == "optimal" and not residual <= RESIDUAL_TOL:
        status, message = "max_iter", f"equilibrium residual {residual:.3g} N·m > {RESIDUAL_TOL:g}"
    reactions = {}
    for joint, (F0, G) in problem.reactions.items():
        F = F0 + G @ x
        bone = REACTION_JOINTS[joint][1]
        reactions[joint] = {"thorax": F, "bone": problem.bone_rotations[bone].T @ F}
    F_gh = reactions["gh"]["thorax"]
    mag = float(np.linalg.norm(F_gh))
    angle = float(np.degrees(np.arccos(np.clip(-F_gh @ problem.glenoid_axis / mag, -1, 1)))) if mag > 0 else 0.0
    outputs_finite = math.isfinite(float(forces.sum()) + float(F_gh.sum()) + sc_axial)  # a, c: from finite x
    if status == "optimal" and not outputs_finite:
        status, message = "error", "the solution's outputs are not finite"
    infeasible_axes: tuple[str, ...] = ()
    max_scale = None
    if status != "optimal" and diagnose:
        infeasible_axes, max_scale, diagnosis = diagnose_problem(problem)
        if infeasible_axes:
            status, message = "infeasible", diagnosis
        elif status == "infeasible":  # an LP meets every row and the cone: the QP solver's certificate was wrong
            status = "error"
            message = f"{res.solver} reported infeasible but an LP meets every row and the cone"
    reserves = x[sl["r"]] if "r" in sl else np.zeros(0)
    # qpsolvers back-ends and the LPs give no objective for a failed solve: evaluate it at x
    objective = float(res.objective) if np.isfinite(res.objective) else float(problem.qp.objective(x))
    ligament_forces = {}
    if "ligaments" in sl:
        tension = np.maximum(x[sl["ligaments"]], 0.0) * CONTACT_UNIT
        ligament_forces = {lig.name: float(t) for lig, t in zip(model.ligaments, tension)}
    st_joint: dict[str, Any] = {}
    w = problem.joint_wrenches
    if "st" in sl and w is not None:
        lam = x[sl["st"]] * CONTACT_UNIT
        st_joint = {"force_N": lam @ w.st_force, "moment_Nm": lam @ w.st_couple, "point_m": w.point.copy(),
                    "coordinates_rad": w.st_coordinates.copy(), "fit_residual": tuple(w.fit_residual)}
    return StaticSolution(status, a, forces, c, reactions, mag / problem.body_weight, angle, residual, sc_axial,
                          reserves, objective, elapsed, int(res.iterations), model.muscle_names,
                          infeasible_axes, max_scale, message, ligament_forces, method or res.solver, st_joint)


#: a slack above this (N·m for joint rows, N for cone rows) names its row as one that cannot be met
DIAGNOSIS_TOL = 1e-6


def diagnose_problem(problem: StaticProblem) -> tuple[tuple[str, ...], float | None, str]:
    """Which kept rows and constraints cannot be met, and the largest feasible load scale.

    An LP with a slack on every equality row (``A x + r⁺ − r⁻ = b``) and on the glenoid-cone rows
    (``C x − s ≤ u``), minimising the sum of slacks, always has a solution when the bounds do; the rows
    whose slack is needed are named (the cone as ``"gh_cone"``). Returns ``(names, scale, message)``.
    """
    qp = problem.qp
    n, k, p = qp.n, qp.n_eq, qp.n_in
    # variables [x, r+, r-, s]: A x + r+ − r- = b, C x − s ≤ u, minimise Σ (r+ + r-) + Σ s
    c = np.concatenate([np.zeros(n), np.ones(2 * k + p)])
    A_eq = np.hstack([qp.A, np.eye(k), -np.eye(k), np.zeros((k, p))])
    A_ub = np.hstack([qp.C, np.zeros((p, 2 * k)), -np.eye(p)]) if p else None
    b_ub = qp.u if p else None
    bounds = (np.concatenate([qp.lb, np.zeros(2 * k + p)]), np.concatenate([qp.ub, np.full(2 * k + p, np.inf)]))
    res = solve_lp(c, A_eq, qp.b, A_ub, b_ub, bounds)
    names: tuple[str, ...]
    if res.status == "optimal":
        need = res.x[n:n + k] + res.x[n + k:n + 2 * k]
        names = tuple(name for name, v in zip(problem.row_names, need) if v > DIAGNOSIS_TOL)
        if p and np.max(res.x[n + 2 * k:]) > DIAGNOSIS_TOL:
            names += ("gh_cone",)
    else:  # only the bounds can make the slack LP fail: nothing can be met
        names = ("bounds",)
    scale = largest_load_scale(problem) if names else None
    msg = f"cannot balance {', '.join(names)}" if names else ""
    if scale is not None and names and scale > 1.0 + 1e-6:  # feasible only above scale 1: an assisting load, too small
        low = smallest_load_scale(problem)
        if low is not None and low > 1.0:
            msg += (f"; the given loads would have to be scaled by {low:.3g} to {scale:.3g} to be carried (they assist "
                    "the pose but are too small); without them the pose cannot be held")
            return names, None, msg
    if scale is not None and names:
        msg += f"; the largest feasible scale of the given loads is {scale:.3g}" if scale > 0 else \
            "; the pose cannot be held even without the external loads"
    return names, scale, msg


def _feasible_at_scale(problem: StaticProblem, scale: float) -> bool:
    """True if the pose QP with the loads scaled by ``scale`` is solved to optimality (ProxSuite, then the
    installed fallbacks) with a finite solution whose residual is at most :data:`RESIDUAL_TOL`."""
    qp = problem.qp
    assert problem.b_load is not None and problem.u_load is not None
    scaled = qp.replace(b=qp.b + (scale - 1.0) * problem.b_load, u=qp.u + (scale - 1.0) * problem.u_load)
    try:
        if answer_accepted(scaled, solve_qp(scaled, "proxqp", **PROXQP_DEFAULTS)):
            return True
    except Exception:  # noqa: BLE001 - a refusal counts as a failed try, as in first_fallback
        pass
    return first_fallback(scaled) is not None


def largest_load_scale(problem: StaticProblem, *, bisection_steps: int = 20) -> float | None:
    """Largest s ≥ 0 such that the loads scaled by s can be carried; None if the pose has no loads.

    An LP in (x, s) gives the bound s*; the QP is then solved at s* and, if that fails (on the boundary
    the feasible set is thin), the largest scale the QP solves is found by bisection on [0, s*]
    (``bisection_steps`` halvings), so the reported scale is one at which the pose QP is solved.
    """
    if not _has_loads(problem):
        return None
    upper = _load_scale_lp(problem, largest=True)
    if upper is None:
        return 0.0
    if upper <= 0.0 or _feasible_at_scale(problem, upper):
        return upper
    lo, hi = 0.0, upper
    if not _feasible_at_scale(problem, lo):
        return 0.0
    for _ in range(bisection_steps):
        mid = 0.5 * (lo + hi)
        if _feasible_at_scale(problem, mid):
            lo = mid
        else:
            hi = mid
    return lo


def smallest_load_scale(problem: StaticProblem) -> float | None:
    """Smallest s ≥ 0 at which the loads scaled by s can be carried, by an LP in (x, s) (the feasible scales
    form an interval); None if the pose has no loads or no scale is feasible."""
    return _load_scale_lp(problem, largest=False) if _has_loads(problem) else None


def _has_loads(problem: StaticProblem) -> bool:
    return not (problem.b_load is None or problem.u_load is None
                or not np.any(problem.b_load) and not np.any(problem.u_load))


def _load_scale_lp(problem: StaticProblem, *, largest: bool) -> float | None:
    """The largest (or smallest) load scale s in [0, 1e6] of an LP in (x, s): A x = b0 + s b_load,
    C x ≤ u0 + s u_load, the QP's bounds; None when the LP has no finite answer."""
    qp = problem.qp
    assert problem.b_load is not None and problem.u_load is not None
    A_eq = np.hstack([qp.A, -problem.b_load[:, None]])
    A_ub = b_ub = None
    if qp.n_in:
        A_ub, b_ub = np.hstack([qp.C, -problem.u_load[:, None]]), qp.u - problem.u_load
    c = np.zeros(qp.n + 1)
    c[-1] = -1.0 if largest else 1.0
    res = solve_lp(c, A_eq, qp.b - problem.b_load, A_ub, b_ub, (np.append(qp.lb, 0.0), np.append(qp.ub, 1e6)))
    return float(res.x[-1]) if res.status == "optimal" and np.isfinite(res.x[-1]) else None


#: QP solvers tried, in this order, when ProxSuite fails on a problem (those installed)
FALLBACK_SOLVERS = ("daqp", "quadprog", "highs", "clarabel", "osqp")


def fallback_solvers() -> tuple[str, ...]:
    """The installed solvers of :data:`FALLBACK_SOLVERS` (qpsolvers names)."""
    from shoulder_pin.solvers import available_solvers

    installed = set(available_solvers())
    return tuple(s for s in FALLBACK_SOLVERS if s in installed)

"""Static optimization: one bounded, weighted QP per pose, built here and solved by ``solvers/``.

Unknowns ``x = [a (m activations), c (2 scapulothoracic contact forces: TS, AI) [N],
m_lig (1, SC axial ligament moment [N·m], only with sc_axial="ligament"), r (9 reserve moments [N·m],
only with reserves=True)]``.

Equilibrium (generalized forces of the spherical Pinocchio model; ball rows in the child frames)::

    R(q) (F_act ∘ a + F_pas) + J_cᵀ N c + r = τ_req(q, v, a) − τ_ext

``R`` the moment arms (11 × m, :mod:`shoulder_pin.moment_arms`), ``J_cᵀ N`` the generalized forces of a
unit normal push of the thorax on TS and AI, ``τ_req`` Pinocchio's RNEA (= generalized gravity when the
velocities and accelerations are zero), ``τ_ext`` the external loads (:mod:`shoulder_pin.loads`).
Rows kept: SC (see ``sc_axial``), AC x, y, z, GH x, y, z, and the elbow only with ``balance_elbow``;
elbow and forearm moments are otherwise taken by muscles not modelled, as in the papers.

``sc_axial`` (DESIGN.md): ``"free"`` (default) drops the SC row about the clavicle's long axis (the joint
and its ligaments carry it, as the source model locks that rotation; the carried moment is reported),
``"balanced"`` keeps it as a hard equality (infeasible for most poses below ~100° elevation), and
``"ligament"`` adds a ligament moment bounded by ``sc_ligament_limit``.

Objectives (``criterion``): ``stress2`` Σ w (F/PCSA)² [MPa²] (default, the papers'), ``volume_stress2``
Σ w (F l_f / V)², ``activation2`` Σ w a², and the linear programs ``stress1`` Σ w F/PCSA and ``minmax``
max w F/PCSA. A tiny regularisation (1e-8 a², 1e-8 c² with c in kN) makes the solution unique where a muscle has no
active capacity. Contact forces are kN inside the QP (reported in N). Reserve moments, when on, cost ``reserve_weight`` per (N·m)².
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from shoulder_pin.errors import UnknownNameError
from shoulder_pin.glenoid import GH_CONES, glenoid_axes, glenoid_cone
from shoulder_pin.hill import PASSIVE_MODES, fibre_state, hill_parameters, muscle_capacity
from shoulder_pin.loads import Load, applied_forces, generalized_force
from shoulder_pin.model import BODIES, Model
from shoulder_pin.moment_arms import JOINT_ROWS, moment_arms_from_paths, point_forces
from shoulder_pin.paths import PATH_MODES, MusclePaths, compute_paths
from shoulder_pin.posture import Posture, forward_kinematics
from shoulder_pin.rhythm import contact_ellipsoid_scales
from shoulder_pin.solvers import QPProblem, QPResult, solve_lp, solve_qp

__all__ = [
    "CRITERIA",
    "LP_CRITERIA",
    "PROXQP_DEFAULTS",
    "SC_AXIAL_MODES",
    "StaticProblem",
    "StaticSolution",
    "StaticsOptions",
    "build_problem",
    "solve",
    "solve_problem",
]

CRITERIA = ("stress2", "volume_stress2", "activation2", "stress1", "minmax")
LP_CRITERIA = ("stress1", "minmax")
SC_AXIAL_MODES = ("free", "balanced", "ligament")
#: joint → (child body index, the body its reaction is reported in)
_REACTIONS = {"sc": (1, "thorax"), "ac": (2, "clavicle"), "gh": (3, "scapula")}
_MPA = 1e6
_CONTACT_UNIT = 1000.0  # contact unknowns are in kN inside the QP (activations are O(1) too)
_REG_A, _REG_C = 1e-8, 1e-8
#: ProxSuite settings for the statics: its default primal-infeasibility threshold (1e-4) certified
#: feasible shoulder poses as infeasible (checked against quadprog, DAQP and HiGHS).
PROXQP_DEFAULTS = {"eps_abs": 1e-9, "eps_primal_inf": 1e-9, "max_iter": 2000}


@dataclass(frozen=True)
class StaticsOptions:
    """Choices of the static optimization (see the module docstring)."""

    criterion: str = "stress2"
    weights: Any = None  # None, or {muscle name or alias: weight}, or an (m,) array
    gh_stability: str | bool = "kian2019"  # a cone of shoulder_pin.glenoid.GH_CONES, "none"; True/False accepted
    cone_facets: int = 16
    sc_axial: str = "free"
    sc_ligament_limit: float = 2.0  # [N·m]
    reserves: bool = False
    reserve_weight: float = 1e4  # per (N·m)²
    balance_elbow: bool = False
    passive: str = "off"  # see shoulder_pin.hill: the source's passive parameters overload the adducted arm
    contact_tolerance: float = 0.005  # a landmark farther than this from its ellipsoid cannot push [m]
    path_mode: str = "opensim"  # shoulder_pin.paths.PATH_MODES

    def __post_init__(self) -> None:
        if isinstance(self.gh_stability, bool):  # True = the default cone, False = none
            object.__setattr__(self, "gh_stability", "kian2019" if self.gh_stability else "none")
        if self.criterion not in CRITERIA:
            raise UnknownNameError("criterion", self.criterion, CRITERIA)
        if self.gh_stability not in GH_CONES:
            raise UnknownNameError("GH stability cone", self.gh_stability, tuple(GH_CONES))
        if self.sc_axial not in SC_AXIAL_MODES:
            raise UnknownNameError("sc_axial mode", self.sc_axial, SC_AXIAL_MODES)
        if self.reserves and self.criterion in LP_CRITERIA:
            raise UnknownNameError("criterion with reserves=True", self.criterion,
                                   tuple(c for c in CRITERIA if c not in LP_CRITERIA))
        if self.passive not in PASSIVE_MODES:
            raise UnknownNameError("passive mode", self.passive, PASSIVE_MODES)
        if self.path_mode not in PATH_MODES:
            raise UnknownNameError("path mode", self.path_mode, PATH_MODES)


@dataclass(frozen=True, eq=False)
class StaticProblem:
    """One pose's problem: the QP (or LP) data and the affine maps needed for the outputs."""

    options: StaticsOptions
    qp: QPProblem
    row_names: tuple[str, ...]
    n_muscles: int
    slices: dict[str, slice]
    f_act: np.ndarray  # (m,) [N]
    f_pas: np.ndarray  # (m,) [N]
    A_full: np.ndarray  # (11, n): all generalized-force rows of the unknowns
    b_full: np.ndarray  # (11,)
    sc_axis: np.ndarray  # clavicle long axis, clavicle frame
    reactions: dict[str, tuple[np.ndarray, np.ndarray]]  # joint → (F0 (3,), G (3, n)): F = F0 + G x, thorax
    bone_rotations: dict[str, np.ndarray]
    glenoid_axis: np.ndarray  # thorax frame
    body_weight: float  # [N]
    lp_cost: np.ndarray | None = None  # for the LP criteria
    lp_ub: tuple[np.ndarray, np.ndarray] | None = None
    b_load: np.ndarray | None = None  # part of qp.b due to the external loads (scale s: b = b0 + s b_load)
    u_load: np.ndarray | None = None  # part of qp.u due to the external loads
    row_selection: np.ndarray | None = None  # S: kept rows = S @ (11 generalized-force rows)
    cone_rows: np.ndarray | None = None  # K (N, 3): K @ F_GH ≤ 0 [thorax frame], None without a cone
    paths: MusclePaths | None = field(default=None, repr=False)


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

    @property
    def ok(self) -> bool:
        return self.status == "optimal"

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
        }


def _weights(model: Model, weights: Any) -> np.ndarray:
    w = np.ones(model.n_muscles)
    if weights is None:
        return w
    if isinstance(weights, dict):
        for name, value in weights.items():
            w[list(model.muscle_group(name))] = float(value)
    else:
        arr = np.asarray(weights, dtype=float)
        if arr.shape != w.shape:
            raise UnknownNameError("weights shape", arr.shape, (f"({model.n_muscles},)",))
        w = arr.copy()
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise UnknownNameError("weights", "non-positive or non-finite", ("finite values > 0",))
    return w


def _contact_columns(model: Model, data: pin.Data, tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Generalized forces (11, 2) and thorax-frame forces (2, 3) of a unit push on TS, AI; allowed mask."""
    e = model.thoracic_ellipsoid
    scales = contact_ellipsoid_scales(model)
    cols, forces, allowed = np.zeros((model.nv, 2)), np.zeros((2, 3)), np.zeros(2, bool)
    for i, name in enumerate(e.landmarks):
        p = data.oMf[model.frame_ids[name]].translation
        u = (p - e.centre) @ e.rotation / e.radii
        s = float(np.linalg.norm(u))
        normal = e.rotation @ (u / e.radii)
        normal /= np.linalg.norm(normal)
        gap = float(np.linalg.norm(p - e.centre)) * (1.0 - scales[i] / s)
        allowed[i] = abs(gap) <= tol
        forces[i] = normal
        cols[:, i] = generalized_force(model, data, BODIES.index("scapula"), p, normal, np.zeros(3))
    return cols, forces, allowed


def build_problem(model: Model, posture: Posture, loads: Sequence[Load] = (), options: StaticsOptions | None = None,
                  *, velocity: np.ndarray | None = None, acceleration: np.ndarray | None = None,
                  paths: MusclePaths | None = None) -> StaticProblem:
    """Build the pose's QP (see the module docstring); ``velocity``/``acceleration`` (11,) add inertia."""
    o = options or StaticsOptions()
    paths = paths or compute_paths(model, posture, o.path_mode)
    data = forward_kinematics(model, posture)
    R = moment_arms_from_paths(model, posture, paths, include_forearm=True)  # (11, m)
    f_act, f_pas = muscle_capacity(model, paths.lengths, o.passive)
    m = model.n_muscles
    q = posture.q
    v = np.zeros(model.nv) if velocity is None else np.asarray(velocity, float)
    a = np.zeros(model.nv) if acceleration is None else np.asarray(acceleration, float)
    tau_req = pin.rnea(model.pin_spherical, data, q, v, a).copy()  # gravity (+ inertia); fills data.f
    forces = applied_forces(model, data, tuple(loads))
    tau_ext = np.zeros(model.nv)
    for body, point, force, couple in forces:
        tau_ext += generalized_force(model, data, body, point, force, couple)
    contact_cols, contact_dirs, allowed = _contact_columns(model, data, o.contact_tolerance)

    # variable layout
    slices = {"a": slice(0, m), "c": slice(m, m + 2)}
    n = m + 2
    if o.sc_axial == "ligament":
        slices["lig"] = slice(n, n + 1)
        n += 1
    if o.reserves:
        slices["r"] = slice(n, n + 9)
        n += 9
    A_full = np.zeros((model.nv, n))
    A_full[:, slices["a"]] = R * f_act
    A_full[:, slices["c"]] = contact_cols * _CONTACT_UNIT
    sc_axis = model.joints["ac"].centre_in_parent - model.joints["sc"].centre_in_child
    sc_axis = sc_axis / np.linalg.norm(sc_axis)
    if "lig" in slices:
        A_full[0:3, slices["lig"]] = sc_axis[:, None]
    if "r" in slices:
        A_full[0:9, slices["r"]] = np.eye(9)
    b_full = tau_req - R @ f_pas - tau_ext

    # kept rows
    basis = np.linalg.svd(np.eye(3) - np.outer(sc_axis, sc_axis))[0][:, :2].T  # 2 directions ⟂ the axis
    sel, names = [], []
    if o.sc_axial == "free":
        sel.append(np.hstack([basis, np.zeros((2, model.nv - 3))]))
        names += ["sc_perp1", "sc_perp2"]
    else:
        sel.append(np.eye(model.nv)[0:3])
        names += list(JOINT_ROWS[0:3])
    sel.append(np.eye(model.nv)[3:9])
    names += list(JOINT_ROWS[3:9])
    if o.balance_elbow:
        sel.append(np.eye(model.nv)[9:10])
        names.append("elbow_flexion")
    S = np.vstack(sel)
    A_eq, b_eq = S @ A_full, S @ b_full
    b_load = -S @ tau_ext

    # reactions: force of the distal subtree on the proximal bone = Σ external forces on the subtree
    owner_forces = _muscle_subtree_forces(paths, m)
    g = np.asarray(model.gravity)
    reactions, load_force = {}, {}
    for joint, (child, _bone) in _REACTIONS.items():
        G = np.zeros((3, n))
        G[:, slices["a"]] = owner_forces[joint] * f_act
        jid = model.pin_spherical.getJointId(joint)
        load_force[joint] = sum((f for body, _p, f, _c in forces if body >= child), np.zeros(3))
        F0 = owner_forces[joint] @ f_pas - data.oMi[jid].rotation @ data.f[jid].linear + load_force[joint]
        # (the RNEA term is Σ m (g − a_com) of the subtree)
        if child <= BODIES.index("scapula"):
            G[:, slices["c"]] = contact_dirs.T * _CONTACT_UNIT
        reactions[joint] = (F0, G)
    rot = {b: data.oMf[model.frame_ids[b]].rotation.copy() for b in ("thorax", "clavicle", "scapula")}
    glen_axis = rot["scapula"] @ glenoid_axes()[:, 0]

    # bounds
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    lb[slices["a"]], ub[slices["a"]] = 0.0, 1.0
    lb[slices["c"]] = 0.0
    ub[slices["c"]] = np.where(allowed, np.inf, 0.0)
    if "lig" in slices:
        lb[slices["lig"]], ub[slices["lig"]] = -o.sc_ligament_limit, o.sc_ligament_limit

    # cone
    cone = glenoid_cone(o.gh_stability, rot["scapula"], o.cone_facets)
    if cone is not None:
        F0, G = reactions["gh"]
        C, u = cone.rows @ G, -cone.rows @ F0
        lo = np.full(len(u), -np.inf)
        u_load = -cone.rows @ load_force["gh"]
    else:
        C, u, lo, u_load = np.zeros((0, n)), np.zeros(0), np.zeros(0), np.zeros(0)

    # objective
    p = hill_parameters(model)
    w = _weights(model, o.weights)
    H, gvec = np.zeros((n, n)), np.zeros(n)
    ia = np.arange(m)
    if o.criterion in ("stress2", "volume_stress2"):
        scale = 1.0 / (p.pcsa * _MPA)
        if o.criterion == "volume_stress2":
            scale = scale * fibre_state(model, paths.lengths, o.passive).active_length / p.optimal_fiber_length
        H[ia, ia] = 2 * w * (f_act * scale) ** 2
        gvec[ia] = 2 * w * f_act * f_pas * scale**2
    elif o.criterion == "activation2":
        H[ia, ia] = 2 * w
    H[ia, ia] += 2 * _REG_A
    ic = np.arange(m, m + 2)
    H[ic, ic] = 2 * _REG_C
    if "r" in slices:
        ir = np.arange(slices["r"].start, slices["r"].stop)
        H[ir, ir] = 2 * o.reserve_weight
    if "lig" in slices:
        H[slices["lig"], slices["lig"]] = 2 * _REG_C
    lp_cost = lp_ub = None
    if o.criterion in LP_CRITERIA:
        stress = f_act / (p.pcsa * _MPA)
        lp_cost = np.zeros(n)
        if o.criterion == "stress1":
            lp_cost[ia] = w * stress
        else:  # minmax: one more variable t, rows w (stress a + pass) − t ≤ 0
            lp_ub = (np.hstack([np.diag(w * stress), np.zeros((m, n - m)), -np.ones((m, 1))]),
                     -w * f_pas / (p.pcsa * _MPA))
    qp = QPProblem.build(H, gvec, A=A_eq, b=b_eq, C=C, l=lo, u=u, lb=lb, ub=ub)
    return StaticProblem(o, qp, tuple(names), m, slices, f_act, f_pas, A_full, b_full, sc_axis, reactions, rot,
                         glen_axis, float(model.body_mass * np.linalg.norm(g)), lp_cost, lp_ub, b_load, u_load, S,
                         None if cone is None else cone.rows, paths)


def _muscle_subtree_forces(paths: MusclePaths, m: int) -> dict[str, np.ndarray]:
    """Per joint, (3, m): the force a muscle of unit tension exerts on the subtree distal to the joint."""
    _P, f, body, owner, _rate = point_forces(paths)
    out = {}
    for joint, (child, _b) in _REACTIONS.items():
        mask = body >= child
        per = np.zeros((m, 3))
        np.add.at(per, owner[mask], f[mask])
        out[joint] = -per.T
    return out


def _status_and_x(problem: StaticProblem, solver: str, **solver_options: Any) -> tuple[QPResult, np.ndarray]:
    o = problem.options
    if o.criterion in LP_CRITERIA:
        qp = problem.qp
        n = qp.n
        if o.criterion == "minmax":
            c = np.zeros(n + 1)
            c[-1] = 1.0
            A_eq = np.hstack([qp.A, np.zeros((qp.n_eq, 1))])
            A_ub, b_ub = problem.lp_ub
            if qp.n_in:
                A_ub = np.vstack([A_ub, np.hstack([qp.C, np.zeros((qp.n_in, 1))])])
                b_ub = np.concatenate([b_ub, qp.u])
            bounds = (np.append(qp.lb, 0.0), np.append(qp.ub, np.inf))
            res = solve_lp(c, A_eq, qp.b, A_ub, b_ub, bounds)
            return res, res.x[:n]
        A_ub = qp.C if qp.n_in else None
        b_ub = qp.u if qp.n_in else None
        res = solve_lp(problem.lp_cost, qp.A, qp.b, A_ub, b_ub, (qp.lb, qp.ub))
        return res, res.x
    if solver == "proxqp":
        for key, value in PROXQP_DEFAULTS.items():
            solver_options.setdefault(key, value)
    res = solve_qp(problem.qp, solver, **solver_options)
    return res, res.x


def solve_problem(model: Model, problem: StaticProblem, *, solver: str = "proxqp", diagnose: bool = True,
                  **solver_options: Any) -> StaticSolution:
    """Solve a built problem and compute every output (reactions, residuals, diagnosis if infeasible)."""
    t0 = time.perf_counter()
    res, x = _status_and_x(problem, solver, **solver_options)
    elapsed = time.perf_counter() - t0
    return _solution(model, problem, res, x, elapsed, diagnose)


def _solution(model: Model, problem: StaticProblem, res: QPResult, x: np.ndarray, elapsed: float,
              diagnose: bool) -> StaticSolution:
    sl = problem.slices
    status = res.status
    x = np.where(np.isfinite(x), x, 0.0)
    a = np.clip(x[sl["a"]], 0.0, 1.0)
    c = np.maximum(x[sl["c"]], 0.0) * _CONTACT_UNIT
    forces = problem.f_act * a + problem.f_pas
    qp = problem.qp
    residual = float(np.max(np.abs(qp.A @ x - qp.b))) if qp.n_eq else 0.0
    full = problem.A_full @ x - problem.b_full
    sc_axial = float(-problem.sc_axis @ full[0:3])
    if status == "optimal" and residual > 1e-6:
        status = "max_iter"
    reactions = {}
    for joint, (F0, G) in problem.reactions.items():
        F = F0 + G @ x
        bone = _REACTIONS[joint][1]
        reactions[joint] = {"thorax": F, "bone": problem.bone_rotations[bone].T @ F}
    F_gh = reactions["gh"]["thorax"]
    mag = float(np.linalg.norm(F_gh))
    angle = float(np.degrees(np.arccos(np.clip(-F_gh @ problem.glenoid_axis / mag, -1, 1)))) if mag > 0 else 0.0
    infeasible_axes: tuple[str, ...] = ()
    max_scale = None
    message = ""
    if status != "optimal" and diagnose:
        infeasible_axes, max_scale, message = _diagnose(model, problem)
        if infeasible_axes:
            status = "infeasible"
        elif status == "infeasible":  # the LP balances every row: the QP solver's certificate was wrong
            status, message = "error", f"{res.solver} reported infeasible but an LP balances every row; try solver='daqp'"
    reserves = x[sl["r"]] if "r" in sl else np.zeros(0)
    # qpsolvers back-ends and the LPs give no objective for a failed solve: evaluate it at x
    objective = float(res.objective) if np.isfinite(res.objective) else float(problem.qp.objective(x))
    return StaticSolution(status, a, forces, c, reactions, mag / problem.body_weight, angle, residual, sc_axial,
                          reserves, objective, elapsed, int(res.iterations), model.muscle_names,
                          infeasible_axes, max_scale, message)


def _diagnose(model: Model, problem: StaticProblem) -> tuple[tuple[str, ...], float | None, str]:
    """Which kept rows cannot be balanced (min Σ|reserve| LP) and the largest feasible load scale."""
    qp = problem.qp
    n, k = qp.n, qp.n_eq
    # variables [x, r+, r-]: A x + r+ − r- = b, minimise Σ (r+ + r-)
    c = np.concatenate([np.zeros(n), np.ones(2 * k)])
    A_eq = np.hstack([qp.A, np.eye(k), -np.eye(k)])
    A_ub = np.hstack([qp.C, np.zeros((qp.n_in, 2 * k))]) if qp.n_in else None
    b_ub = qp.u if qp.n_in else None
    bounds = (np.concatenate([qp.lb, np.zeros(2 * k)]), np.concatenate([qp.ub, np.full(2 * k, np.inf)]))
    res = solve_lp(c, A_eq, qp.b, A_ub, b_ub, bounds)
    axes: tuple[str, ...] = ()
    if res.status == "optimal":
        need = res.x[n:n + k] + res.x[n + k:]
        axes = tuple(name for name, v in zip(problem.row_names, need) if v > 1e-6)
    scale = _largest_load_scale(problem)
    msg = f"cannot balance {', '.join(axes)}" if axes else ""
    if scale is not None and axes:
        msg += f"; the largest feasible scale of the given loads is {scale:.3g}" if scale > 0 else \
            "; the pose cannot be held even without the external loads"
    return axes, scale, msg


def _largest_load_scale(problem: StaticProblem) -> float | None:
    """Largest s ≥ 0 such that the loads scaled by s can be balanced (an LP in (x, s)); None if no loads."""
    qp = problem.qp
    if problem.b_load is None or not np.any(problem.b_load) and not np.any(problem.u_load):
        return None
    b0 = qp.b - problem.b_load
    A_eq = np.hstack([qp.A, -problem.b_load[:, None]])
    A_ub = b_ub = None
    if qp.n_in:
        u0 = qp.u - problem.u_load
        A_ub, b_ub = np.hstack([qp.C, -problem.u_load[:, None]]), u0
    c = np.zeros(qp.n + 1)
    c[-1] = -1.0
    bounds = (np.append(qp.lb, 0.0), np.append(qp.ub, 1e6))
    res = solve_lp(c, A_eq, b0, A_ub, b_ub, bounds)
    if res.status != "optimal":
        return 0.0
    return float(res.x[-1])


def solve(model: Model, posture: Posture, loads: Sequence[Load] = (), *, criterion: str = "stress2",
          gh_stability: str | bool = "kian2019", solver: str = "proxqp", velocity: np.ndarray | None = None,
          acceleration: np.ndarray | None = None, **options: Any) -> StaticSolution:
    """Solve the static optimization at one posture.

    Args:
        model: the shoulder model.
        posture: the pose.
        loads: external loads (:class:`~shoulder_pin.loads.HandLoad`, ``PointForce``, ``Wrench``).
        criterion: one of :data:`CRITERIA`.
        gh_stability: a cone name of :data:`shoulder_pin.glenoid.GH_CONES`, ``True`` (= "kian2019") or
            ``False`` (= "none").
        solver: "proxqp" (default) or any installed qpsolvers solver.
        velocity, acceleration: (11,) generalized velocity and acceleration for inertial torques.
        **options: further :class:`StaticsOptions` fields (weights, sc_axial, reserves, …).
    """
    solver_options = {k: options.pop(k) for k in list(options) if k not in StaticsOptions.__dataclass_fields__}
    opts = StaticsOptions(criterion=criterion, gh_stability=gh_stability, **options)
    problem = build_problem(model, posture, loads, opts, velocity=velocity, acceleration=acceleration)
    return solve_problem(model, problem, solver=solver, **solver_options)

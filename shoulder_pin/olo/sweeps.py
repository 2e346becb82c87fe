"""Optimal load orientation (paper 000, section 2.3): sweeps, OLO per muscle, clusters, training.

The load is a pure force of magnitude m·g at the elbow centre (landmark ``centelbow``, the midpoint of
the epicondyles) in the plane normal to the humerus long axis. Orientation φ [deg] is measured in the
humerus frame from the reference direction ``e_ref`` — the humerus body X axis (anterior when the arm
hangs) projected on that plane — right-handed about the long axis ``u`` (GH centre → elbow centre):
``d(φ) = cos φ · e_ref + sin φ · (u × e_ref)``. So φ = 0 pushes the elbow forward, φ = 90° (for this
right arm) medially when the arm hangs.

At one posture only the right-hand sides change with φ and m (``b`` of the moment balance, ``u`` of the
glenoid cone): one ProxSuite problem is set up per posture and warm-started along φ, and every muscle's
activation comes out of the same solves.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoulder_pin.errors import LoadError, OptionError
from shoulder_pin.model.data import ShoulderData
from shoulder_pin.model.frozen import BODIES, Model
from shoulder_pin.muscles.hill import hill_parameters
from shoulder_pin.olo.curves import (
    OLOResult,
    circular_mean_and_spread_rows,
    circular_regression,
    optimal_load_orientation_curve,
    optimal_load_orientation_many,
)
from shoulder_pin.posture.pose import Posture, forward_kinematics
from shoulder_pin.solvers import ProxQPSolver, QPProblem, solve_qp
from shoulder_pin.solvers.active_set import (
    ActiveSetWorkspace,
    active_set_from_multipliers,
    solve_active_set_iterating,
    sweep_right_hand_sides,
)
from shoulder_pin.statics import PROXQP_DEFAULTS, StaticsOptions, build_problem, solve
from shoulder_pin.statics.loads import PointForce, generalized_force
from shoulder_pin.statics.solution import fallback_solvers, in_equilibrium

__all__ = [
    "DEFAULT_MASSES",
    "OLOCluster",
    "OrientationSweep",
    "TrainingComparison",
    "curve_olo",
    "curve_olo_many",
    "group_activation",
    "load_directions",
    "load_frame",
    "olo_cluster",
    "optimal_load_orientation",
    "orientation_sweep",
    "orientations",
    "sweep_many",
    "sweeps_of_problem",
    "training_comparison",
]

#: active-set changes one orientation may make before the sweep falls back to ProxSuite
_WALK_MAX_CHANGES = 12

#: paper 000: load magnitudes 0.5, 1.0, …, 6.0 kg
DEFAULT_MASSES = tuple(np.round(np.arange(0.5, 6.01, 0.5), 2))


@dataclass(frozen=True, eq=False)
class OrientationSweep:
    """All muscles' activations for a load of ``mass_kg`` at every orientation ``phi_deg`` at one posture."""

    phi_deg: np.ndarray  # (k,)
    activations: np.ndarray  # (k, m)
    status: tuple[str, ...]  # per orientation
    mass_kg: float
    directions: np.ndarray  # (k, 3) unit load directions, thorax frame
    elbow_point: np.ndarray  # (3,) where the load acts, thorax frame [m]
    long_axis: np.ndarray  # (3,) u, thorax frame
    reference: np.ndarray  # (3,) e_ref (φ = 0), thorax frame
    max_residual: float  # [N·m]
    muscle_names: tuple[str, ...]

    def curve(self, model: Model, muscle: str) -> np.ndarray:
        """Activation against φ of a muscle or group alias (group: PCSA-weighted mean activation)."""
        return group_activation(model, self.activations, muscle)


def group_activation(model: Model, activations: np.ndarray, muscle: str) -> np.ndarray:
    """Activation of a muscle, or the PCSA-weighted mean of a group alias (e.g. SUPR), along the last axis."""
    idx = list(model.muscle_group(muscle))
    if len(idx) == 1:
        return activations[..., idx[0]]
    w = hill_parameters(model).pcsa[idx]
    return activations[..., idx] @ (w / w.sum())


def load_frame(model: Model, posture: Posture | None, data: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(elbow point, long axis u, reference e_ref), thorax frame, of the OLO load at this posture
    (or of Pinocchio ``data`` whose frame placements are already computed)."""
    if data is None:
        if posture is None:
            raise OptionError("load_frame: give a posture, or Pinocchio data whose frame placements are computed")
        data = forward_kinematics(model, posture)
    elbow = data.oMf[model.frame_ids["centelbow"]].translation.copy()
    M_h = data.oMf[model.frame_ids["humerus"]]
    u = elbow - M_h.translation
    u /= np.linalg.norm(u)
    x_h = M_h.rotation[:, 0]
    e_ref = x_h - (x_h @ u) * u
    e_ref /= np.linalg.norm(e_ref)
    return elbow, u, e_ref


def load_directions(u: np.ndarray, e_ref: np.ndarray, phi_deg: np.ndarray) -> np.ndarray:
    """Unit load directions d(φ) = cos φ e_ref + sin φ (u × e_ref) (thorax frame) for φ [deg]."""
    phi = np.radians(phi_deg)[:, None]
    return np.cos(phi) * e_ref + np.sin(phi) * np.cross(u, e_ref)


#: heaviest load of an orientation sweep [kg]: far beyond any shoulder (every pose is infeasible long
#: before), and small enough that m·g times the moment arms stays a finite, well-scaled right-hand side
MAX_SWEEP_MASS_KG = 1e6


def sweep_many(model: Model, posture: Posture, masses: Sequence[float] | np.ndarray, *, step_deg: float = 1.0,
               phi_deg: Sequence[float] | None = None, paths: Any = None, data: ShoulderData | None = None,
               **options: Any) -> list[OrientationSweep]:
    """Orientation sweeps at one posture for several load magnitudes, sharing one QP set-up.

    ``phi_deg`` gives explicit orientations [deg] instead of the full circle at ``step_deg`` (e.g. a
    local refinement); OLO detection needs a full, evenly spaced circle. ``paths``: the posture's
    already computed :class:`~shoulder_pin.paths.assemble.MusclePaths` (accepted for compatibility; the
    compiled fill computes them). ``data``: where to compute (default: the calling thread's
    :class:`~shoulder_pin.model.data.ShoulderData`).
    """
    try:
        masses = [float(m) for m in masses]
    except (TypeError, ValueError):
        raise LoadError(f"masses: numbers of kg, got {masses!r}") from None
    if not all(np.isfinite(m) and 0 <= m <= MAX_SWEEP_MASS_KG for m in masses):
        raise LoadError(f"masses must be finite, ≥ 0 and ≤ {MAX_SWEEP_MASS_KG:g} kg, got {masses}")
    opts = StaticsOptions(**options)
    problem = build_problem(model, posture, (), opts, data=data)
    elbow, u, e_ref = load_frame(model, posture, forward_kinematics(model, posture, data))
    db, du = _load_sensitivity(model, posture, problem, elbow, data)
    phi = orientations(step_deg, phi_deg)
    return sweeps_of_problem(model, problem.qp, db, du, problem.slices["a"], masses, phi, (elbow, u, e_ref))


def orientations(step_deg: float = 1.0, phi_deg: Sequence[float] | None = None) -> np.ndarray:
    """Load orientations [deg]: ``phi_deg`` (mod 360) or the full circle at ``step_deg`` (must divide 360)."""
    if phi_deg is None:
        if not (np.isfinite(step_deg) and 0 < step_deg <= 90 and abs(360.0 / step_deg - round(360.0 / step_deg)) < 1e-9):
            raise OptionError(f"step_deg must divide 360 and lie in (0, 90], got {step_deg}")
        return np.arange(0.0, 360.0, step_deg)
    phi = np.asarray(phi_deg, dtype=float) % 360.0
    if not np.all(np.isfinite(phi)):
        raise OptionError("phi_deg must be finite")
    return phi


def sweeps_of_problem(model: Model, qp: QPProblem, db: np.ndarray, du: np.ndarray, activations: slice,
                      masses: Sequence[float] | np.ndarray, phi_deg: np.ndarray, frame: tuple[np.ndarray, np.ndarray, np.ndarray],
                      active_set: tuple[np.ndarray, np.ndarray] | None = None) -> list[OrientationSweep]:
    """Orientation sweeps of an unloaded pose QP ``qp`` whose ``b`` and ``u`` change by ``db f``, ``du f``
    for an elbow force ``f`` [N, thorax]; ``frame`` = (elbow point, long axis u, reference e_ref).

    ``active_set`` (``fixed`` (n,) int8, ``active`` (n_in,) bool), e.g. a control tick's, is a first guess
    for the walk (every point is checked against the KKT conditions whatever the guess).
    """
    elbow, u, e_ref = frame
    dirs = load_directions(u, e_ref, phi_deg)
    g = float(np.linalg.norm(model.gravity))
    sweeper = _RhsSweep(qp, db, du)
    if active_set is not None and sweeper.walk:
        np.copyto(sweeper.ws.fixed, active_set[0])
        np.copyto(sweeper.ws.active, active_set[1])
        sweeper.ws.factor_state[0] = 0
        sweeper.have_active_set = True
    out = []
    for mass in masses:
        X, status, worst = sweeper.solve(mass * g * dirs)
        acts = np.clip(X[:, activations], 0.0, 1.0)
        out.append(OrientationSweep(phi_deg, acts, tuple(status), mass, dirs, elbow, u, e_ref, worst, model.muscle_names))
    return out


def _load_sensitivity(model: Model, posture: Posture, problem: Any, elbow: np.ndarray,
                      data: ShoulderData | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(db, du)``: rates of the QP's ``b`` (kept rows) and ``u`` (cone rows) per elbow force [N, thorax]."""
    pdata = forward_kinematics(model, posture, data)
    body = BODIES.index("humerus")
    Jt = np.column_stack([generalized_force(model, pdata, body, elbow, e, np.zeros(3)) for e in np.eye(3)])
    db = -problem.row_selection @ Jt  # (k_eq, 3)
    du = -problem.cone_rows if problem.cone_rows is not None else np.zeros((0, 3))
    return db, du


class _RhsSweep:
    """One pose's QP for many loads ``b = b0 + db f``, ``u = u0 + du f``: the active-set walk of
    :func:`shoulder_pin.solvers.active_set.sweep_right_hand_sides` (each point from the previous point's
    active set, checked against every KKT condition), a cold ProxSuite solve where it fails."""

    def __init__(self, qp: QPProblem, db: np.ndarray, du: np.ndarray):
        self.qp, self.db, self.du = qp, np.ascontiguousarray(db), np.ascontiguousarray(du)
        self.h = np.ascontiguousarray(np.diagonal(qp.H))
        self.walk = bool(np.all(qp.H == np.diag(self.h))) and bool(np.all(np.isneginf(qp.l)))
        self.ws = ActiveSetWorkspace(qp.n, qp.n_eq, qp.n_in)
        self.solver: ProxQPSolver | None = None  # set up on the first fallback
        self.have_active_set = False
        self.n_points = self.n_fallbacks = 0

    def _proxsuite(self, f: np.ndarray) -> tuple[np.ndarray, str]:
        """The point the walk gave up on: ProxSuite cold (reproducible run to run), its answer re-solved
        exactly on the active set of its multipliers; the installed fallback solvers when that fails (a cold
        ProxSuite "optimal" was seen 2e-4 off the optimum in activations at a sweep point). Never "optimal"
        unless an exact active-set solve passed the KKT check or the answer is finite and in equilibrium."""
        qp = self.qp
        if self.solver is None:
            self.solver = ProxQPSolver(qp.n, qp.n_eq, qp.n_in, **PROXQP_DEFAULTS)
            self.solver.setup(qp)
        b, u = qp.b + self.db @ f, qp.u + self.du @ f
        self.solver.update(b=b, u=u)
        self.n_fallbacks += 1
        res = self.solver.solve(warm_start=False)
        candidates = [res]
        x, status = np.asarray(res.x), res.status
        for attempt in range(1 + len(fallback_solvers())):
            if attempt > 0:  # ProxSuite's answer failed the exact check: the next installed solver
                try:
                    res = solve_qp(qp.replace(b=b, u=u), fallback_solvers()[attempt - 1])
                except Exception:  # a back-end that refuses the problem  # noqa: BLE001
                    continue
                candidates.append(res)
            if res.status != "optimal" or not np.isfinite(res.x).all():
                continue
            exact = self._exact_on_active_set(res, b, u)
            if exact is not None:
                return exact, "optimal"
        self.have_active_set = False
        # no exact solve: an answer is kept as optimal only if it is finite and in equilibrium
        for res in candidates:
            if res.status == "optimal" and in_equilibrium(qp, res.x, b):
                return np.asarray(res.x), "optimal"
        return np.where(np.isfinite(x), x, 0.0), status if status != "optimal" else "error"

    def _exact_on_active_set(self, res: Any, b: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        """The exact solution on the active set of ``res``'s multipliers (the walk's next start), or None."""
        qp, ws = self.qp, self.ws
        if not self.walk or not (np.isfinite(res.z).all() and np.isfinite(res.z_box).all()):
            return None
        active_set_from_multipliers(np.asarray(res.z), np.asarray(res.z_box), qp.lb, qp.ub, PROXQP_DEFAULTS["eps_abs"],
                                    ws.fixed, ws.active)
        ws.factor_state[0] = 0
        x = np.zeros(qp.n)
        ok = solve_active_set_iterating(self.h, qp.g, qp.A, b, qp.C, u, qp.lb, qp.ub, ws.fixed, ws.active,
                                        PROXQP_DEFAULTS["eps_abs"], _WALK_MAX_CHANGES, x, ws.lam, ws.z, ws.z_box,
                                        ws.rows, ws.W, ws.S, ws.r, ws.factor_state) >= 0
        ws.factor_state[0] = 0
        self.have_active_set = ok
        return x if ok else None

    def solve(self, F: np.ndarray) -> tuple[np.ndarray, list[str], float]:
        """Solutions (K, n), statuses and the largest equality residual [N·m] for the loads ``F`` (K, 3)."""
        qp, ws = self.qp, self.ws
        K = len(F)
        F = np.ascontiguousarray(F, dtype=float)
        X = np.zeros((K, qp.n))
        status = ["optimal"] * K
        k = 0
        while k < K:
            if self.walk and self.have_active_set:
                k = sweep_right_hand_sides(self.h, qp.g, qp.A, qp.b, self.db, qp.C, qp.u, self.du, qp.lb, qp.ub, F, k,
                                           ws.fixed, ws.active, PROXQP_DEFAULTS["eps_abs"], _WALK_MAX_CHANGES, X, ws.b,
                                           ws.u, ws.lam, ws.z, ws.z_box, ws.rows, ws.W, ws.S, ws.r, ws.factor_state)
                if k == K:
                    break
            X[k], status[k] = self._proxsuite(F[k])
            k += 1
        self.n_points += K
        ok = np.array([s == "optimal" for s in status])
        worst = 0.0
        if ok.any() and qp.n_eq:
            worst = float(np.max(np.abs(X[ok] @ qp.A.T - (qp.b + F[ok] @ self.db.T))))
        return X, status, worst


def orientation_sweep(model: Model, posture: Posture, mass_kg: float, step_deg: float = 1.0, *,
                      data: ShoulderData | None = None, **options: Any) -> OrientationSweep:
    """All muscles' activations for a load of ``mass_kg``·g at the elbow, φ over [0°, 360°)."""
    return sweep_many(model, posture, [mass_kg], step_deg=step_deg, data=data, **options)[0]


def _default_span(phi_deg: np.ndarray, thresholds: dict[str, Any]) -> dict[str, Any]:
    if "span" not in thresholds:
        step = float(phi_deg[1] - phi_deg[0]) if len(phi_deg) > 1 else 360.0
        n = max(1, round(15.0 / step))
        thresholds["span"] = min(n if n % 2 else n + 1, len(phi_deg) if len(phi_deg) % 2 else len(phi_deg) - 1)
    return thresholds


def curve_olo(phi_deg: np.ndarray, curve: np.ndarray, **thresholds: Any) -> OLOResult:
    """OLO of one curve. The paper's moving average spans 15 samples of a 1° sweep: the default span is
    kept at 15° of arc for other steps (the nearest odd number of samples, at least 1)."""
    return optimal_load_orientation_curve(phi_deg, curve, **_default_span(phi_deg, thresholds))


def curve_olo_many(phi_deg: np.ndarray, curves: np.ndarray, **thresholds: Any) -> np.ndarray:
    """:func:`curve_olo` of every curve along the last axis of ``curves`` (…, n): an object array (…) of
    :class:`OLOResult`, each equal to the one-curve call's (smoothed in one pass)."""
    curves = np.asarray(curves, dtype=float)
    flat = optimal_load_orientation_many(phi_deg, curves, **_default_span(phi_deg, thresholds))
    out = np.empty(len(flat), dtype=object)
    out[:] = flat
    return out.reshape(curves.shape[:-1])


def optimal_load_orientation(sweep: OrientationSweep, muscle: str, model: Model | None = None, **thresholds: Any) -> OLOResult:
    """The OLO of ``muscle`` from a sweep (moving average 15 samples, ≥ 90 % interval, max ≥ 0.02).

    ``thresholds``: ``span``, ``ratio``, ``min_activation``, ``insensitive_span_deg`` (the paper's defaults;
    see :func:`curve_olo` for the span of coarser sweeps).
    """
    if model is None:
        if muscle not in sweep.muscle_names:
            raise OptionError(f"pass the model to resolve the alias {muscle!r}")
        curve = sweep.activations[:, sweep.muscle_names.index(muscle)]
    else:
        curve = sweep.curve(model, muscle)
    return curve_olo(sweep.phi_deg, curve, **thresholds)


def _direction_at(sweep: OrientationSweep, phi_deg: float) -> np.ndarray:
    return load_directions(sweep.long_axis, sweep.reference, np.array([phi_deg]))[0]


@dataclass(frozen=True)
class OLOCluster:
    """Per posture the OLO over magnitudes, its spread, a regression along the trajectory, 3-D arrows."""

    muscle: str
    x: np.ndarray  # trajectory parameter (e.g. elevation [deg]) per posture
    per_load_olo_deg: np.ndarray  # (n_postures, n_masses), NaN where invalid
    mean_olo_deg: np.ndarray  # (n_postures,), NaN where no valid OLO
    spread_deg: np.ndarray
    fitted_olo_deg: np.ndarray  # regression along the trajectory, evaluated at x
    several_regions: np.ndarray  # bool per posture (any magnitude)
    arrows_origin: np.ndarray  # (n_postures, 3) elbow centre, thorax [m]
    arrows_direction: np.ndarray  # (n_postures, 3) unit direction at the mean OLO, thorax (NaN if none)
    masses: tuple[float, ...]


def olo_cluster(model: Model, trajectory: Sequence[Posture], muscle: str, masses: Sequence[float] | np.ndarray = DEFAULT_MASSES,
                *, x: Sequence[float] | np.ndarray | None = None, step_deg: float = 1.0, sweeps: Any = None,
                results: Any = None, **options: Any) -> OLOCluster:
    """OLO of ``muscle`` along a trajectory over load magnitudes (paper 000, Figs. 11–13).

    ``sweeps`` may pass precomputed ``[[OrientationSweep per mass] per posture]`` (as a study does), and
    ``results`` their OLOs (an (n_postures, n_masses) array of :class:`OLOResult`, :func:`curve_olo_many`).
    """
    model.muscle_group(muscle)  # validates the name
    x_arr = np.arange(len(trajectory), dtype=float) if x is None else np.asarray(x, dtype=float)
    n_post, n_mass = len(trajectory), len(masses)
    per = np.full((n_post, n_mass), np.nan)
    several = np.zeros(n_post, bool)
    origins, dirs = np.zeros((n_post, 3)), np.full((n_post, 3), np.nan)
    first_sweeps = []  # each posture's first sweep: its load frame (every load's is the same) orients the arrow
    for i, posture in enumerate(trajectory):
        pose_sweeps = sweeps[i] if sweeps is not None else sweep_many(model, posture, masses, step_deg=step_deg, **options)
        first_sweeps.append(pose_sweeps[0])
        for j, sw in enumerate(pose_sweeps):
            res = results[i, j] if results is not None else optimal_load_orientation(sw, muscle, model)
            if res.valid and res.olo_deg is not None:
                per[i, j] = res.olo_deg
            several[i] |= res.several_regions
        origins[i] = pose_sweeps[0].elbow_point
    means, spreads = circular_mean_and_spread_rows(per)
    for k in np.flatnonzero(np.isfinite(means)).tolist():
        dirs[k] = _direction_at(first_sweeps[k], float(means[k]))
    ok = np.isfinite(means)
    fitted = np.full(len(trajectory), np.nan)
    if ok.sum() >= 2:
        fit = circular_regression(x_arr[ok], means[ok], degree=1)
        fitted = np.array([fit(v) for v in x_arr])
    return OLOCluster(muscle, x_arr, per, means, spreads, fitted, several, origins, dirs, tuple(masses))


@dataclass(frozen=True)
class TrainingComparison:
    """Mean activation per muscle over a trajectory: weight lifting against OLO loading (paper 000, Fig. 14)."""

    mass_kg: float
    muscles: tuple[str, ...]
    weight_lifting: np.ndarray  # (m,)
    olo: np.ndarray  # (m,)
    increase_pct: np.ndarray  # (m,), NaN where weight lifting gives 0
    valid: np.ndarray  # (m,) bool: a valid OLO at every posture

    def as_dict(self, trajectory: dict[str, Any]) -> dict[str, Any]:
        mus = {n: {"weight_lifting": float(w), "olo": float(o),
                   "increase_pct": None if not np.isfinite(p) else float(p), "valid": bool(v)}
               for n, w, o, p, v in zip(self.muscles, self.weight_lifting, self.olo, self.increase_pct, self.valid)}
        inc = self.increase_pct[self.valid & np.isfinite(self.increase_pct)]
        return {"mass_kg": self.mass_kg, "trajectory": trajectory, "muscles": mus,
                "mean_increase_pct": float(np.mean(inc)) if inc.size else None}


def training_comparison(model: Model, trajectory: Sequence[Posture], mass_kg: float, *, step_deg: float = 1.0,
                        muscles: Sequence[str] | None = None, progress: Callable[[int], None] | None = None,
                        sweeps: Sequence[OrientationSweep] | None = None, **options: Any) -> TrainingComparison:
    """Weight lifting (the load vertical, downward, at the elbow) against loading along each muscle's OLO.

    The OLO activation of a muscle at a posture is its activation at the OLO orientation of that posture
    (the sample nearest the OLO); where the OLO is invalid, the orientation of its largest activation.
    """
    names = tuple(muscles) if muscles is not None else model.muscle_names
    wl = np.zeros((len(trajectory), len(names)))
    ol = np.zeros_like(wl)
    valid = np.ones(len(names), bool)
    down = np.asarray(model.gravity) / np.linalg.norm(model.gravity)
    for i, posture in enumerate(trajectory):
        sw = sweeps[i] if sweeps is not None else orientation_sweep(model, posture, mass_kg, step_deg, **options)
        # weight lifting: a free weight pulls straight down, also along the humerus: solve it as is
        local = model.landmark_location("centelbow")[1]
        wl_sol = solve(model, posture, [PointForce(("humerus", local), mass_kg * np.linalg.norm(model.gravity) * down)],
                       **options)
        for j, name in enumerate(names):
            curve = sw.curve(model, name)
            wl[i, j] = group_activation(model, wl_sol.activations, name)
            res = curve_olo(sw.phi_deg, curve)
            if res.valid and res.olo_deg is not None:
                k = int(np.argmin(np.abs(((sw.phi_deg - res.olo_deg) + 180.0) % 360.0 - 180.0)))
            else:
                valid[j] = False
                k = int(np.argmax(curve))
            ol[i, j] = curve[k]
        if progress is not None:
            progress(i + 1)
    wl_mean, ol_mean = wl.mean(axis=0), ol.mean(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inc = np.where(wl_mean > 1e-9, 100.0 * (ol_mean - wl_mean) / wl_mean, np.nan)
    return TrainingComparison(float(mass_kg), names, wl_mean, ol_mean, inc, valid)

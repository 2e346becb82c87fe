"""A controller-facing solver: one call per control tick, results in preallocated arrays.

:class:`RealtimeSolver` keeps one ProxSuite problem, one :class:`shoulder_pin.realtime_problem.RealtimeProblem`
(the pose QP filled in place by the compiled kernels) and its output buffers for its whole life,
warm-starts each tick from the previous one, caps the solver's iterations, and never raises on bad
input from a sensor: a NaN, a non-rotation or an out-of-range angle sets ``status = "bad_input"`` with
a message and leaves the previous tick's warm start intact.

The fastest input is the spherical Pinocchio configuration ``q`` (14,): three unit quaternions
(x, y, z, w; SC, AC, GH), elbow flexion and pronation–supination [rad]. Rotation matrices, quaternions
and ISB angles are converted through :class:`shoulder_pin.Posture` first (tens of µs more).

:func:`solve_batch` solves many independent poses in worker processes (results identical to serial).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shoulder_pin.errors import ShoulderPinError
from shoulder_pin.kernels.arms import add_generalized_force
from shoulder_pin.loads import Load
from shoulder_pin.model import BODIES, Model
from shoulder_pin.olo import (
    curve_olo,
    group_activation,
    load_directions,
    load_frame,
    orientations,
    sweeps_of_problem,
)
from shoulder_pin.parallel import chunk_size, model_pool, worker_model
from shoulder_pin.posture import (
    Posture,
    posture_from_isb,
    posture_from_q,
    posture_from_revolute,
    posture_from_rotations,
)
from shoulder_pin.realtime_problem import RealtimeProblem
from shoulder_pin.rotations import ORTHONORMAL_TOL
from shoulder_pin.solvers import ProxQPSolver, QPProblem
from shoulder_pin.solvers.active_set import (
    active_set_from_multipliers,
    solve_active_set_iterating,
)
from shoulder_pin.statics import LP_CRITERIA, PROXQP_DEFAULTS, StaticsOptions, solve

__all__ = ["ACTIVE_SET_MAX_CHANGES", "ACTIVE_SET_TOL", "RealtimeResult", "RealtimeSolver", "solve_batch"]

_HUMERUS, _SCAPULA = BODIES.index("humerus"), BODIES.index("scapula")

#: KKT tolerance of the active-set warm start (rows in N·m, multipliers in their units), as ProxSuite's eps_abs
ACTIVE_SET_TOL = 1e-9
#: active-set changes a tick may make before it hands the QP to ProxSuite
ACTIVE_SET_MAX_CHANGES = 8


@dataclass
class RealtimeResult:
    """Buffers filled in place by every :meth:`RealtimeSolver.solve` (arrays keep their identity).

    ``activations`` (m,) in [0, 1]; ``forces`` (m,) [N]; ``gh_force`` (3,) force of the humerus on the
    scapula, thorax frame [N]; ``residual`` max |equilibrium error| [N·m]; ``status`` "optimal",
    "max_iter" (the iteration cap was hit), "infeasible", "error" or "bad_input".
    """

    activations: np.ndarray
    forces: np.ndarray
    gh_force: np.ndarray  # thorax frame [N]
    status: str = "not_solved"
    message: str = ""
    residual: float = float("nan")
    iterations: int = 0
    solve_time_s: float = 0.0
    tick: int = 0
    qp_method: str = ""  # "active_set" (the previous tick's active set passed the KKT check) or "proxsuite"
    extra: dict[str, Any] = field(default_factory=dict)


class RealtimeSolver:
    """Per-tick static optimization for a control loop (see the module docstring).

    Args:
        model: the shoulder model.
        criterion, gh_stability, **options: as :func:`shoulder_pin.statics.solve` (QP criteria only).
        max_iter: ProxSuite iteration cap per tick; a tick that hits it reports ``status="max_iter"``.
        threads: reserved for a multi-threaded back-end; only 1 is supported.
    """

    def __init__(self, model: Model, *, criterion: str = "stress2", gh_stability: str | bool = "kian2019",
                 max_iter: int = 200, threads: int = 1, **options: Any):
        if threads != 1:
            raise ShoulderPinError(f"threads={threads}: only threads=1 is supported")
        self.model = model
        self.options = StaticsOptions(criterion=criterion, gh_stability=gh_stability, **options)
        if self.options.criterion in LP_CRITERIA:
            raise ShoulderPinError("the real-time solver runs the QP criteria: stress2, volume_stress2, activation2")
        m = model.n_muscles
        self.result = RealtimeResult(np.zeros(m), np.zeros(m), np.zeros(3))
        self.problem = RealtimeProblem(model, self.options)
        pr = self.problem
        self._solver = ProxQPSolver(pr.n, pr.n_eq, pr.n_in, **dict(PROXQP_DEFAULTS, max_iter=int(max_iter)))
        self._set_up = False
        self._x = np.zeros(pr.n)
        self._x_proxsuite = np.zeros(pr.n)
        # active-set warm start (solvers.active_set): the previous tick's active set, tried first
        n, n_eq, n_in = pr.n, pr.n_eq, pr.n_in
        self._use_active_set = bool(np.all(pr.H == np.diag(np.diag(pr.H)))) and bool(np.all(np.isneginf(pr.l)))
        self._fixed, self._active = np.zeros(n, dtype=np.int8), np.zeros(n_in, dtype=np.bool_)
        self._have_active_set = False
        self._h = np.zeros(n)
        self._z_all = np.zeros(n_in + n)
        self._lam, self._rows = np.zeros(n_eq + n_in), np.zeros(n_eq + n_in, dtype=np.int64)
        self._W, self._S, self._r = np.zeros((n_eq + n_in, n)), np.zeros((n_eq + n_in, n_eq + n_in)), np.zeros(n_eq + n_in)
        self._factor_state = np.zeros(1, dtype=np.int64)
        self.n_active_set_ticks = 0
        self._Ax = np.zeros(pr.n_eq)
        self._q = np.zeros(model.pin_spherical.nq)
        self._last_q: np.ndarray | None = None
        lo, hi = (np.array([model.coordinates[c]["range"][k] for c in ("elbow_flexion", "pro_sup")]) for k in (0, 1))
        self._angle_range = (lo - 1e-9, hi + 1e-9)

    def _configuration(self, pose: Any) -> np.ndarray:
        """The validated, normalised configuration (14,) of ``pose`` in a buffer (PostureError if invalid)."""
        m = self.model
        if isinstance(pose, Posture):
            np.copyto(self._q, pose.q)
            return self._q
        if isinstance(pose, np.ndarray) and pose.shape == (14,) and pose.dtype == np.float64:
            q = self._q
            np.copyto(q, pose)
            for k in (0, 4, 8):
                n = math.sqrt(q[k] * q[k] + q[k + 1] * q[k + 1] + q[k + 2] * q[k + 2] + q[k + 3] * q[k + 3])
                if not abs(n - 1.0) <= ORTHONORMAL_TOL:  # also catches NaN
                    raise ShoulderPinError(f"q[{k}:{k + 4}]: quaternion norm {n:.9f}, expected 1 (±{ORTHONORMAL_TOL:g})")
                q[k:k + 4] /= n
            lo, hi = self._angle_range
            for i in (12, 13):
                if not lo[i - 12] <= q[i] <= hi[i - 12]:
                    raise ShoulderPinError(f"q[{i}] = {q[i]!r} rad is outside the model's range "
                                           f"[{lo[i - 12]:.4f}, {hi[i - 12]:.4f}] rad (elbow flexion, pronation)")
            return q
        if isinstance(pose, dict):
            if {"sc", "ac", "gh"} <= set(pose):
                posture = posture_from_rotations(pose["sc"], pose["ac"], pose["gh"], pose.get("elbow_flexion", 0.0),
                                                 pose.get("pro_sup"), model=m, scalar_first=pose.get("scalar_first", False))
            elif {"clavicle", "scapula", "humerus"} <= set(pose):
                posture = posture_from_isb(m, pose["clavicle"], pose["scapula"], pose["humerus"],
                                           pose.get("elbow_flexion", 0.0), pose.get("pro_sup"))
            else:
                raise ShoulderPinError("pose dict needs sc/ac/gh rotations or clavicle/scapula/humerus ISB angles, "
                                       f"got {sorted(pose)}")
            return self._configuration(posture)
        arr = np.asarray(pose, dtype=float)
        if arr.shape == (14,):
            return self._configuration(posture_from_q(arr, m))
        if arr.shape == (11,):
            return self._configuration(posture_from_revolute(arr, m))
        raise ShoulderPinError(f"pose: a Posture, a dict, a spherical q (14,) or revolute q (11,); got shape {arr.shape}")

    def _solve_qp(self) -> tuple[str, int]:
        """The tick's QP: the previous active set if it passes the KKT check, else ProxSuite (see below)."""
        pr = self.problem
        if self._use_active_set:
            np.copyto(self._h, np.diagonal(pr.H))
            if self._have_active_set and self._active_set_solve() >= 0:
                self.n_active_set_ticks += 1
                self.result.qp_method = "active_set"
                return "optimal", 0
        self.result.qp_method = "proxsuite"
        solver = self._solver
        if not self._set_up:
            solver.setup(QPProblem.build(pr.H, pr.g, A=pr.A, b=pr.b, C=pr.C, l=pr.l, u=pr.u, lb=pr.lb, ub=pr.ub))
            self._set_up = True
        else:
            solver.update_trusted(pr.H, pr.g, pr.A, pr.b, pr.C, pr.l, pr.u, pr.lb, pr.ub)
        # ProxSuite's "optimal" is accepted once the active set its multipliers give passes the exact KKT
        # check; if it does not, once more from a cold start (a warm start from a point several ticks old
        # was seen to stop at a cone multiplier of −6e-6, activations 1e-3 off the optimum). A warm solve
        # that does not end optimal was already retried cold inside solve_into.
        status, iterations = solver.solve_into(self._x, warm_start=True, z_out=self._z_all)
        self._have_active_set = False
        if status == "optimal" and self._use_active_set and not self._verified():
            status, its = solver.solve_into(self._x, warm_start=False, z_out=self._z_all)
            iterations += its
            if status == "optimal":
                self._verified()
        return status, iterations

    def _verified(self) -> bool:
        """Take the active set of ProxSuite's multipliers; True (and ``self._x`` exact) if it passes, else
        ``self._x`` stays ProxSuite's solution (the failed active-set solve wrote into it)."""
        pr = self.problem
        np.copyto(self._x_proxsuite, self._x)
        active_set_from_multipliers(self._z_all[:pr.n_in], self._z_all[pr.n_in:], pr.lb, pr.ub, ACTIVE_SET_TOL,
                                    self._fixed, self._active)
        self._have_active_set = self._active_set_solve() >= 0
        if not self._have_active_set:
            np.copyto(self._x, self._x_proxsuite)
        return self._have_active_set

    def _active_set_solve(self) -> int:
        """The KKT system on the current active set, corrected up to ACTIVE_SET_MAX_CHANGES times
        (``self._x`` on success); the number of changes, or −1."""
        pr = self.problem
        self._factor_state[0] = 0  # new matrices every tick
        return solve_active_set_iterating(self._h, pr.g, pr.A, pr.b, pr.C, pr.u, pr.lb, pr.ub, self._fixed, self._active,
                                          ACTIVE_SET_TOL, ACTIVE_SET_MAX_CHANGES, self._x, self._lam,
                                          self._z_all[:pr.n_in], self._z_all[pr.n_in:], self._rows, self._W, self._S,
                                          self._r, self._factor_state)

    def solve(self, pose: Any, loads: Sequence[Load] = ()) -> RealtimeResult:
        """Solve one tick; returns :attr:`result` (same object every tick). Never raises on bad input."""
        r = self.result
        r.tick += 1
        t0 = time.perf_counter()
        pr = self.problem
        try:
            q = self._configuration(pose)
            pr.fill(q, loads)
        except (ShoulderPinError, ValueError, TypeError) as exc:
            r.status, r.message, r.solve_time_s = "bad_input", str(exc), time.perf_counter() - t0
            return r
        status, iterations = self._solve_qp()
        x = self._x
        m = pr.m
        np.clip(x[:m], 0.0, 1.0, out=r.activations)
        np.multiply(pr.ws.f_act, r.activations, out=r.forces)
        r.forces += pr.ws.f_pas
        np.matmul(pr.G_gh, x, out=r.gh_force)
        r.gh_force += pr.F0_gh
        np.matmul(pr.A, x, out=self._Ax)
        self._Ax -= pr.b
        np.abs(self._Ax, out=self._Ax)
        residual = float(self._Ax.max()) if pr.n_eq else 0.0
        if status == "optimal" and residual > 1e-6:
            status = "max_iter"
        r.status, r.residual, r.iterations = status, residual, iterations
        r.message = "" if status == "optimal" else f"ProxSuite status {status} after {iterations} iterations"
        r.solve_time_s = time.perf_counter() - t0
        if self._last_q is None:
            self._last_q = np.zeros_like(q)
        np.copyto(self._last_q, q)
        return r

    def olo(self, muscle: str, mass_kg: float, *, step_deg: float = 1.0) -> dict[str, Any]:
        """Optimal load direction for ``muscle`` at the last solved posture, for a controller to command.

        A coarser ``step_deg`` is faster; the smoothing span stays 15° of arc. Measured against the 1°
        sweep on 66 muscle/posture pairs: 3° steps differ by ≤ 0.09°, 5° by ≤ 0.2°, 10° by ≤ 3°.

        Returns ``{"olo_deg", "valid", "force_thorax" [N], "force_humerus" [N], "point_thorax" [m]}``.
        """
        if self._last_q is None:
            raise ShoulderPinError("solve() a posture first: olo() uses the last solved posture")
        model, pr = self.model, self.problem
        phi = orientations(step_deg)
        if not (np.isfinite(mass_kg) and mass_kg >= 0):
            raise ShoulderPinError(f"mass_kg must be finite and ≥ 0, got {mass_kg}")
        pr.fill(self._last_q, ())  # the unloaded pose QP (the next tick refills it)
        qp = QPProblem.build(pr.H, pr.g, A=pr.A, b=pr.b, C=pr.C, l=pr.l, u=pr.u, lb=pr.lb, ub=pr.ub)
        frame = load_frame(model, None, pr.pinocchio_data())
        elbow = frame[0]
        Jt = np.zeros((model.nv, 3))
        for c in range(3):  # generalized force of a unit elbow force along thorax axis c
            add_generalized_force(pr.joint_R, pr.joint_c, pr.joint_child, pr.forearm_axes, _HUMERUS, elbow,
                                  np.eye(3)[c], np.zeros(3), Jt[:, c])
        db = -pr.S @ Jt
        du = -(pr.cone_local @ pr.R[_SCAPULA].T)  # the glenoid cone rows in the thorax frame
        guess = (self._fixed, self._active) if self._have_active_set else None
        sweep = sweeps_of_problem(model, qp, db, du, pr.slices["a"], [mass_kg], phi, frame, guess)[0]
        res = curve_olo(sweep.phi_deg, group_activation(model, sweep.activations, muscle))
        olo = res.olo_deg
        out: dict[str, Any] = {"olo_deg": olo, "valid": bool(res.valid), "point_thorax": sweep.elbow_point}
        if olo is None:
            out.update(force_thorax=None, force_humerus=None)
            return out
        d = load_directions(sweep.long_axis, sweep.reference, np.array([olo]))[0]
        f = mass_kg * float(np.linalg.norm(model.gravity)) * d
        out.update(force_thorax=f, force_humerus=pr.R[_HUMERUS].T @ f)
        return out


def _worker_solve(args: tuple[np.ndarray, Sequence[Load], dict[str, Any]]) -> Any:
    q, loads, options = args
    model = worker_model()
    return solve(model, posture_from_q(q, model), loads, **options)


def solve_batch(model: Model, postures: Sequence[Posture], loads: Sequence[Load] = (), *, workers: int | None = None,
                **options: Any) -> list[Any]:
    """Solve independent poses in ``workers`` processes (default: the CPU count); same results as serial.

    Each worker loads the model once from the same files; poses travel as Pinocchio configurations.
    """
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n <= 1 or len(postures) < 2:
        return [solve(model, p, loads, **options) for p in postures]
    jobs = [(p.q, tuple(loads), dict(options)) for p in postures]
    with model_pool(model, n) as pool:
        return list(pool.map(_worker_solve, jobs, chunksize=chunk_size(len(jobs), n)))

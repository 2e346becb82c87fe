"""A controller-facing solver: one call per control tick, results in preallocated arrays.

:class:`RealtimeSolver` keeps one ProxSuite problem and its output buffers for its whole life, warm-
starts each tick from the previous one, caps the solver's iterations, and never raises on bad input
from a sensor: a NaN, a non-rotation or an out-of-range angle sets ``status = "bad_input"`` with a
message and leaves the previous tick's warm start intact.

Limits today (measured by ``shoulder-pin bench``): the muscle paths are computed in Python (several ms
per tick), so the end-to-end latency is far above a 1 kHz budget, and the path stage allocates. The
API is the one a compiled path stage will keep.

:func:`solve_batch` solves many independent poses in worker processes (results identical to serial).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from shoulder_pin.errors import ShoulderPinError
from shoulder_pin.loads import Load
from shoulder_pin.model import Model
from shoulder_pin.parallel import chunk_size, model_pool, worker_model
from shoulder_pin.olo import curve_olo, group_activation, load_directions, sweep_many
from shoulder_pin.posture import Posture, posture_from_isb, posture_from_q, posture_from_revolute, posture_from_rotations
from shoulder_pin.solvers import ProxQPSolver
from shoulder_pin.statics import LP_CRITERIA, PROXQP_DEFAULTS, StaticsOptions, _solution, build_problem, solve

__all__ = ["RealtimeResult", "RealtimeSolver", "solve_batch"]


@dataclass
class RealtimeResult:
    """Buffers filled in place by every :meth:`RealtimeSolver.solve` (arrays keep their identity)."""

    activations: np.ndarray
    forces: np.ndarray
    gh_force: np.ndarray  # thorax frame [N]
    status: str = "not_solved"
    message: str = ""
    residual: float = float("nan")
    iterations: int = 0
    solve_time_s: float = 0.0
    tick: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


class RealtimeSolver:
    """Per-tick static optimization for a control loop (see the module docstring).

    Args:
        model: the shoulder model.
        criterion, gh_stability, **options: as :func:`shoulder_pin.statics.solve`.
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
        self._solver: ProxQPSolver | None = None
        self._solver_options = dict(PROXQP_DEFAULTS, max_iter=int(max_iter))
        self._last_posture: Posture | None = None
        self._last_paths: Any = None

    def _posture(self, pose: Any) -> Posture:
        m = self.model
        if isinstance(pose, Posture):
            return pose
        if isinstance(pose, dict):
            if {"sc", "ac", "gh"} <= set(pose):
                return posture_from_rotations(pose["sc"], pose["ac"], pose["gh"], pose.get("elbow_flexion", 0.0),
                                              pose.get("pro_sup"), model=m, scalar_first=pose.get("scalar_first", False))
            if {"clavicle", "scapula", "humerus"} <= set(pose):
                return posture_from_isb(m, pose["clavicle"], pose["scapula"], pose["humerus"],
                                        pose.get("elbow_flexion", 0.0), pose.get("pro_sup"))
            raise ShoulderPinError(f"pose dict needs sc/ac/gh rotations or clavicle/scapula/humerus ISB angles, got {sorted(pose)}")
        arr = np.asarray(pose, dtype=float)
        if arr.shape == (14,):
            return posture_from_q(arr, m)
        if arr.shape == (11,):
            return posture_from_revolute(arr, m)
        raise ShoulderPinError(f"pose: a Posture, a dict, a spherical q (14,) or revolute q (11,); got shape {arr.shape}")

    def solve(self, pose: Any, loads: Sequence[Load] = ()) -> RealtimeResult:
        """Solve one tick; returns :attr:`result` (same object every tick). Never raises on bad input."""
        r = self.result
        r.tick += 1
        t0 = time.perf_counter()
        try:
            posture = self._posture(pose)
            problem = build_problem(self.model, posture, loads, self.options)
        except ShoulderPinError as exc:
            r.status, r.message, r.solve_time_s = "bad_input", str(exc), time.perf_counter() - t0
            return r
        qp = problem.qp
        if self._solver is None or (self._solver.n, self._solver.n_eq, self._solver.n_in) != (qp.n, qp.n_eq, qp.n_in):
            self._solver = ProxQPSolver(qp.n, qp.n_eq, qp.n_in, **self._solver_options)
        self._solver.setup(qp)
        res = self._solver.solve(warm_start=True)
        sol = _solution(self.model, problem, res, res.x, 0.0, diagnose=False)
        np.copyto(r.activations, sol.activations)
        np.copyto(r.forces, sol.forces)
        np.copyto(r.gh_force, sol.reactions["gh"]["thorax"])
        r.status, r.message, r.residual, r.iterations = sol.status, sol.message, sol.residual, sol.iterations
        r.solve_time_s = time.perf_counter() - t0
        self._last_posture, self._last_paths = posture, problem.paths
        return r

    def olo(self, muscle: str, mass_kg: float, *, step_deg: float = 1.0) -> dict[str, Any]:
        """Optimal load direction for ``muscle`` at the last solved posture, for a controller to command.

        A coarser ``step_deg`` is faster; the smoothing span stays 15° of arc. Measured against the 1°
        sweep on 66 muscle/posture pairs: 3° steps differ by ≤ 0.09°, 5° by ≤ 0.2°, 10° by ≤ 3°.

        Returns ``{"olo_deg", "valid", "force_thorax" [N], "force_humerus" [N], "point_thorax" [m]}``.
        """
        if self._last_posture is None:
            raise ShoulderPinError("solve() a posture first: olo() uses the last solved posture")
        posture = self._last_posture
        model = self.model
        opts = {k: getattr(self.options, k) for k in ("criterion", "gh_stability", "passive", "sc_axial")}
        sweep = sweep_many(model, posture, [mass_kg], step_deg=step_deg, paths=self._last_paths, **opts)[0]
        res = curve_olo(sweep.phi_deg, group_activation(model, sweep.activations, muscle))
        olo = res.olo_deg
        out: dict[str, Any] = {"olo_deg": olo, "valid": bool(res.valid), "point_thorax": sweep.elbow_point}
        if olo is None:
            out.update(force_thorax=None, force_humerus=None)
            return out
        d = load_directions(sweep.long_axis, sweep.reference, np.array([olo]))[0]
        f = mass_kg * float(np.linalg.norm(model.gravity)) * d
        R_h = posture.sc @ posture.ac @ posture.gh
        out.update(force_thorax=f, force_humerus=R_h.T @ f)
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

"""The fast path: one ProxSuite dense QP object, updated in place and warm-started.

Build a :class:`ProxQPSolver` once for the dimensions, :meth:`~ProxQPSolver.setup` it with a problem,
then per load case :meth:`~ProxQPSolver.update` only what changed (a load sweep at one posture changes
only ``b``) and :meth:`~ProxQPSolver.solve`. One solver per thread: the object holds ProxSuite's
workspace.

Tolerances (:class:`ProxQPOptions`): ``eps_abs = 1e-9``, ``eps_rel = 0``, and the duality-gap test on
with the same absolute threshold. With ``eps_rel = 0`` ProxSuite stops only when, in the units of the
rows,

* the **equilibrium residual** ``‖Ax − b‖∞ ≤ eps_abs`` (1e-9 N·m for the shoulder's moment rows),
  and the inequality and bound violations are ≤ eps_abs,
* the stationarity residual ``‖Hx + g + Aᵀy + Cᵀz + z_box‖∞ ≤ eps_abs``,
* the duality gap ``|xᵀHx + gᵀx + bᵀy + support terms| ≤ eps_abs``.

A relative criterion would scale the equilibrium tolerance with ``‖Ax‖`` and ``‖b‖`` (gravity and
load moments of 10–100 N·m), so the residual guaranteed would depend on the load; with ``eps_rel = 0``
it does not. The duality-gap test matters for warm starts: without it ProxSuite accepts a point with
small primal and dual residuals but stale multipliers (complementarity violated). Measured on
ProxSuite 0.8: after ``update(u=...)`` a warm solve returned the *previous* solution in 0 iterations
with status SOLVED. Since the gap equals the sum of the complementarity products up to residual terms,
the gap test bounds complementarity too.

ProxSuite 0.8 pitfalls this module works around (each reproduced on this machine):

* ``settings.initial_guess = WARM_START_WITH_PREVIOUS_RESULT`` set *after* ``init`` and before the
  first solve segfaults (``init`` only schedules the first factorization when the mode is already
  set), so the mode is set before ``init``.
* ``solve(x, y, z)`` with box constraints checks ``z`` against ``n_in`` but the results hold
  ``n_in + n`` multipliers: the call resizes them, returns NaN and corrupts the heap. An explicit warm
  start is therefore written into ProxSuite's result arrays in place and solved in
  ``COLD_START_WITH_PREVIOUS_RESULT`` mode.
* ``results.x`` etc. are views of ProxSuite's memory, overwritten by the next solve, so results are
  copied.

Statuses: ``PROXQP_SOLVED`` → "optimal"; ``PROXQP_PRIMAL_INFEASIBLE`` and
``PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE`` → "infeasible"; ``PROXQP_DUAL_INFEASIBLE`` → "unbounded";
``PROXQP_MAX_ITER_REACHED`` → "max_iter"; anything else → "error". Infeasibility detection is on by
default in ProxSuite (``frequence_infeasibility_check = 1``, ``eps_primal_inf = 1e-4``) and catches an
equality system that the bounds cannot meet within a few iterations. It does **not** catch a conflict
among inequality rows and bounds only (e.g. ``x1 + x2 ≥ 3`` with ``x ∈ [0, 1]²``, with or without box
constraints, any ``eps_primal_inf``): ProxSuite 0.8 then runs to ``max_iter``. So when a solve ends at
``max_iter``, the constraints alone are checked with an LP (HiGHS, ~1 ms) and the status becomes
"infeasible" if they admit no point (option ``feasibility_check_on_max_iter``); ``y``/``z`` are then
ProxSuite's last iterates, not a certificate. Such a pose costs the whole iteration budget, hence the
lower ``max_iter`` default (:class:`ProxQPOptions`). ``QPResult.iterations`` counts inner iterations.

Accuracy of x: the residuals are bounded by eps_abs, x itself by first-order perturbation,
about ‖K⁻¹‖·eps_abs / (smallest active multiplier) for a non-degenerate solution (K the KKT matrix of
the active set); near a change of active set it degrades towards sqrt(gap). Measured on
shoulder-shaped sweeps: within 2e-9 of quadprog.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from proxsuite import proxqp

from shoulder_pin.errors import SolverError
from shoulder_pin.solvers.linear import solve_lp_problem
from shoulder_pin.solvers.problem import FloatArray, QPProblem, QPResult

__all__ = [
    "DENSE_BACKENDS",
    "HESSIAN_TYPES",
    "ProxQPOptions",
    "ProxQPSolver",
]

DENSE_BACKENDS = {
    "automatic": proxqp.dense.DenseBackend.Automatic,
    "primal_dual_ldlt": proxqp.dense.DenseBackend.PrimalDualLDLT,
    "primal_ldlt": proxqp.dense.DenseBackend.PrimalLDLT,
}
HESSIAN_TYPES = {
    "dense": proxqp.dense.HessianType.Dense,
    "diagonal": proxqp.dense.HessianType.Diagonal,
}

_STATUS = {
    proxqp.PROXQP_SOLVED: "optimal",
    proxqp.PROXQP_PRIMAL_INFEASIBLE: "infeasible",
    proxqp.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE: "infeasible",
    proxqp.PROXQP_DUAL_INFEASIBLE: "unbounded",
    proxqp.PROXQP_MAX_ITER_REACHED: "max_iter",
}
_ARRAYS = ("H", "g", "A", "b", "C", "l", "u", "lb", "ub")
_WARM = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
_COLD = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
_GIVEN = proxqp.InitialGuess.COLD_START_WITH_PREVIOUS_RESULT


@dataclass(frozen=True)
class ProxQPOptions:
    """Settings of the fast path (ProxSuite names; see the module docstring for the defaults).

    Attributes:
        eps_abs: Absolute tolerance of the primal, dual and duality-gap tests (row units).
        eps_rel: Relative tolerance; 0 keeps the residual bound independent of the load.
        check_duality_gap: Include the duality gap in the stopping test (threshold ``eps_abs``).
        max_iter: Maximum number of outer (proximal) iterations. ProxSuite's default, 10 000, let an
            infeasible shoulder-shaped QP that ProxSuite does not detect run 13.6 million inner
            iterations (112 s); 200 caps that at ~30 ms, and the feasible shoulder-shaped QPs measured
            needed at most 12 (cold) — raise it if a real pose reports "max_iter".
        max_iter_in: Maximum number of inner (semi-smooth Newton) iterations per outer iteration.
        eps_primal_inf: Threshold of ProxSuite's primal-infeasibility certificate.
        eps_dual_inf: Threshold of ProxSuite's dual-infeasibility certificate.
        dense_backend: One of :data:`DENSE_BACKENDS` ("automatic" picks PrimalDualLDLT for the shoulder).
        hessian_type: One of :data:`HESSIAN_TYPES`; "diagonal" only when H is diagonal.
        compute_timings: ProxSuite's own timers (off: they cost a little on every call).
        verbose: ProxSuite's per-iteration print-out.
        feasibility_check_on_max_iter: On a max_iter stop, tell "infeasible" from "max_iter" with an LP.
        retry_cold: When a warm-started solve does not end "optimal", solve once more from a cold start
            (ProxSuite 0.8 can certify a feasible problem infeasible when started far from its solution).
    """

    eps_abs: float = 1e-9
    eps_rel: float = 0.0
    check_duality_gap: bool = True
    max_iter: int = 200
    max_iter_in: int = 1500
    eps_primal_inf: float = 1e-4
    eps_dual_inf: float = 1e-4
    dense_backend: str = "automatic"
    hessian_type: str = "dense"
    compute_timings: bool = False
    verbose: bool = False
    feasibility_check_on_max_iter: bool = True
    retry_cold: bool = True

    def __post_init__(self) -> None:
        for name in ("eps_abs", "eps_primal_inf", "eps_dual_inf"):
            if not getattr(self, name) > 0:
                raise SolverError(f"{name} must be > 0; got {getattr(self, name)!r}")
        if not self.eps_rel >= 0:
            raise SolverError(f"eps_rel must be >= 0; got {self.eps_rel!r}")
        for name in ("max_iter", "max_iter_in"):
            if int(getattr(self, name)) < 1:
                raise SolverError(f"{name} must be >= 1; got {getattr(self, name)!r}")
        if self.dense_backend not in DENSE_BACKENDS:
            raise SolverError(
                f"unknown dense_backend {self.dense_backend!r}; valid: {', '.join(DENSE_BACKENDS)}"
            )
        if self.hessian_type not in HESSIAN_TYPES:
            raise SolverError(f"unknown hessian_type {self.hessian_type!r}; valid: {', '.join(HESSIAN_TYPES)}")

    @classmethod
    def from_keywords(cls, base: ProxQPOptions | None = None, **overrides: Any) -> ProxQPOptions:
        """``base`` (default options if None) with some fields replaced; unknown names are refused."""
        valid = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(overrides) - set(valid))
        if unknown:
            raise SolverError(f"unknown ProxQP option(s) {unknown}; valid options are: {', '.join(valid)}")
        return dataclasses.replace(base or cls(), **overrides)


class ProxQPSolver:
    """A reusable ProxSuite dense QP (box constraints on) for fixed dimensions ``(n, n_eq, n_in)``.

    Example::

        solver = ProxQPSolver(problem.n, problem.n_eq, problem.n_in)
        solver.setup(problem)
        first = solver.solve()
        for b in loads:              # only the right-hand side changes
            solver.update(b=b)
            result = solver.solve()  # warm start from the previous solution

    Args:
        n: Number of variables.
        n_eq: Number of equality rows (may be 0).
        n_in: Number of inequality rows l ≤ Cx ≤ u (may be 0).
        options: :class:`ProxQPOptions`; keyword overrides are applied on top.
    """

    name = "proxqp"

    def __init__(self, n: int, n_eq: int, n_in: int, options: ProxQPOptions | None = None, **overrides: Any):
        if int(n) < 1 or int(n_eq) < 0 or int(n_in) < 0:
            raise SolverError(f"dimensions must be n >= 1, n_eq >= 0, n_in >= 0; got ({n}, {n_eq}, {n_in})")
        self.n, self.n_eq, self.n_in = int(n), int(n_eq), int(n_in)
        self.options = ProxQPOptions.from_keywords(options, **overrides)
        o = self.options
        self._qp = proxqp.dense.QP(
            self.n, self.n_eq, self.n_in, True, HESSIAN_TYPES[o.hessian_type], DENSE_BACKENDS[o.dense_backend]
        )
        s = self._qp.settings
        s.eps_abs = float(o.eps_abs)
        s.eps_rel = float(o.eps_rel)
        s.check_duality_gap = bool(o.check_duality_gap)
        s.eps_duality_gap_abs = float(o.eps_abs)
        s.eps_duality_gap_rel = float(o.eps_rel)
        s.max_iter = int(o.max_iter)
        s.max_iter_in = int(o.max_iter_in)
        s.eps_primal_inf = float(o.eps_primal_inf)
        s.eps_dual_inf = float(o.eps_dual_inf)
        s.compute_timings = bool(o.compute_timings)
        s.verbose = bool(o.verbose)
        s.initial_guess = _WARM  # must precede init (see the module docstring)
        self._data: dict[str, FloatArray] | None = None
        self._solved_since_init = False
        self._ever_solved = False

    @property
    def dense_backend(self) -> str:
        """The factorization ProxSuite chose ("primal_dual_ldlt" or "primal_ldlt")."""
        chosen = self._qp.which_dense_backend()
        return next(k for k, v in DENSE_BACKENDS.items() if v == chosen and k != "automatic")

    @property
    def ready(self) -> bool:
        """True once :meth:`setup` has loaded a problem."""
        return self._data is not None

    @property
    def problem(self) -> QPProblem:
        """A snapshot of the current problem (after updates), e.g. to save a failing pose."""
        return QPProblem(**self._require_data())

    def setup(self, problem: QPProblem) -> None:
        """Load a whole problem (ProxSuite ``init``: equilibration and a fresh factorization).

        The previous solution, if any, stays as the starting point of the next warm solve.
        """
        if (problem.n, problem.n_eq, problem.n_in) != (self.n, self.n_eq, self.n_in):
            raise SolverError(
                f"problem has (n, n_eq, n_in) = ({problem.n}, {problem.n_eq}, {problem.n_in}); "
                f"this solver was built for ({self.n}, {self.n_eq}, {self.n_in})"
            )
        self._data = {name: np.array(getattr(problem, name)) for name in _ARRAYS}
        d = self._data
        qp = self._qp
        qp.settings.initial_guess = _WARM
        qp.init(d["H"], d["g"], d["A"], d["b"], d["C"], d["l"], d["u"], d["lb"], d["ub"])
        # ProxSuite's result vectors keep their memory for the life of the object (dimensions are
        # fixed), so the views and the info struct are fetched once; solve() copies out of them.
        results = qp.results
        self._x, self._y, self._z, self._info = results.x, results.y, results.z, results.info
        self._solved_since_init = False

    def update(
        self,
        *,
        H: ArrayLike | None = None,
        g: ArrayLike | None = None,
        A: ArrayLike | None = None,
        b: ArrayLike | None = None,
        C: ArrayLike | None = None,
        l: ArrayLike | None = None,
        u: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
        update_preconditioner: bool = False,
    ) -> None:
        """Change some arrays of the loaded problem, keeping ProxSuite's workspace.

        Only vectors changed (``g, b, l, u, lb, ub``): the factorization is kept. A matrix changed
        (``H, A, C``): ProxSuite refactorizes; ``update_preconditioner`` also recomputes the Ruiz
        scaling (off: the old scaling is kept, fine for small changes).

        Raises:
            SolverError: on a wrong shape, a NaN, an infinite ``g``/``b``/matrix entry, a non-symmetric
                ``H`` or an empty interval; the loaded problem is then left unchanged.
        """
        d = self._require_data()
        if self._solved_since_init and b is not None and H is g is A is C is l is u is lb is ub is None:
            # the load-sweep path
            v = np.asarray(b, dtype=np.float64)
            if v.shape != d["b"].shape or not np.isfinite(v).all():
                _checked("b", v, d["b"])  # raises with the reason
            np.copyto(d["b"], v)
            self._qp.update(b=d["b"], update_preconditioner=update_preconditioner)
            return
        given = [(k, v) for k, v in (("H", H), ("g", g), ("A", A), ("b", b), ("C", C),
                                     ("l", l), ("u", u), ("lb", lb), ("ub", ub)) if v is not None]
        if not given:
            return
        checked = {k: _checked(k, v, d[k]) for k, v in given}
        if "H" in checked:
            Hn = checked["H"]
            if np.max(np.abs(Hn - Hn.T)) > 1e-12 * max(1.0, float(np.max(np.abs(Hn)))):
                raise SolverError("H is not symmetric; pass (H + Hᵀ)/2")
        for lo, hi in (("l", "u"), ("lb", "ub")):
            if lo in checked or hi in checked:
                lo_v, hi_v = checked.get(lo, d[lo]), checked.get(hi, d[hi])
                if not np.all((lo_v <= hi_v) & (lo_v < np.inf) & (hi_v > -np.inf)):
                    raise SolverError(f"update leaves an empty interval {lo} <= {hi}")
        for k, v in checked.items():
            np.copyto(d[k], v)
        if not self._solved_since_init:
            # ProxSuite 0.8 segfaults on solve() after an update() that precedes the first solve of an
            # init: re-init with the changed data instead
            self._qp.init(d["H"], d["g"], d["A"], d["b"], d["C"], d["l"], d["u"], d["lb"], d["ub"])
            return
        names = {"lb": "l_box", "ub": "u_box"}
        arrays = {names.get(k, k): d[k] for k in checked}
        # ProxSuite 0.8 with box constraints: an update that passes l/u but not the box bounds leaves the
        # box workspace inconsistent and the next solve segfaults; always pass the box bounds along
        arrays.setdefault("l_box", d["lb"])
        arrays.setdefault("u_box", d["ub"])
        self._qp.update(**arrays, update_preconditioner=update_preconditioner)

    def update_trusted(self, H: FloatArray, g: FloatArray, A: FloatArray, b: FloatArray, C: FloatArray,
                       l: FloatArray, u: FloatArray, lb: FloatArray, ub: FloatArray) -> None:
        """Replace every array of the loaded problem without :meth:`update`'s checks (real-time path).

        For callers that fill finite float64 arrays of the loaded shapes themselves, every tick (a wrong
        shape raises from ProxSuite; NaN is not detected). The preconditioner of :meth:`setup` is kept.
        """
        d = self._require_data()
        for name, v in (("H", H), ("g", g), ("A", A), ("b", b), ("C", C), ("l", l), ("u", u), ("lb", lb), ("ub", ub)):
            np.copyto(d[name], v)
        if not self._solved_since_init:  # see update(): ProxSuite 0.8 needs a re-init before the first solve
            self._qp.init(d["H"], d["g"], d["A"], d["b"], d["C"], d["l"], d["u"], d["lb"], d["ub"])
            return
        self._qp.update(H=d["H"], g=d["g"], A=d["A"], b=d["b"], C=d["C"], l=d["l"], u=d["u"], l_box=d["lb"],
                        u_box=d["ub"], update_preconditioner=True)

    def solve_into(self, x_out: FloatArray, warm_start: bool = True, z_out: FloatArray | None = None) -> tuple[str, int]:
        """Solve and copy the primal solution into ``x_out`` (n,); returns ``(status, iterations)``.

        ``z_out`` (n_in + n,), if given, receives the inequality then the box multipliers.

        The allocation-light variant of :meth:`solve` for control loops: no :class:`QPResult`, no
        multiplier copies, no LP classification of ``max_iter`` (the status is ProxSuite's). A warm start
        whose status is not optimal is retried cold when ``retry_cold`` is on, as in :meth:`solve`.
        """
        self._require_data()
        self._run("warm" if warm_start and self._ever_solved else "cold")
        status = _STATUS.get(self._info.status, "error")
        np.copyto(x_out, self._x)
        if z_out is not None:
            np.copyto(z_out, self._z)
        return status, int(self._info.iter)

    def solve(self, warm_start: bool | QPResult = True) -> QPResult:
        """Solve the loaded problem.

        Args:
            warm_start: True: start from the previous solution and keep ProxSuite's factorization and
                proximal parameters (``WARM_START_WITH_PREVIOUS_RESULT``; the first solve starts from
                zero). False: cold start from ProxSuite's equality-constrained initial guess with
                default proximal parameters. A :class:`QPResult`: start from its x, y, z, z_box.

        Returns:
            The :class:`QPResult`; check ``status`` (no exception for infeasible or max_iter).
        """
        self._require_data()
        if warm_start is True and not self._ever_solved:
            # nothing to start from yet: ProxSuite's warm mode would read an uninitialised previous
            # result (seen as run-to-run differences of 1e-9 in a warm-started chain)
            warm_start = False
        if isinstance(warm_start, QPResult):
            self._start_from(warm_start)
            mode = "given"
        elif warm_start is True:
            mode = "warm"
        elif not warm_start:
            mode = "cold"
        else:
            raise SolverError(f"warm_start must be True, False or a QPResult; got {warm_start!r}")
        elapsed = self._run(mode)
        info = self._info
        x, y, z_all = self._x.copy(), self._y.copy(), self._z.copy()
        x.setflags(write=False)
        y.setflags(write=False)
        z_all.setflags(write=False)
        status = _STATUS.get(info.status, "error")
        if status == "max_iter" and self.options.feasibility_check_on_max_iter:
            status = self._classify_max_iter()
        return QPResult._trusted(
            x=x,
            y=y,
            z=z_all[: self.n_in],
            z_box=z_all[self.n_in :],
            status=status,
            iterations=info.iter,
            solve_time_s=elapsed,
            primal_residual=info.pri_res,
            dual_residual=info.dua_res,
            objective=info.objValue,
            solver=self.name,
        )

    def _run(self, mode: str) -> float:
        """ProxSuite's solve from ``mode`` ("warm": the previous result, "cold": its equality-constrained
        guess, "given": what :meth:`_start_from` wrote), retried once cold when a non-cold start does not
        end optimal and ``retry_cold`` is on; the warm mode is set again afterwards (safe then: the
        workspace holds a factorization). Returns the seconds spent in ProxSuite's solves."""
        qp = self._qp
        if mode == "cold":
            qp.settings.initial_guess = _COLD
            qp.update()  # resets results and workspace under the cold mode
        t0 = time.perf_counter()
        qp.solve()
        self._solved_since_init = self._ever_solved = True
        if mode != "cold" and self.options.retry_cold and _STATUS.get(self._info.status, "error") != "optimal":
            qp.settings.initial_guess = _COLD
            qp.update()
            qp.solve()
        elapsed = time.perf_counter() - t0
        qp.settings.initial_guess = _WARM
        return elapsed

    def _classify_max_iter(self) -> str:
        d = self._require_data()
        n = self.n
        constraints_only = QPProblem(**{**d, "H": np.zeros((n, n)), "g": np.zeros(n)})
        return "infeasible" if solve_lp_problem(constraints_only).status == "infeasible" else "max_iter"

    def _start_from(self, start: QPResult) -> None:
        shapes = (start.x.shape, start.y.shape, start.z.shape, start.z_box.shape)
        if shapes != ((self.n,), (self.n_eq,), (self.n_in,), (self.n,)):
            raise SolverError(f"warm start shapes {shapes} do not fit (n, n_eq, n_in) = ({self.n}, {self.n_eq}, {self.n_in})")
        if not all(np.all(np.isfinite(v)) for v in (start.x, start.y, start.z, start.z_box)):
            raise SolverError("warm start contains NaN or infinite values")
        qp = self._qp
        qp.settings.initial_guess = _GIVEN
        qp.update()  # keeps x, y, z; resets proximal parameters and the workspace
        self._x[:] = start.x  # written in place: solve(x, y, z) is broken with box constraints
        self._y[:] = start.y
        self._z[: self.n_in] = start.z
        self._z[self.n_in :] = start.z_box

    def _require_data(self) -> dict[str, FloatArray]:
        if self._data is None:
            raise SolverError("call setup(problem) before update() or solve()")
        return self._data


def _checked(name: str, value: ArrayLike, current: FloatArray) -> FloatArray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != current.shape:
        if v.ndim == 0 and name in ("l", "u", "lb", "ub"):
            v = np.full(current.shape, float(v))
        else:
            raise SolverError(f"{name} has shape {v.shape}; expected {current.shape}")
    if name in ("l", "u", "lb", "ub"):
        if np.any(np.isnan(v)):
            raise SolverError(f"{name} contains NaN")
    elif not np.all(np.isfinite(v)):
        raise SolverError(f"{name} contains NaN or infinite entries")
    return v

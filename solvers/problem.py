"""The QP in ProxSuite's form, its result, and its optimality residuals.

.. math::

    \\min_x \\tfrac12 x^T H x + g^T x \\quad\\text{s.t.}\\quad A x = b,\\; l \\le C x \\le u,\\;
    lb \\le x \\le ub

with ``A`` (n_eq × n) and ``C`` (n_in × n) allowed to have zero rows. Infinite entries of ``l``, ``u``,
``lb``, ``ub`` mean "no bound on that side". Units are the caller's: for the shoulder statics the
unknowns are activations [-] and contact forces [N], the equality rows are moments [N·m].

Sign convention of the multipliers (ProxSuite's, also qpsolvers'): at a solution

.. math::

    H x + g + A^T y + C^T z + z_{box} = 0,

``z_i > 0`` only when the upper side ``C_i x = u_i`` is active, ``z_i < 0`` only when the lower side
``C_i x = l_i`` is active, and the same for ``z_box`` with ``ub`` and ``lb``. ``y`` has either sign.
So ``-y`` is the sensitivity of the optimal objective to ``b``: ``∂f*/∂b = -y``.

A problem saves to and loads from ``.npz`` (:meth:`QPProblem.save`, :meth:`QPProblem.load`), so a pose
whose QP fails can be replayed outside the pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoulder_pin.errors import SolverError

__all__ = [
    "QPProblem",
    "QPResult",
    "STATUSES",
    "kkt_residuals",
]

#: Outcomes a solve can report. ``"unbounded"`` only arises for a dual-infeasible problem (an LP with
#: an open direction, or a QP whose H is singular along a free direction).
STATUSES = ("optimal", "infeasible", "unbounded", "max_iter", "error")

_FIELDS = ("H", "g", "A", "b", "C", "l", "u", "lb", "ub")
_FORMAT = "shoulder_pin.QPProblem/1"
#: Relative tolerance of the symmetry check of H (ProxSuite reads the whole matrix, quadprog one half).
_SYMMETRY_RTOL = 1e-12

FloatArray = NDArray[np.float64]


def _frozen(array: FloatArray) -> FloatArray:
    array.setflags(write=False)
    return array


def _matrix(name: str, value: ArrayLike, rows: int | None, cols: int) -> FloatArray:
    try:
        m = np.array(value, dtype=np.float64, order="C", copy=True)
    except (TypeError, ValueError) as exc:
        raise SolverError(f"{name} must be a real matrix: {exc}") from exc
    if m.ndim != 2 or (rows is not None and m.shape[0] != rows) or m.shape[1] != cols:
        want = f"({'any' if rows is None else rows}, {cols})"
        raise SolverError(f"{name} has shape {m.shape}; expected {want}")
    if not np.all(np.isfinite(m)):
        raise SolverError(f"{name} contains NaN or infinite entries")
    return m


def _vector(name: str, value: ArrayLike, size: int, *, finite: bool) -> FloatArray:
    try:
        v = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise SolverError(f"{name} must be a real vector: {exc}") from exc
    if v.ndim == 0 and not finite:  # a scalar bound applies to every row
        v = np.full(size, float(v))
    if v.shape != (size,):
        raise SolverError(f"{name} has shape {v.shape}; expected ({size},)")
    if np.any(np.isnan(v)):
        raise SolverError(f"{name} contains NaN")
    if finite and not np.all(np.isfinite(v)):
        raise SolverError(f"{name} contains infinite entries")
    return v


def _interval(lo_name: str, lo: FloatArray, hi_name: str, hi: FloatArray) -> None:
    bad = np.flatnonzero(~(lo <= hi) | (lo == np.inf) | (hi == -np.inf))
    if bad.size:
        i = int(bad[0])
        raise SolverError(
            f"empty interval at row {i}: {lo_name}[{i}] = {lo[i]!r}, {hi_name}[{i}] = {hi[i]!r} "
            f"(need {lo_name} <= {hi_name}, {lo_name} < +inf and {hi_name} > -inf; {bad.size} such row(s))"
        )


@dataclass(frozen=True, eq=False)
class QPProblem:
    """A convex QP ``min ½xᵀHx + gᵀx  s.t.  Ax = b, l ≤ Cx ≤ u, lb ≤ x ≤ ub`` (ProxSuite's form).

    All nine arrays are required here (use :meth:`build` to leave parts out); they are copied to
    read-only float64 arrays and validated: shapes agree, ``H`` is symmetric, ``H, g, A, b, C`` are
    finite, bounds are not NaN and every interval is non-empty. A scalar bound is broadcast.

    Attributes:
        H: Hessian (n, n), symmetric positive semi-definite (not checked: the solver reports it).
        g: Linear cost (n,).
        A: Equality matrix (n_eq, n); zero rows allowed.
        b: Equality right-hand side (n_eq,).
        C: Inequality matrix (n_in, n); zero rows allowed.
        l: Inequality lower side (n_in,), ``-inf`` for none.
        u: Inequality upper side (n_in,), ``+inf`` for none.
        lb: Lower bounds on x (n,), ``-inf`` for none.
        ub: Upper bounds on x (n,), ``+inf`` for none.

    Raises:
        SolverError: naming the array that has the wrong shape or a NaN, or the empty interval.
    """

    H: FloatArray
    g: FloatArray
    A: FloatArray
    b: FloatArray
    C: FloatArray
    l: FloatArray  # noqa: E741 (ProxSuite's name)
    u: FloatArray
    lb: FloatArray
    ub: FloatArray

    def __post_init__(self) -> None:
        n = int(np.shape(self.g)[0]) if np.ndim(self.g) == 1 else -1
        if n <= 0:
            raise SolverError(f"g must be a non-empty vector (n,); got shape {np.shape(self.g)}")
        g = _vector("g", self.g, n, finite=True)
        H = _matrix("H", self.H, n, n)
        scale = max(1.0, float(np.max(np.abs(H))))
        asym = float(np.max(np.abs(H - H.T)))
        if asym > _SYMMETRY_RTOL * scale:
            raise SolverError(f"H is not symmetric: max |H - Hᵀ| = {asym:.3e}; pass (H + Hᵀ)/2")
        A = _matrix("A", self.A, None, n)
        b = _vector("b", self.b, A.shape[0], finite=True)
        C = _matrix("C", self.C, None, n)
        l = _vector("l", self.l, C.shape[0], finite=False)  # noqa: E741
        u = _vector("u", self.u, C.shape[0], finite=False)
        lb = _vector("lb", self.lb, n, finite=False)
        ub = _vector("ub", self.ub, n, finite=False)
        _interval("l", l, "u", u)
        _interval("lb", lb, "ub", ub)
        for name, value in zip(_FIELDS, (H, g, A, b, C, l, u, lb, ub)):
            object.__setattr__(self, name, _frozen(value))

    @classmethod
    def _view(cls, H: FloatArray, g: FloatArray, A: FloatArray, b: FloatArray, C: FloatArray, l: FloatArray,  # noqa: E741
              u: FloatArray, lb: FloatArray, ub: FloatArray) -> QPProblem:
        """A problem over the caller's own arrays, not copied and not validated: valid only while the
        caller leaves them unchanged (the fast path's read of a filled buffer)."""
        problem = object.__new__(cls)
        for name, value in zip(_FIELDS, (H, g, A, b, C, l, u, lb, ub)):
            object.__setattr__(problem, name, value)
        return problem

    @classmethod
    def _trusted(cls, H: FloatArray, g: FloatArray, A: FloatArray, b: FloatArray, C: FloatArray, l: FloatArray,  # noqa: E741
                 u: FloatArray, lb: FloatArray, ub: FloatArray) -> QPProblem:
        """Read-only copies of arrays that already have the right shapes and dtypes, without validation
        (for a builder that made them itself, e.g. the compiled fill; NaN in them is caught by the
        solve's own checks)."""
        problem = object.__new__(cls)
        for name, value in zip(_FIELDS, (H, g, A, b, C, l, u, lb, ub)):
            copy = np.array(value, dtype=np.float64)
            copy.setflags(write=False)
            object.__setattr__(problem, name, copy)
        return problem

    @classmethod
    def build(
        cls,
        H: ArrayLike,
        g: ArrayLike,
        *,
        A: ArrayLike | None = None,
        b: ArrayLike | None = None,
        C: ArrayLike | None = None,
        l: ArrayLike | None = None,  # noqa: E741
        u: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
    ) -> QPProblem:
        """Make a problem from the parts it has: a missing ``A``/``C`` means zero rows, a missing
        bound means ±inf. ``A`` needs ``b``; ``C`` needs at least one of ``l``, ``u``."""
        n = int(np.size(g))
        if (A is None) != (b is None):
            raise SolverError("pass A and b together (or neither)")
        if C is None and (l is not None or u is not None):
            raise SolverError("l and u need C")
        if C is not None and l is None and u is None:
            raise SolverError("C needs at least one of l and u")
        no_rows = np.zeros((0, n))
        return cls(
            H=H,  # type: ignore[arg-type]
            g=g,  # type: ignore[arg-type]
            A=no_rows if A is None else A,  # type: ignore[arg-type]
            b=np.zeros(0) if b is None else b,  # type: ignore[arg-type]
            C=no_rows if C is None else C,  # type: ignore[arg-type]
            l=np.zeros(0) if C is None else (-np.inf if l is None else l),  # type: ignore[arg-type]
            u=np.zeros(0) if C is None else (np.inf if u is None else u),  # type: ignore[arg-type]
            lb=-np.inf if lb is None else lb,  # type: ignore[arg-type]
            ub=np.inf if ub is None else ub,  # type: ignore[arg-type]
        )

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.g.size)

    @property
    def n_eq(self) -> int:
        """Number of equality rows."""
        return int(self.b.size)

    @property
    def n_in(self) -> int:
        """Number of two-sided inequality rows (bounds on x not counted)."""
        return int(self.l.size)

    def objective(self, x: ArrayLike) -> float:
        """``½xᵀHx + gᵀx`` at ``x`` (n,)."""
        x = np.asarray(x, dtype=np.float64)
        return float(0.5 * x @ self.H @ x + self.g @ x)

    def replace(self, **arrays: ArrayLike) -> QPProblem:
        """A copy with some arrays replaced (validated again), e.g. ``problem.replace(b=b_new)``."""
        unknown = sorted(set(arrays) - set(_FIELDS))
        if unknown:
            raise SolverError(f"unknown QP array(s) {unknown}; valid names are: {', '.join(_FIELDS)}")
        parts: dict[str, Any] = {name: getattr(self, name) for name in _FIELDS}
        parts.update(arrays)
        return QPProblem(**parts)

    def save(self, path: str | Path) -> Path:
        """Write the nine arrays to an ``.npz`` file (suffix added if missing); return its path."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        arrays = {name: getattr(self, name) for name in _FIELDS}
        np.savez(path, format=np.array(_FORMAT), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> QPProblem:
        """Read a problem written by :meth:`save` (no pickles are loaded)."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                stored = {key: data[key] for key in data.files}
        except (OSError, ValueError) as exc:
            raise SolverError(f"cannot read a QP problem from {str(path)!r}: {exc}") from exc
        if str(stored.get("format", "")) != _FORMAT:
            raise SolverError(f"{str(path)!r} is not a saved QPProblem (no format tag {_FORMAT!r})")
        missing = [name for name in _FIELDS if name not in stored]
        if missing:
            raise SolverError(f"{str(path)!r} lacks array(s) {missing}; a QPProblem file holds {list(_FIELDS)}")
        return cls(**{name: stored[name] for name in _FIELDS})


@dataclass(frozen=True, eq=False)
class QPResult:
    """What a solve returned; arrays are read-only copies, multipliers in ProxSuite's convention.

    Attributes:
        x: Primal solution (n,).
        y: Equality multipliers (n_eq,).
        z: Inequality multipliers (n_in,): > 0 at the upper side, < 0 at the lower side.
        z_box: Bound multipliers (n,): > 0 at ``ub``, < 0 at ``lb``.
        status: One of :data:`STATUSES`. For ``"infeasible"`` ProxSuite leaves a certificate of
            infeasibility (dy, dz) in ``y``/``z``, not multipliers; generic solvers leave NaN.
        iterations: Solver iterations (ProxSuite: total inner iterations).
        solve_time_s: Wall time of the solver call [s].
        primal_residual: Max violation of ``Ax = b``, ``l ≤ Cx ≤ u``, bounds (as the solver reports it).
        dual_residual: ``‖Hx + g + Aᵀy + Cᵀz + z_box‖∞`` (as the solver reports it).
        objective: ``½xᵀHx + gᵀx``.
        solver: Name of the back-end.
    """

    x: FloatArray
    y: FloatArray
    z: FloatArray
    z_box: FloatArray
    status: str
    iterations: int
    solve_time_s: float
    primal_residual: float
    dual_residual: float
    objective: float
    solver: str

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise SolverError(f"unknown status {self.status!r}; valid statuses are: {', '.join(STATUSES)}")
        for name in ("x", "y", "z", "z_box"):
            value = getattr(self, name)
            if not (isinstance(value, np.ndarray) and value.dtype == np.float64 and not value.flags.writeable):
                value = np.array(value, dtype=np.float64)
                value.setflags(write=False)
                object.__setattr__(self, name, value)

    @classmethod
    def _trusted(cls, **fields: Any) -> QPResult:
        """Build without validation (the fast path hands over read-only float64 copies)."""
        result = object.__new__(cls)
        result.__dict__.update(fields)
        return result

    @property
    def ok(self) -> bool:
        """True when ``status == "optimal"``."""
        return self.status == "optimal"


def _side_terms(z: FloatArray, value: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[float, float]:
    """Complementarity max |z·slack| over finite sides, and the largest multiplier on an infinite side."""
    up = np.maximum(z, 0.0)
    down = np.maximum(-z, 0.0)
    hi_finite = np.isfinite(hi)
    lo_finite = np.isfinite(lo)
    slack_hi = np.where(hi_finite, hi - value, 0.0)
    slack_lo = np.where(lo_finite, value - lo, 0.0)
    comp = np.concatenate([np.abs(up * slack_hi), np.abs(down * slack_lo)])
    sign = np.concatenate([up[~hi_finite], down[~lo_finite]])
    return (float(comp.max()) if comp.size else 0.0, float(sign.max()) if sign.size else 0.0)


def kkt_residuals(problem: QPProblem, result: QPResult) -> dict[str, float]:
    """Optimality residuals of ``result`` for ``problem`` (∞-norms, in the units of the rows).

    Returns:
        ``equality`` ‖Ax − b‖, ``inequality`` max violation of l ≤ Cx ≤ u, ``bounds`` max violation
        of lb ≤ x ≤ ub, ``primal`` the largest of the three; ``stationarity``
        ‖Hx + g + Aᵀy + Cᵀz + z_box‖ (the sign convention of the module docstring);
        ``complementarity`` max |z_i·(u_i − C_i x)| for z_i > 0 and |z_i·(C_i x − l_i)| for z_i < 0,
        bounds alike, over finite sides; ``dual_sign`` the largest multiplier pushing on an infinite
        side (should be 0).
    """
    x, y, z, zb = result.x, result.y, result.z, result.z_box
    if x.shape != (problem.n,) or y.shape != (problem.n_eq,) or z.shape != (problem.n_in,) or zb.shape != (problem.n,):
        raise SolverError(
            f"result shapes x{x.shape} y{y.shape} z{z.shape} z_box{zb.shape} do not fit a problem with "
            f"n={problem.n}, n_eq={problem.n_eq}, n_in={problem.n_in}"
        )
    Cx = problem.C @ x
    eq = float(np.max(np.abs(problem.A @ x - problem.b))) if problem.n_eq else 0.0
    ineq = float(np.max(np.maximum(np.maximum(Cx - problem.u, problem.l - Cx), 0.0))) if problem.n_in else 0.0
    bounds = float(np.max(np.maximum(np.maximum(x - problem.ub, problem.lb - x), 0.0)))
    grad = problem.H @ x + problem.g + problem.A.T @ y + problem.C.T @ z + zb
    comp_in, sign_in = _side_terms(z, Cx, problem.l, problem.u)
    comp_box, sign_box = _side_terms(zb, x, problem.lb, problem.ub)
    return {
        "equality": eq,
        "inequality": ineq,
        "bounds": bounds,
        "primal": max(eq, ineq, bounds),
        "stationarity": float(np.max(np.abs(grad))),
        "complementarity": max(comp_in, comp_box),
        "dual_sign": max(sign_in, sign_box),
    }

"""Wrapping of straight path segments over OpenSim-style obstacles (sphere, cylinder, ellipsoid).

Pure geometry, vectorised over ``n`` segments. Every function works in the OBSTACLE's local frame,
in metres: the obstacle's centre is the origin; a cylinder's axis is local z and it spans
``z in [-length/2, length/2]``; an ellipsoid's radii lie along local x, y, z (OpenSim's
``WrapCylinder``/``WrapEllipsoid`` conventions). ``p`` is the path point before the obstacle and
``s`` the one after it, both ``(n, 3)`` arrays (a single ``(3,)`` point is treated as ``n = 1``).

The total length of a segment is ``|p - t1| + arc_length + |t2 - s|`` when it wraps and ``|p - s|``
when it does not (:meth:`WrapBatch.total_length`).

Rules follow OpenSim 4.6 (``OpenSim/Simulation/Wrap/WrapSphere.cpp``, ``WrapCylinder.cpp``,
``WrapEllipsoid.cpp``, ``WrapObject.cpp``, ``WrapMath.cpp`` and ``GeometryPath::applyWrapObjects``),
re-derived and written independently:

* A segment whose end point lies inside the obstacle is NOT wrapped (OpenSim returns
  ``insideRadius`` and the path stays straight). ``inside="raise"`` raises :class:`WrappingError`
  instead, naming the point and how deep it is.
* Quadrants ``"+x" "-x" "+y" "-y" "+z" "-z" "all"`` (also ``"x"``, upper case) select the half of the
  obstacle the path must lie on; a coordinate of exactly 0 counts as positive (``DSIGN``).
* Sphere: OpenSim's tangent points and great-circle arc exactly, including its far-side quadrant
  case, where OpenSim's arc length is NEGATIVE (``-r (2 pi - angle)``).
* Cylinder: OpenSim's wrap decision, tangent side and 4.6's signed-angle rule for long wraps; the
  path is OpenSim's non-iterated tangent points (``method="opensim"``, paths with a single wrap
  object), OpenSim's iterated ones (``method="iterated"``, paths with two or more wrap objects; an
  iterate that stops at 0.1 deg of tangency, reproduced step by step) or the exact helical geodesic
  (``method="geodesic"``, the limit of that iteration; lengths within ~1e-5 m of "iterated" without a
  quadrant, but NOT with one: OpenSim's iteration can run far along the axis on long wraps).
* Every result carries OpenSim's return code (``WrapBatch.code``), which decides how a path with
  several candidate segments picks one (see :mod:`shoulder_pin.paths.assemble`).
* Ellipsoid: OpenSim's planar "hybrid"/"midpoint" algorithm or a true geodesic; see
  :mod:`shoulder_pin.paths.reference.wrap_ellipsoid`.

Degenerate inputs never give NaN: coincident points, segments parallel to a cylinder axis and
lines through a sphere's centre have documented fallbacks in the functions below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shoulder_pin.errors import WrappingError

__all__ = ["INSIDE", "MANDATORY", "NO_WRAP", "WRAPPED", "WrapBatch", "surface_path", "wrap_cylinder",
           "wrap_ellipsoid", "wrap_sphere"]

#: OpenSim's ``WrapObject::WrapAction`` values (``noWrap, insideRadius, wrapped, mandatoryWrap``).
NO_WRAP, INSIDE, WRAPPED, MANDATORY = 0, 1, 2, 3

_QUADRANTS = {"all": (0, 0), "+x": (0, 1), "x": (0, 1), "-x": (0, -1), "+y": (1, 1), "y": (1, 1),
              "-y": (1, -1), "+z": (2, 1), "z": (2, 1), "-z": (2, -1)}


@dataclass(frozen=True)
class WrapBatch:
    """Results for ``n`` segments wrapped over one obstacle (obstacle frame, metres).

    Attributes:
        wrapped: ``(n,)`` bool, True when the segment touches the obstacle.
        t1: ``(n, 3)`` first tangent point (on the side of ``p``); equals ``p`` when not wrapped.
        t2: ``(n, 3)`` second tangent point (on the side of ``s``); equals ``s`` when not wrapped.
        arc_length: ``(n,)`` length on the surface between ``t1`` and ``t2`` [m]; 0 when not wrapped.
        code: ``(n,)`` int, OpenSim's ``WrapObject::WrapAction`` for the segment: :data:`NO_WRAP`,
            :data:`INSIDE` (an end point inside), :data:`WRAPPED` (wraps; a multi-segment path takes
            the candidate that lengthens it least) or :data:`MANDATORY` (wraps; the first such
            candidate segment is taken). ``None`` only for batches built by hand.
    """

    wrapped: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    arc_length: np.ndarray
    code: np.ndarray | None = None

    def total_length(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Return the ``(n,)`` path length ``|p-t1| + arc + |t2-s|`` (``|p-s|`` where not wrapped)."""
        p, s = _as_points(p, s)
        wrapped_len = (np.linalg.norm(p - self.t1, axis=1) + self.arc_length
                       + np.linalg.norm(self.t2 - s, axis=1))
        return np.where(self.wrapped, wrapped_len, np.linalg.norm(p - s, axis=1))


# ----------------------------------------------------------------------------------------- helpers
def _as_points(p, s) -> tuple[np.ndarray, np.ndarray]:
    """Validate and return ``p``, ``s`` as float ``(n, 3)`` arrays."""
    p = np.array(p, dtype=float, ndmin=2)
    s = np.array(s, dtype=float, ndmin=2)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape != s.shape:
        raise WrappingError(f"p and s must both be (n, 3) arrays of the same shape, got {p.shape} and {s.shape}")
    for name, x in (("p", p), ("s", s)):
        bad = ~np.isfinite(x).all(axis=1)
        if bad.any():
            raise WrappingError(f"{name}[{int(np.argmax(bad))}] is not finite: {x[np.argmax(bad)]}")
    return p, s


def _parse_quadrant(quadrant: str) -> tuple[int, int]:
    """Return ``(axis, sign)`` of an OpenSim quadrant name (sign 0 = all); WrappingError if unknown."""
    key = str(quadrant).strip().lower()
    if key not in _QUADRANTS:
        raise WrappingError(f"unknown quadrant {quadrant!r}; valid: all, +x, -x, +y, -y, +z, -z")
    return _QUADRANTS[key]


def _positive(value: float, what: str) -> float:
    """Return ``value`` as float; WrappingError unless finite and > 0."""
    v = float(value)
    if not (np.isfinite(v) and v > 0.0):
        raise WrappingError(f"{what} must be finite and > 0, got {value!r}")
    return v


def _dsign(x: np.ndarray) -> np.ndarray:
    """OpenSim's ``DSIGN``: +1 for ``x >= 0``, -1 otherwise."""
    return np.where(x >= 0.0, 1, -1)


def _unit(v: np.ndarray) -> np.ndarray:
    """Row-normalise ``v``; zero rows stay zero (``WrapMath::NormalizeOrZero``)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0.0)


def _inside(mask_p: np.ndarray, mask_s: np.ndarray, depth_p, depth_s, what, inside: str) -> np.ndarray:
    """Apply the inside-point policy; return the mask of segments with an end point inside.

    ``what`` names the obstacle: a string, or a function of the row index returning one.
    """
    if inside not in ("straight", "raise"):
        raise WrappingError(f"inside must be 'straight' or 'raise', got {inside!r}")
    if inside == "raise" and (mask_p.any() or mask_s.any()):
        for name, m, d in (("p", mask_p, depth_p), ("s", mask_s, depth_s)):
            if m.any():
                i = int(np.argmax(m))
                label = what(i) if callable(what) else what
                raise WrappingError(f"{name}[{i}] lies {1e3 * float(d[i]):.3f} mm inside the {label}; "
                                    "a path point inside an obstacle cannot be wrapped")
    return mask_p | mask_s


def _per_row(value, n: int) -> np.ndarray:
    """A scalar or ``(n,)`` dimension as an ``(n,)`` float array (read-only view for scalars)."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of ``(n, 3)`` arrays (``np.cross`` without its per-call overhead)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    out = np.empty((len(a), 3))
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0
    return out


def _empty(p: np.ndarray, s: np.ndarray) -> dict:
    """Unwrapped result arrays (t1 = p, t2 = s, arc = 0)."""
    return {"wrapped": np.zeros(len(p), bool), "t1": p.copy(), "t2": s.copy(), "arc": np.zeros(len(p)),
            "code": np.zeros(len(p), np.int8)}


def _batch(res: dict) -> WrapBatch:
    return WrapBatch(res["wrapped"], res["t1"], res["t2"], res["arc"], res["code"])


def _pick(cond: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.where(cond[:, None], a, b)


# ------------------------------------------------------------------------------------------ sphere
def _sphere_core(p: np.ndarray, s: np.ndarray, r, axis: int, sign: int, inside: str) -> dict:
    """Sphere wrap, following ``WrapSphere::wrapLine`` (OpenSim 4.6) rule by rule.

    ``r`` is the radius, a scalar or one per row.
    """
    res = _empty(p, s)
    r = _per_row(r, len(p))
    dp, ds = np.linalg.norm(p, axis=1), np.linalg.norm(s, axis=1)
    ins = _inside(dp < r, ds < r, r - dp, r - ds, lambda i: f"sphere (radius {r[i]:g} m)", inside)
    # Intersection of the line s + l (p - s) with the sphere: both roots must lie in (0, 1).
    d = p - s
    qa, qb, qc = np.einsum("ij,ij->i", d, d), 2.0 * np.einsum("ij,ij->i", s, d), ds ** 2 - r * r
    disc = qb * qb - 4.0 * qa * qc
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        l1, l2 = (-qb + sq) / (2.0 * qa), (-qb - sq) / (2.0 * qa)
    hit = ~ins & (qa > 0) & (disc >= 0) & (l1 > 0) & (l1 < 1) & (l2 > 0) & (l2 < 1)
    res["code"][ins] = INSIDE
    u = _unit(d)
    mandatory = np.zeros(len(p), bool)  # without a quadrant OpenSim's sphere never says "mandatory"
    if sign != 0:  # quadrant gate (only reachable for segments longer than 1 m: OpenSim's tt is in metres)
        on_p, on_s = _dsign(p[:, axis]) == sign, _dsign(s[:, axis]) == sign
        tt = np.einsum("ij,ij->i", p, u)
        mm = p - tt[:, None] * u
        mand = (np.einsum("ij,ij->i", mm, mm) < r * r) & (tt > 0) & (tt < 1)
        alt = (_dsign(p[:, axis]) != _dsign(s[:, axis])) & (_dsign(mm[:, axis]) != sign)
        hit &= ~((on_p | on_s) & ~mand & ~alt)
        mandatory = (on_p | on_s) & mand
    res["code"][hit] = np.where(mandatory[hit], MANDATORY, WRAPPED)
    if not hit.any():
        return res
    P, S, U, r = p[hit], s[hit], u[hit], r[hit]
    hp = _cross(U, _unit(S))
    # OpenSim gives up below |hp| < 1e-5 and reuses the previous call's tangent points (state
    # dependent); we keep the true plane while it is defined and fall back to a fixed plane
    # containing the line (any such plane gives the same length when the line meets the centre).
    tiny = np.linalg.norm(hp, axis=1) < 1e-12
    if tiny.any():
        ref = np.eye(3)[np.argmin(np.abs(U[tiny]), axis=1)]
        hp[tiny] = _cross(U[tiny], ref)
    nrm = _unit(hp)

    def candidates(X):
        dist = np.linalg.norm(X, axis=1)
        y = -X / dist[:, None]
        z = _cross(nrm, y)
        ang = np.arcsin(r / dist)
        L = (dist * np.cos(ang))[:, None]
        cy, sz = np.cos(ang)[:, None] * y, np.sin(ang)[:, None] * z
        return X + L * (cy - sz), X + L * (cy + sz)

    r1a, r1b = candidates(P)
    r2a, r2b = candidates(S)
    dot = lambda a, b: np.einsum("ij,ij->i", a, b) / (r * r)  # noqa: E731
    j1, j2, j3, j4 = dot(r1a, r2a), dot(r1a, r2b), dot(r1b, r2a), dot(r1b, r2b)
    c1 = (j1 > j2) & (j1 > j3) & (j1 > j4)
    c2 = ~c1 & (j2 > j3) & (j2 > j4)
    c3 = ~c1 & ~c2 & (j3 > j4)
    first_a = c1 | c2
    second_a = c1 | c3
    far = np.zeros(len(P), bool)
    if sign != 0:
        both_on = (_dsign(P[:, axis]) == sign) & (_dsign(S[:, axis]) == sign)
        musc = _unit(-P - S)
        fa = np.einsum("ij,ij->i", r1a, musc) > np.einsum("ij,ij->i", r1b, musc)
        sa = np.einsum("ij,ij->i", r2a, musc) > np.einsum("ij,ij->i", r2b, musc)
        t1c, t2c = _pick(fa, r1a, r1b), _pick(sa, r2a, r2b)
        flip = _unit((t1c - P) + (t2c - S))[:, axis] * sign < 0.0
        fa, sa = fa ^ flip, sa ^ flip
        t1c, t2c = _pick(fa, r1a, r1b), _pick(sa, r2a, r2b)
        far_c = np.einsum("ij,ij->i", t1c + t2c, (t1c - P) + (t2c - S)) < 0.0
        first_a, second_a = np.where(both_on, first_a, fa), np.where(both_on, second_a, sa)
        far = ~both_on & far_c
    t1, t2 = _pick(first_a, r1a, r1b), _pick(second_a, r2a, r2b)
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", t1, t2) / (r * r), -1.0, 1.0))
    # OpenSim's far-side wrap sets angle = -(2 pi - angle): the arc enters the length NEGATIVELY.
    ang = np.where(far, -(2.0 * np.pi - ang), ang)
    res["wrapped"][hit], res["t1"][hit], res["t2"][hit], res["arc"][hit] = True, t1, t2, r * ang
    res["far"] = np.zeros(len(p), bool)
    res["far"][hit] = far
    return res


def wrap_sphere(p, s, radius: float, quadrant: str = "all", inside: str = "straight") -> WrapBatch:
    """Wrap segments ``p -> s`` over a sphere of ``radius`` [m] centred at the origin.

    Algorithm (``WrapSphere::wrapLine``): the segment wraps only if the line ``p s`` cuts the sphere
    with both intersections strictly between ``p`` and ``s``. The path lies in the plane through
    ``p``, ``s`` and the centre; each end point has two tangent points in that plane, and the pair
    whose unit radii have the largest dot product (the shortest arc) is used. With a quadrant, when
    either point is off the active side, OpenSim instead picks each tangent point by its alignment
    with ``-(p + s)``, flips both to the other candidates when the resulting path points against
    the quadrant axis, and flags a "far side" wrap when ``(t1 + t2) . ((t1-p) + (t2-s)) < 0``; in
    that case OpenSim's arc length is ``-r (2 pi - angle)`` (negative) and we reproduce it.

    Args:
        p: ``(n, 3)`` points before the obstacle [m], sphere frame.
        s: ``(n, 3)`` points after the obstacle [m], sphere frame.
        radius: sphere radius [m].
        quadrant: OpenSim quadrant name.
        inside: ``"straight"`` (OpenSim: no wrap when an end point is inside) or ``"raise"``.

    Returns:
        WrapBatch with tangent points and great-circle arc length.

    Raises:
        WrappingError: bad arguments, non-finite points, or an inside point with ``inside="raise"``.
    """
    p, s = _as_points(p, s)
    axis, sign = _parse_quadrant(quadrant)
    return _batch(_sphere_core(p, s, _positive(radius, "sphere radius"), axis, sign, inside))


# ---------------------------------------------------------------------------------------- cylinder
_EZ = np.array([0.0, 0.0, 1.0])


def _slide(P, S, q1, q2, rp, rs, r, far):
    """OpenSim's axial slide of the tangent points (``WrapCylinder::wrapLine``, plane through apex).

    Returns the tangent heights ``z1``, ``z2`` OpenSim uses before ``_make_spiral_path``.
    """
    mpt = P + (rp / (rp + rs))[:, None] * (S - P)
    axis_pt = mpt * np.array([0.0, 0.0, 1.0])
    pn = _unit(_cross(_unit(P - axis_pt), _unit(S - axis_pt)))
    vert = _unit(_cross(np.broadcast_to(_EZ, pn.shape), pn))
    a1, a2 = axis_pt + r[:, None] * vert, axis_pt - r[:, None] * vert
    d1, d2 = ((mpt - a1) ** 2).sum(1), ((mpt - a2) ** 2).sum(1)
    apex = _pick((d1 < d2) ^ far, a1, a2)
    pn2 = _unit(_cross(_unit(P - apex), _unit(S - apex)))
    d = -np.einsum("ij,ij->i", P, pn2)
    zs = []
    for q, h in ((q1, P[:, 2]), (q2, S[:, 2])):
        start = q + (h - 10.0)[:, None] * _EZ
        dot = 20.0 * pn2[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            tp = (-d - np.einsum("ij,ij->i", pn2, start)) / dot
        ok = (np.abs(dot) >= 1e-5) & (tp >= -1e-5) & (tp <= 1 + 1e-5)
        zs.append((ok, h - 10.0 + 20.0 * np.where(ok, tp, 0.0)))
    (ok1, z1p), (ok2, z2p) = zs
    zp, zq = P[:, 2], S[:, 2]
    # accepted only if it moves towards the other point (OpenSim projects on a line through the
    # axis point of p whose *direction* is the axis point of s: degenerate when s_z == 0).
    acc1 = ok1 & (zq != 0) & (np.abs(z1p - zq) < np.abs(zp - zq))
    acc2 = ok2 & np.where(zq != 0, np.abs(z2p - zp) < np.abs(zq - zp), zp != zq)
    return np.where(acc1, z1p, zp), np.where(acc2, z2p, zq)


_CYLINDER_METHODS = ("geodesic", "opensim", "iterated")
_TANGENCY = np.radians(0.1)  # OpenSim's TANGENCY_THRESHOLD
_MAX_SPIRAL_ITERATIONS = 100  # OpenSim's MAX_ITERATIONS in WrapCylinder.cpp
_SPIRAL_STEP = 0.002  # OpenSim samples the spiral every 2 mm


def _adjusted_height(z, x0, x1, x2, o0, o1, q0, q1, w0, w1, w2):
    """One tangent point's step of :func:`_iterate_tangency` (OpenSim's ``_adjust_tangent_point``):
    its new height and whether it moved.

    ``x``: the path's end point; ``(o0, o1)``: the tangent point's horizontal offset from it; ``(q0, q1)``
    its horizontal position, ``z`` its height; ``w``: the neighbouring spiral point. If the angles of
    ``x -> t`` and ``t -> w`` with the axis differ by more than 0.1 deg, ``t`` slides 1.5 times the way
    to the point of its axis-parallel line closest to the line ``x w``.
    """
    d2 = z - x2
    nn = math.sqrt(o0 * o0 + o1 * o1 + d2 * d2)
    ca = d2 / nn if nn > 0.0 else 0.0
    f0, f1, f2 = w0 - q0, w1 - q1, w2 - z
    nn = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    cb = f2 / nn if nn > 0.0 else 0.0
    if abs(math.acos(ca) - math.acos(cb)) > _TANGENCY:  # |ca|, |cb| <= 1: a component over the norm
        g0, g1 = w0 - x0, w1 - x1
        gg = g0 * g0 + g1 * g1
        if gg > 0.0:
            u = (o0 * g0 + o1 * g1) / gg
            return z + 1.5 * (x2 + u * (w2 - x2) - z), True
    return z, False


def _iterate_tangency(P, S, q1, q2, z1, z2, r, sweep):
    """OpenSim's tangent-point iteration of a cylinder wrap in a multi-wrap path.

    ``WrapCylinder::_make_spiral_path`` with ``singleWrap`` false: the spiral from ``t1`` to ``t2`` is
    sampled every ~2 mm (``n = int(length / 2 mm)`` chords). While ``n >= 2`` and fewer than 100
    rounds were made, each tangent point ``t`` of an end point ``x`` is checked against the spiral
    point ``w`` next to it (at ``1/n``, resp. ``1 - 1/n``; the latter computed, as OpenSim does, from
    the already moved ``t1`` and the previous axial distance): if the angles of ``x -> t`` and
    ``t -> w`` with the axis differ by more than 0.1 deg, ``t`` slides along the axis 1.5 times the
    way to the point of its axis-parallel line closest to the line ``x w``. The loop ends when
    neither point moves. The result is an iterate, not the geodesic (lengths differ by < 1e-5 m).

    Rows are iterated one by one in scalar arithmetic: a row needs 0 to ~60 rounds and there are
    only a few rows per call, where numpy's per-call overhead would dominate.
    """
    z1, z2 = z1.copy(), z2.copy()
    cos, sin, sqrt, floor = math.cos, math.sin, math.sqrt, math.floor
    step, rounds = _SPIRAL_STEP, _MAX_SPIRAL_ITERATIONS
    for k, (p0, p1, p2, s0, s1, s2, a0, a1, b0, b1, sw, za, zb, rk) in enumerate(zip(
            *P.T.tolist(), *S.T.tolist(), *q1[:, :2].T.tolist(), *q2[:, :2].T.tolist(), sweep.tolist(),
            z1.tolist(), z2.tolist(), np.broadcast_to(r, sweep.shape).tolist())):
        x = rk * sw
        d0, d1 = a0 - p0, a1 - p1  # horizontal offsets of t1 from p and of t2 from s (fixed)
        e0, e1 = b0 - s0, b1 - s1
        for _ in range(rounds):
            axial = zb - za
            n = floor(sqrt(x * x + axial * axial) / step)
            if n < 2:
                break
            t = 1.0 / n
            # --- t1 against the spiral point at t (OpenSim's _adjust_tangent_point)
            ang = sw * t
            c, s = cos(ang), sin(ang)
            za_new, moved1 = _adjusted_height(za, p0, p1, p2, d0, d1, a0, a1, c * a0 - s * a1, s * a0 + c * a1,
                                              za + t * axial)
            # --- t2 against the spiral point at 1 - t, built from the moved t1 and the old axial distance
            ang = sw * (1.0 - t)
            c, s = cos(ang), sin(ang)
            zb, moved2 = _adjusted_height(zb, s0, s1, s2, e0, e1, b0, b1, c * a0 - s * a1, s * a0 + c * a1,
                                          za_new + (1.0 - t) * axial)
            moved = moved1 or moved2
            za = za_new
            if not moved:
                break
        z1[k], z2[k] = za, zb
    return z1, z2


def _cylinder_core(p, s, r, length, axis: int, sign: int, inside: str,
                   method: str = "geodesic", long_wrap_rule: str = "opensim") -> dict:
    """Cylinder wrap: OpenSim's decision, tangent side and angle rule (``WrapCylinder::wrapLine``).

    ``r`` and ``length`` are scalars or one per row.
    """
    if method not in _CYLINDER_METHODS:
        raise WrappingError(f"unknown cylinder wrap method {method!r}; valid: {', '.join(_CYLINDER_METHODS)}")
    if long_wrap_rule not in ("opensim", "geometric"):
        raise WrappingError(f"long_wrap_rule must be 'opensim' or 'geometric', got {long_wrap_rule!r}")
    res = _empty(p, s)
    res["sweep"] = np.zeros(len(p))
    r, length = _per_row(r, len(p)), _per_row(length, len(p))
    rho_p, rho_s = np.hypot(p[:, 0], p[:, 1]), np.hypot(s[:, 0], s[:, 1])
    ins = _inside(rho_p < r, rho_s < r, r - rho_p, r - rho_s,
                  lambda i: f"cylinder (radius {r[i]:g} m, infinite along z)", inside)
    # Closest approach of the line p->s to the (infinite) axis (WrapMath::IntersectLines).
    d = s - p
    dxy2 = d[:, 0] ** 2 + d[:, 1] ** 2
    par = dxy2 <= 2e-13 * np.einsum("ij,ij->i", d, d)  # parallel lines: OpenSim gets NaN -> no wrap
    with np.errstate(divide="ignore", invalid="ignore"):
        t12 = np.where(par, np.nan, -(p[:, 0] * d[:, 0] + p[:, 1] * d[:, 1]) / dxy2)
    near = p + np.nan_to_num(t12)[:, None] * d
    cuts = (near[:, 0] ** 2 + near[:, 1] ** 2 < r * r) & (t12 > 0) & (t12 < 1)
    res["code"][ins] = INSIDE
    if sign == 0:
        hit = ~ins & cuts
        mandatory = cuts
    else:
        on_p, on_s = _dsign(p[:, axis]) == sign, _dsign(s[:, axis]) == sign
        alt = (_dsign(p[:, axis]) != _dsign(s[:, axis])) & (_dsign(near[:, axis]) != sign)
        hit = ~ins & ~((on_p | on_s) & ~cuts & ~alt)  # both points off the active side: always wraps
        mandatory = (on_p | on_s) & cuts  # otherwise OpenSim's return code stays "wrapped"
    if not hit.any():
        return res
    P, S, r, length = p[hit], s[hit], r[hit], length[hit]

    def candidates(X):
        rho = np.hypot(X[:, 0], X[:, 1])
        vv = np.stack([X[:, 0] / rho, X[:, 1] / rho, np.zeros(len(X))], axis=1)
        uu = _cross(np.broadcast_to(_EZ, vv.shape), vv)
        base = (r * r / rho)[:, None] * vv
        off = (r * np.sqrt(np.maximum(1.0 - (r / rho) ** 2, 0.0)))[:, None] * uu
        return base + off, base - off, rho  # radial parts (xy) of the two tangent candidates

    r1a, r1b, rp = candidates(P)
    r2a, r2b, rs = candidates(S)
    far = long_wrap = np.zeros(len(P), bool)
    if sign == 0:
        dot = lambda a, b: np.einsum("ij,ij->i", a, b)  # noqa: E731
        j1, j2, j3, j4 = dot(r1a, r2a), dot(r1a, r2b), dot(r1b, r2a), dot(r1b, r2b)
        c1 = (j1 > j2) & (j1 > j3) & (j1 > j4)
        c2 = ~c1 & (j2 > j3) & (j2 > j4)
        c3 = ~c1 & ~c2 & (j3 > j4)
        first_a, second_a = c1 | c2, c1 | c3
    else:
        lift = lambda X, h: X + h[:, None] * _EZ  # noqa: E731  (OpenSim's candidates carry p_z, s_z)
        A1, B1 = _dsign(lift(r1a, P[:, 2])[:, axis]) == sign, _dsign(lift(r1b, P[:, 2])[:, axis]) == sign
        A2, B2 = _dsign(lift(r2a, S[:, 2])[:, axis]) == sign, _dsign(lift(r2b, S[:, 2])[:, axis]) == sign
        alpha = np.arccos(np.clip(np.einsum("ij,ij->i", r1a, r2b) / (r * r), -1, 1))
        beta = np.arccos(np.clip(np.einsum("ij,ij->i", r1b, r2a) / (r * r), -1, 1))
        gt = alpha > beta
        # Pair (r1a, r2b) or (r1b, r2a) and the "far side" flag, in OpenSim's order of tests.
        first_a = np.where(A1 & B1, ~A2, np.where(A1, True, np.where(B1, False,
                           np.where(A2, False, np.where(B2, True, gt)))))
        far = np.where(A1 & B1, np.where(A2, ~gt, gt), np.where(A1, gt, np.where(B1, ~gt,
                       np.where(A2, ~gt, np.where(B2, gt, True)))))
        second_a = ~first_a
        q1c, q2c = _pick(first_a, r1a, r1b), _pick(second_a, r2a, r2b)
        long_wrap = np.einsum("ij,ij->i", q1c + q2c, lift(q1c, P[:, 2]) - P + lift(q2c, S[:, 2]) - S) < 0
    q1, q2 = _pick(first_a, r1a, r1b), _pick(second_a, r2a, r2b)
    z1o, z2o = _slide(P, S, q1, q2, rp, rs, r, far)
    half = 0.5 * length
    keep = ~(((z1o < -half) | (z1o > half)) & ((z2o < -half) | (z2o > half)))  # OpenSim: off the ends
    # Swept angle about +z. OpenSim 4.6 takes the SIGNED angle from t1 to t2 and, for a long wrap,
    # uses 2 pi - angle, which exceeds a full turn when the signed angle is negative.
    ths = np.arctan2(q1[:, 0] * q2[:, 1] - q1[:, 1] * q2[:, 0], np.einsum("ij,ij->i", q1, q2))
    if long_wrap_rule == "opensim":
        sweep = np.where(long_wrap, -(2.0 * np.pi - ths), ths)
    else:
        sweep = np.where(long_wrap, ths - 2.0 * np.pi * np.where(ths >= 0, 1.0, -1.0), ths)
    theta = np.abs(sweep)
    if method == "opensim":
        z1, z2 = z1o, z2o
    elif method == "iterated":  # only the kept rows: OpenSim stops before iterating the others
        z1, z2 = z1o.copy(), z2o.copy()
        z1[keep], z2[keep] = _iterate_tangency(P[keep], S[keep], q1[keep], q2[keep], z1o[keep], z2o[keep],
                                               r[keep], sweep[keep])
    else:  # geodesic: unroll the cylinder, the path is straight in (arc length, z)
        l1 = np.sqrt(np.maximum(rp ** 2 - r * r, 0.0))
        H = l1 + r * theta + np.sqrt(np.maximum(rs ** 2 - r * r, 0.0))
        dz = S[:, 2] - P[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            z1 = np.where(H > 0, P[:, 2] + dz * l1 / H, P[:, 2])
            z2 = np.where(H > 0, P[:, 2] + dz * (l1 + r * theta) / H, S[:, 2])
    idx = np.flatnonzero(hit)[keep]
    res["wrapped"][idx] = True
    res["code"][idx] = np.where(mandatory[idx], MANDATORY, WRAPPED)
    res["t1"][idx] = (q1 + z1[:, None] * _EZ)[keep]
    res["t2"][idx] = (q2 + z2[:, None] * _EZ)[keep]
    res["arc"][idx] = np.hypot(r * theta, z2 - z1)[keep]
    res["sweep"][idx] = sweep[keep]
    return res


def wrap_cylinder(p, s, radius: float, length: float, quadrant: str = "all", method: str = "geodesic",
                  inside: str = "straight", long_wrap_rule: str = "opensim") -> WrapBatch:
    """Wrap segments ``p -> s`` over a cylinder (axis = local z, centred, ``length`` along z) [m].

    Decision (``WrapCylinder::wrapLine``): an end point closer than ``radius`` to the (infinite) axis
    means no wrap. Without a quadrant the segment wraps iff it crosses the infinite cylinder. With a
    quadrant: if either point is on the active side, it wraps iff it crosses the cylinder or (the
    points are on opposite sides of the quadrant plane and the segment's closest approach to the axis
    is on the inactive side); if neither point is on the active side it ALWAYS wraps. The tangent
    side follows OpenSim's case analysis of the four candidates; a quadrant wrap is "long" when
    ``((t1-c1) + (t2-c2)) . ((t1-p) + (t2-s)) < 0`` (c = axis points). OpenSim drops the wrap when
    both of its (slid) tangent points lie beyond the end caps: a jump in length that OpenSim has too.

    Angle: OpenSim 4.6 uses the signed angle ``theta_s`` from t1 to t2 about +z and, for a long wrap,
    ``2 pi - theta_s``: more than a full turn when ``theta_s < 0``. ``long_wrap_rule="opensim"``
    reproduces that; ``"geometric"`` uses ``2 pi - |theta_s|``.

    Tangent heights: ``method="geodesic"`` (default) gives the exact helical geodesic: with ``l1``,
    ``l2`` the tangent lengths in projection, ``H = l1 + r theta + l2`` and ``dz = s_z - p_z``, the
    unrolled path is straight, ``z1 = p_z + dz l1 / H``, ``z2 = p_z + dz (l1 + r theta) / H``, arc
    ``hypot(r theta, z2 - z1)``. ``method="opensim"`` reproduces OpenSim's tangent points when the path
    has a single wrap object (``WrapResult::singleWrap``): slid along the axis to the plane through
    ``p``, ``s`` and an "apex" on the cylinder. ``method="iterated"`` reproduces OpenSim on paths with
    two or more wrap objects: from those points, ``WrapCylinder::_make_spiral_path`` slides each
    tangent point along the axis until its segment is within 0.1 deg of tangent to the spiral's first
    2 mm chord (at most 100 rounds; see :func:`_iterate_tangency`). Its length is within ~1e-5 m of
    the geodesic's without a quadrant; with one, long wraps can differ by metres (OpenSim's iteration
    walks off along the infinite cylinder) -- "iterated" matches OpenSim there too (to 1e-10 m).

    Args:
        p: ``(n, 3)`` points before the obstacle [m], cylinder frame.
        s: ``(n, 3)`` points after the obstacle [m], cylinder frame.
        radius: cylinder radius [m].
        length: cylinder length along z [m].
        quadrant: OpenSim quadrant name.
        method: ``"geodesic"``, ``"opensim"`` or ``"iterated"``.
        inside: ``"straight"`` (OpenSim) or ``"raise"``.
        long_wrap_rule: ``"opensim"`` or ``"geometric"``.

    Returns:
        WrapBatch.

    Raises:
        WrappingError: bad arguments, non-finite points, or an inside point with ``inside="raise"``.
    """
    p, s = _as_points(p, s)
    axis, sign = _parse_quadrant(quadrant)
    r, L = _positive(radius, "cylinder radius"), _positive(length, "cylinder length")
    return _batch(_cylinder_core(p, s, r, L, axis, sign, inside, method, long_wrap_rule))


# --------------------------------------------------------------------------------------- ellipsoid
def wrap_ellipsoid(p, s, radii, quadrant: str = "all", method: str = "hybrid",
                   inside: str = "straight") -> WrapBatch:
    """Wrap segments ``p -> s`` over an ellipsoid with ``radii`` along local x, y, z [m].

    ``method`` is OpenSim's wrap method, ``"hybrid"`` or ``"midpoint"`` (the path lies in the plane
    through ``p``, ``s`` and a surface point ``c1`` chosen by that method, as OpenSim 4.6 computes
    it; lengths within ~5e-6 m of OpenSim's), or ``"geodesic"`` (the shortest path, started from the
    hybrid solution; satisfies the envelope property). See :mod:`shoulder_pin.paths.reference.wrap_ellipsoid`.

    Args:
        p: ``(n, 3)`` points before the obstacle [m], ellipsoid frame.
        s: ``(n, 3)`` points after the obstacle [m], ellipsoid frame.
        radii: three radii [m].
        quadrant: OpenSim quadrant name.
        method: ``"hybrid"``, ``"midpoint"`` or ``"geodesic"``.
        inside: ``"straight"`` (OpenSim) or ``"raise"``.

    Returns:
        WrapBatch.

    Raises:
        WrappingError: bad arguments, non-finite points, or an inside point with ``inside="raise"``.
    """
    from shoulder_pin.paths.reference.wrap_ellipsoid import ellipsoid_core

    p, s = _as_points(p, s)
    axis, sign = _parse_quadrant(quadrant)
    a = np.array(radii, dtype=float).reshape(-1)
    if a.shape != (3,) or not (np.isfinite(a).all() and (a > 0).all()):
        raise WrappingError(f"ellipsoid radii must be three finite values > 0, got {radii!r}")
    return _batch(ellipsoid_core(p, s, a, axis, sign, method, inside))


# ------------------------------------------------------------------------------------------ drawing
def surface_path(kind: str, params: dict, p, s, batch_index: int, n_points: int = 20) -> np.ndarray:
    """Return a ``(k, 3)`` polyline on the surface from ``t1`` to ``t2`` of one segment, for drawing.

    Args:
        kind: ``"sphere"``, ``"cylinder"`` or ``"ellipsoid"``.
        params: keyword arguments of the matching ``wrap_*`` function (e.g. ``{"radius": 0.02}``,
            ``{"radius": .., "length": ..}``, ``{"radii": (..), "method": "hybrid"}``; ``quadrant`` too).
        p: ``(n, 3)`` points before the obstacle [m], obstacle frame.
        s: ``(n, 3)`` points after the obstacle [m].
        batch_index: which segment.
        n_points: number of polyline points (>= 2).

    Returns:
        ``(n_points, 3)`` points from ``t1`` to ``t2`` in the obstacle frame, or ``(0, 3)`` when the
        segment does not wrap.
    """
    p, s = _as_points(p, s)
    i = int(batch_index)
    P, S = p[i:i + 1], s[i:i + 1]
    k = max(int(n_points), 2)
    kw = {kk: v for kk, v in params.items() if kk != "inside"}
    if kind == "sphere":
        axis, sign = _parse_quadrant(kw.get("quadrant", "all"))
        r = _positive(kw["radius"], "sphere radius")
        res = _sphere_core(P, S, r, axis, sign, "straight")
        if not res["wrapped"][0]:
            return np.zeros((0, 3))
        t1, t2 = res["t1"][0], res["t2"][0]
        ang = res["arc"][0] / r
        e1 = t1 / r
        perp = t2 / r - np.dot(e1, t2 / r) * e1
        nrm = np.linalg.norm(perp)
        e2 = perp / nrm if nrm > 0 else np.zeros(3)
        phi = np.linspace(0.0, abs(ang) if not res["far"][0] else -(2 * np.pi - np.arccos(
            np.clip(np.dot(e1, t2 / r), -1, 1))), k)
        return r * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    if kind == "cylinder":
        axis, sign = _parse_quadrant(kw.get("quadrant", "all"))
        r = _positive(kw["radius"], "cylinder radius")
        res = _cylinder_core(P, S, r, _positive(kw["length"], "cylinder length"), axis, sign, "straight",
                             kw.get("method", "geodesic"), kw.get("long_wrap_rule", "opensim"))
        if not res["wrapped"][0]:
            return np.zeros((0, 3))
        t1, t2 = res["t1"][0], res["t2"][0]
        f = np.linspace(0.0, 1.0, k)
        ang = np.arctan2(t1[1], t1[0]) + f * res["sweep"][0]
        return np.stack([r * np.cos(ang), r * np.sin(ang), t1[2] + f * (t2[2] - t1[2])], axis=1)
    if kind == "ellipsoid":
        from shoulder_pin.paths.reference.wrap_ellipsoid import ellipsoid_surface_path

        axis, sign = _parse_quadrant(kw.get("quadrant", "all"))
        return ellipsoid_surface_path(P, S, np.asarray(kw["radii"], float), axis, sign,
                                      kw.get("method", "hybrid"), k)
    raise WrappingError(f"unknown obstacle kind {kind!r}; valid: sphere, cylinder, ellipsoid")

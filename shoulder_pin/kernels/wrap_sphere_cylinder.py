"""Compiled scalar kernels: one segment wrapped over a sphere or a cylinder per call.

:func:`sphere_wrap` and :func:`cylinder_wrap` compute, for ONE straight segment ``p -> s``, the tangent
points, the arc length on the surface and OpenSim's return code, exactly as the numpy reference
:func:`shoulder_pin.paths.reference.wrapping._sphere_core` and :func:`shoulder_pin.paths.reference.wrapping._cylinder_core` do with
``inside="straight"`` (and, for the cylinder, ``long_wrap_rule="opensim"``). The algorithm and the
OpenSim 4.6 rules it follows (inside points, quadrant gate, the sphere's far-side negative arc, the
cylinder's tangent side, axial slide, end-cap rule, signed long-wrap angle and the 0.1 deg tangency
iteration) are documented there; these kernels are a literal scalar port of that reference and are
tested against it to round-off (``tests/test_kernels_wrap.py``).

Units and frames: everything is in metres in the OBSTACLE's local frame: the centre is the origin; a
cylinder's axis is local z and it spans ``z in [-length/2, length/2]``.

Arguments shared by both kernels:

* ``p``, ``s``: float64 ``(3,)`` arrays, the path points before and after the obstacle.
* ``axis`` (0, 1, 2) and ``sign`` (0 = no quadrant, +1 / -1): as returned by
  :func:`shoulder_pin.paths.reference.wrapping._parse_quadrant`.
* ``out``: float64 ``(8,)`` array, written: ``out[0:3]`` t1, ``out[3:6]`` t2, ``out[6]`` the arc length
  [m], ``out[7]`` the cylinder's signed sweep angle about +z [rad] (the reference's ``res["sweep"]``) or,
  for the sphere, 1.0 for OpenSim's far-side wrap (negative arc) and 0.0 otherwise. Without a wrap
  ``t1 = p``, ``t2 = s`` and ``out[6] = out[7] = 0``.
* return value: OpenSim's code, :data:`~shoulder_pin.paths.reference.wrapping.NO_WRAP`,
  :data:`~shoulder_pin.paths.reference.wrapping.INSIDE`, :data:`~shoulder_pin.paths.reference.wrapping.WRAPPED` or
  :data:`~shoulder_pin.paths.reference.wrapping.MANDATORY` (the reference's ``res["code"]``).

The kernels allocate nothing, raise nothing and give finite results for finite inputs. Sums are formed
in the order numpy forms them in the reference (``np.linalg.norm`` row sums left to right, the row
``einsum`` as ``(x0 y0 + x2 y2) + x1 y1`` on x86-64 with AVX-512), so the only differences left are
the last-bit differences between numpy's vectorised ``arcsin``/``arccos``/``arctan2`` and the C
library's (which numba calls): with the C library's three functions the reference gives the kernels'
results bit for bit. Those last bits matter only where the reference is ill-posed (exact ties between
mirror solutions, arcs of nearly tangent segments, OpenSim's iteration running metres along the axis);
the test module states the floor there.

The two public kernels are compiled when this module is imported (for the signatures
``_SPHERE_SIG``/``_CYLINDER_SIG``; a few seconds the first time, then loaded from numba's cache). Called
from other compiled code each call costs ~20-30 ns of reference counting for the array arguments; the
scalar cores :func:`_sphere` and :func:`_cylinder` (inlined, scalars in, a tuple out) avoid it.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from shoulder_pin.paths.reference.wrapping import (
    _MAX_SPIRAL_ITERATIONS,
    _SPIRAL_STEP,
    _TANGENCY,
    INSIDE,
    MANDATORY,
    NO_WRAP,
    WRAPPED,
)

__all__ = ["GEODESIC", "ITERATED", "OPENSIM", "cylinder_wrap", "sphere_wrap"]

#: ``method`` values of :func:`cylinder_wrap` (the reference's "opensim", "iterated", "geodesic").
OPENSIM, ITERATED, GEODESIC = 0, 1, 2

_TWO_PI = 2.0 * math.pi
_THR = float(_TANGENCY)
_ROUNDS = int(_MAX_SPIRAL_ITERATIONS)
_STEP = float(_SPIRAL_STEP)

_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy"}  # numpy error model: no ZeroDivisionError
_jit = numba.njit(**_OPTIONS)
#: the scalar cores are inlined into their array wrappers (one function, no status check / refcounting)
_jit_inline = numba.njit(inline="always", **_OPTIONS)
#: the public kernels are compiled eagerly (at import, or loaded from the cache) for these types
_SPHERE_SIG = "int64(float64[:], float64[:], float64, int64, int64, float64[:])"
_CYLINDER_SIG = "int64(float64[:], float64[:], float64, float64, int64, int64, int64, float64[:])"


# ------------------------------------------------------------------------------------------ helpers
@_jit
def _dot(a0, a1, a2, b0, b1, b2):
    """Row dot product in numpy's ``einsum("ij,ij->i")`` order."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@_jit
def _norm(a0, a1, a2):
    """``np.linalg.norm`` of one row (squares summed left to right)."""
    return math.sqrt((a0 * a0 + a1 * a1) + a2 * a2)


@_jit
def _unit(a0, a1, a2):
    """``wrapping._unit`` of one row: zero stays zero."""
    n = _norm(a0, a1, a2)
    if n > 0.0:
        return a0 / n, a1 / n, a2 / n
    return 0.0, 0.0, 0.0


@_jit
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@_jit
def _comp(x0, x1, x2, axis):
    """Component ``axis`` of a point (no indexing, so a bad axis cannot read out of bounds)."""
    if axis == 0:
        return x0
    if axis == 1:
        return x1
    return x2


@_jit
def _dsign(x):
    """OpenSim's ``DSIGN``: +1 for ``x >= 0``, -1 otherwise."""
    return 1 if x >= 0.0 else -1


@_jit
def _clip1(x):
    return min(max(x, -1.0), 1.0)


# 6-wide forward-mode derivatives (d/d(p, s) of one scalar) as tuples, for the cylinder's Jacobian
#: the zero derivative
ZERO6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@_jit
def lin6(a, X, b, Y):
    """``a X + b Y`` for 6-wide derivatives ``X``, ``Y``."""
    return (a * X[0] + b * Y[0], a * X[1] + b * Y[1], a * X[2] + b * Y[2],
            a * X[3] + b * Y[3], a * X[4] + b * Y[4], a * X[5] + b * Y[5])


# ------------------------------------------------------------------------------------------ sphere
@_jit
def _sphere_tangents(x0, x1, x2, dist, n0, n1, n2, r):
    """The two tangent points of ``x`` in the plane of normal ``n`` (the reference's ``candidates``)."""
    y0, y1, y2 = -x0 / dist, -x1 / dist, -x2 / dist
    z0, z1, z2 = _cross(n0, n1, n2, y0, y1, y2)
    ang = math.asin(r / dist)
    ca, sa = math.cos(ang), math.sin(ang)
    L = dist * ca
    cy0, cy1, cy2 = ca * y0, ca * y1, ca * y2
    sz0, sz1, sz2 = sa * z0, sa * z1, sa * z2
    return (x0 + L * (cy0 - sz0), x1 + L * (cy1 - sz1), x2 + L * (cy2 - sz2),
            x0 + L * (cy0 + sz0), x1 + L * (cy1 + sz1), x2 + L * (cy2 + sz2))


@_jit_inline
def _sphere(p0, p1, p2, s0, s1, s2, r, axis, sign):
    """Scalar core of :func:`sphere_wrap`: ``(code, t1 (3), t2 (3), arc, far)``."""
    nw = (NO_WRAP, p0, p1, p2, s0, s1, s2, 0.0, 0.0)
    dp, ds = _norm(p0, p1, p2), _norm(s0, s1, s2)
    if dp < r or ds < r:
        return (INSIDE, p0, p1, p2, s0, s1, s2, 0.0, 0.0)
    # the line s + l (p - s) cuts the sphere with both roots in (0, 1)
    d0, d1, d2 = p0 - s0, p1 - s1, p2 - s2
    qa = _dot(d0, d1, d2, d0, d1, d2)
    qb = 2.0 * _dot(s0, s1, s2, d0, d1, d2)
    qc = ds * ds - r * r
    disc = qb * qb - 4.0 * qa * qc
    if not (qa > 0.0 and disc >= 0.0):
        return nw
    sq = math.sqrt(disc)
    l1 = (-qb + sq) / (2.0 * qa)
    l2 = (-qb - sq) / (2.0 * qa)
    if not (l1 > 0.0 and l1 < 1.0 and l2 > 0.0 and l2 < 1.0):
        return nw
    u0, u1, u2 = _unit(d0, d1, d2)
    mandatory = False
    if sign != 0:  # quadrant gate
        sp, ss = _dsign(_comp(p0, p1, p2, axis)), _dsign(_comp(s0, s1, s2, axis))
        on = sp == sign or ss == sign
        tt = _dot(p0, p1, p2, u0, u1, u2)
        m0, m1, m2 = p0 - tt * u0, p1 - tt * u1, p2 - tt * u2
        mand = _dot(m0, m1, m2, m0, m1, m2) < r * r and tt > 0.0 and tt < 1.0
        alt = sp != ss and _dsign(_comp(m0, m1, m2, axis)) != sign
        if on and not mand and not alt:
            return nw
        mandatory = on and mand
    # plane of the wrap
    h0, h1, h2 = _cross(u0, u1, u2, s0 / ds, s1 / ds, s2 / ds)
    if _norm(h0, h1, h2) < 1e-12:  # line through the centre: a fixed plane containing it
        a0, a1, a2 = abs(u0), abs(u1), abs(u2)
        k = 0
        if a1 < a0:
            k = 1
        if a2 < (a1 if k == 1 else a0):
            k = 2
        h0, h1, h2 = _cross(u0, u1, u2, 1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
    n0, n1, n2 = _unit(h0, h1, h2)
    a0, a1, a2, b0, b1, b2 = _sphere_tangents(p0, p1, p2, dp, n0, n1, n2, r)  # r1a, r1b
    c0, c1, c2, e0, e1, e2 = _sphere_tangents(s0, s1, s2, ds, n0, n1, n2, r)  # r2a, r2b
    rr = r * r
    j1 = _dot(a0, a1, a2, c0, c1, c2) / rr
    j2 = _dot(a0, a1, a2, e0, e1, e2) / rr
    j3 = _dot(b0, b1, b2, c0, c1, c2) / rr
    j4 = _dot(b0, b1, b2, e0, e1, e2) / rr
    k1 = j1 > j2 and j1 > j3 and j1 > j4
    k2 = not k1 and j2 > j3 and j2 > j4
    k3 = not k1 and not k2 and j3 > j4
    first_a, second_a = k1 or k2, k1 or k3
    far = False
    if sign != 0 and not (_dsign(_comp(p0, p1, p2, axis)) == sign and _dsign(_comp(s0, s1, s2, axis)) == sign):
        # a point off the active side: each tangent point by its alignment with -(p + s) ...
        g0, g1, g2 = _unit(-p0 - s0, -p1 - s1, -p2 - s2)
        fa = _dot(a0, a1, a2, g0, g1, g2) > _dot(b0, b1, b2, g0, g1, g2)
        sa = _dot(c0, c1, c2, g0, g1, g2) > _dot(e0, e1, e2, g0, g1, g2)
        x0, x1, x2 = (a0, a1, a2) if fa else (b0, b1, b2)
        y0, y1, y2 = (c0, c1, c2) if sa else (e0, e1, e2)
        v0, v1, v2 = (x0 - p0) + (y0 - s0), (x1 - p1) + (y1 - s1), (x2 - p2) + (y2 - s2)
        nv = _norm(v0, v1, v2)
        w = _comp(v0, v1, v2, axis) / nv if nv > 0.0 else 0.0
        if w * sign < 0.0:  # ... both flipped when the path points against the quadrant axis
            fa, sa = not fa, not sa
            x0, x1, x2 = (a0, a1, a2) if fa else (b0, b1, b2)
            y0, y1, y2 = (c0, c1, c2) if sa else (e0, e1, e2)
            v0, v1, v2 = (x0 - p0) + (y0 - s0), (x1 - p1) + (y1 - s1), (x2 - p2) + (y2 - s2)
        far = _dot(x0 + y0, x1 + y1, x2 + y2, v0, v1, v2) < 0.0
        first_a, second_a = fa, sa
    x0, x1, x2 = (a0, a1, a2) if first_a else (b0, b1, b2)
    y0, y1, y2 = (c0, c1, c2) if second_a else (e0, e1, e2)
    ang = math.acos(_clip1(_dot(x0, x1, x2, y0, y1, y2) / rr))
    if far:  # OpenSim's far-side wrap: angle = -(2 pi - angle), a negative arc
        ang = -(_TWO_PI - ang)
    return (MANDATORY if mandatory else WRAPPED, x0, x1, x2, y0, y1, y2, r * ang, 1.0 if far else 0.0)


@numba.njit(_SPHERE_SIG, **_OPTIONS)
def sphere_wrap(p, s, radius, axis, sign, out):
    """Wrap the segment ``p -> s`` over a sphere of ``radius`` [m] at the origin (sphere frame).

    Port of :func:`shoulder_pin.paths.reference.wrapping._sphere_core` (``inside="straight"``) for one segment; see the
    module docstring for the arguments and ``out``. Returns OpenSim's code.
    """
    res = _sphere(p[0], p[1], p[2], s[0], s[1], s[2], radius, axis, sign)
    code, out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = res
    return code


# ---------------------------------------------------------------------------------------- cylinder
@_jit
def _cyl_tangents(x0, x1, rho, r):
    """The xy parts of the two tangent candidates of a point at distance ``rho`` from the axis."""
    v0, v1 = x0 / rho, x1 / rho
    u0, u1 = 0.0 - v1, v0  # e_z x v
    f = r * r / rho
    g = r * math.sqrt(max(1.0 - (r / rho) * (r / rho), 0.0))
    b0, b1 = f * v0, f * v1
    return b0 + g * u0, b1 + g * u1, b0 - g * u0, b1 - g * u1


@_jit
def _slide(p0, p1, p2, s0, s1, s2, q10, q11, q20, q21, rp, rs, r, far):
    """``wrapping._slide`` for one segment: OpenSim's tangent heights ``z1``, ``z2``, and the choices
    made on the way (for :func:`shoulder_pin.kernels.wrap_jacobian`): whether the apex is the ``+r v``
    candidate, and whether each height is the plane's (else the end point's own)."""
    f = rp / (rp + rs)
    m0, m1, m2 = p0 + f * (s0 - p0), p1 + f * (s1 - p1), p2 + f * (s2 - p2)
    x0, x1, x2 = _unit(p0, p1, p2 - m2)  # axis point (0, 0, m2)
    y0, y1, y2 = _unit(s0, s1, s2 - m2)
    c0, c1, c2 = _cross(x0, x1, x2, y0, y1, y2)
    n0, n1, n2 = _unit(c0, c1, c2)
    v0, v1, v2 = _unit(0.0 - n1, n0, 0.0)  # e_z x pn
    e0, e1, e2 = m0 - r * v0, m1 - r * v1, m2 - (m2 + r * v2)  # mpt - apex candidate 1
    d1 = (e0 * e0 + e1 * e1) + e2 * e2
    e0, e1, e2 = m0 + r * v0, m1 + r * v1, m2 - (m2 - r * v2)  # mpt - apex candidate 2
    d2 = (e0 * e0 + e1 * e1) + e2 * e2
    apex_plus = (d1 < d2) != far
    if apex_plus:
        a0, a1, a2 = r * v0, r * v1, m2 + r * v2
    else:
        a0, a1, a2 = -(r * v0), -(r * v1), m2 - r * v2
    x0, x1, x2 = _unit(p0 - a0, p1 - a1, p2 - a2)
    y0, y1, y2 = _unit(s0 - a0, s1 - a1, s2 - a2)
    c0, c1, c2 = _cross(x0, x1, x2, y0, y1, y2)
    n0, n1, n2 = _unit(c0, c1, c2)
    dpl = -_dot(p0, p1, p2, n0, n1, n2)
    den = 20.0 * n2
    steep = abs(den) >= 1e-5
    z1p, ok1 = 0.0, False
    z2p, ok2 = 0.0, False
    if steep:
        h = p2 - 10.0
        tp = (-dpl - _dot(n0, n1, n2, q10, q11, 0.0 + h)) / den
        ok1 = tp >= -1e-5 and tp <= 1 + 1e-5
        z1p = h + 20.0 * tp
        h = s2 - 10.0
        tp = (-dpl - _dot(n0, n1, n2, q20, q21, 0.0 + h)) / den
        ok2 = tp >= -1e-5 and tp <= 1 + 1e-5
        z2p = h + 20.0 * tp
    zp, zq = p2, s2
    acc1 = ok1 and zq != 0.0 and abs(z1p - zq) < abs(zp - zq)
    if zq != 0.0:
        acc2 = ok2 and abs(z2p - zp) < abs(zq - zp)
    else:
        acc2 = ok2 and zp != zq
    return (z1p if acc1 else zp), (z2p if acc2 else zq), apex_plus, acc1, acc2


@_jit
def _off_tangent(ca, cb):
    """The reference's test ``abs(acos(ca) - acos(cb)) > 0.1 deg``, with the same answer, mostly without acos.

    Since ``|acos'| >= 1``, ``|acos(ca) - acos(cb)| >= |ca - cb|``; and it is at most
    ``|ca - cb| / sqrt(1 - m^2)`` with ``m = max(|ca|, |cb|)``. Where these bounds decide with a margin
    (1e-12 rad and 1e-9 relative: thousands of times the rounding of acos, < 1 ulp), the answer is the
    literal test's; otherwise (about 7 % of the tests on the library's segments) the literal test runs.
    """
    d = abs(ca - cb)
    if d > _THR + 1e-12:
        return True
    m = max(abs(ca), abs(cb))
    if d < (_THR - 1e-12) * math.sqrt((1.0 - m) * (1.0 + m)) * (1.0 - 1e-9):
        return False
    return abs(math.acos(ca) - math.acos(cb)) > _THR


@_jit
def _slid_height(z, x0, x1, x2, o0, o1, q0, q1, w0, w1, w2, tangent, dz, dx2, do0, do1, dg0, dg1, dw2):
    """One tangent point's step of the iteration (OpenSim's ``_adjust_tangent_point``): its height ``z``
    after the 0.1 deg test, whether it moved, and (``tangent``) the height's 6-wide derivative.

    ``x``: the path's end point; ``(o0, o1)``: the tangent point's horizontal offset from it; ``(q0, q1)``:
    the tangent point's horizontal position; ``w``: the neighbouring spiral point. If the angles of
    ``x → t`` and ``t → w`` with the axis differ by more than 0.1 deg, ``t`` slides 1.5 times the way to
    the point of its axis-parallel line closest to the line ``x w``. ``dz``, ``dx2``, ``do``, ``dw2`` and
    ``dg = d(w - x)`` (horizontal): the inputs' derivatives (forward mode, the test's outcome held fixed).
    """
    d2 = z - x2
    nn = math.sqrt(o0 * o0 + o1 * o1 + d2 * d2)
    ca = d2 / nn if nn > 0.0 else 0.0
    f0, f1, f2 = w0 - q0, w1 - q1, w2 - z
    nn = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    cb = f2 / nn if nn > 0.0 else 0.0
    if _off_tangent(ca, cb):
        g0, g1 = w0 - x0, w1 - x1
        gg = g0 * g0 + g1 * g1
        if gg > 0.0:
            u = (o0 * g0 + o1 * g1) / gg
            dzn = dz
            if tangent:  # z' = z + 1.5 (x2 + u (w2 - x2) - z), u = (o . g) / (g . g)
                du = lin6(g0 / gg, do0, g1 / gg, do1)
                du = lin6(1.0, du, (o0 - 2.0 * u * g0) / gg, dg0)
                du = lin6(1.0, du, (o1 - 2.0 * u * g1) / gg, dg1)
                dzn = lin6(-0.5, dz, 1.5 * (1.0 - u), dx2)
                dzn = lin6(1.0, dzn, 1.5 * (w2 - x2), du)
                dzn = lin6(1.0, dzn, 1.5 * u, dw2)
            return z + 1.5 * (x2 + u * (w2 - x2) - z), True, dzn
    return z, False, dz


@_jit
def _iterate(p0, p1, p2, s0, s1, s2, a0, a1, b0, b1, sw, za, zb, rk,
             tangent, dp0, dp1, dp2, ds0, ds1, ds2, da0, da1, db0, db1, dsw, dza, dzb):
    """``wrapping._iterate_tangency`` for one segment (a literal port): the iterated ``z1``, ``z2`` and,
    with ``tangent``, their 6-wide derivatives (the ``d*`` arguments are the inputs' derivatives; forward
    mode through every step, the step counts and tests held fixed; :data:`ZERO6` where unused).

    The only change is that the 0.1 deg tangency test is :func:`_off_tangent` (same answers, fewer acos).
    """
    x = rk * sw
    d0, d1 = a0 - p0, a1 - p1
    e0, e1 = b0 - s0, b1 - s1
    dd0, dd1, de0, de1 = lin6(1.0, da0, -1.0, dp0), lin6(1.0, da1, -1.0, dp1), lin6(1.0, db0, -1.0, ds0), lin6(1.0, db1, -1.0, ds1)
    dg0 = dg1 = dw2 = dax = ZERO6
    for _ in range(_ROUNDS):
        axial = zb - za
        n = np.floor(math.sqrt(x * x + axial * axial) / _STEP)
        if n < 2.0:
            break
        t = 1.0 / n
        # t1 against the spiral point at t
        ang = sw * t
        c, sn = math.cos(ang), math.sin(ang)
        w0, w1, w2 = c * a0 - sn * a1, sn * a0 + c * a1, za + t * axial
        if tangent:  # w = Rot(ang) a: dw = Rot(ang) da + dang (-w1, w0)
            dax = lin6(1.0, dzb, -1.0, dza)
            dg0 = lin6(1.0, lin6(c, da0, -sn, da1), -w1 * t, dsw)
            dg0 = lin6(1.0, dg0, -1.0, dp0)
            dg1 = lin6(1.0, lin6(sn, da0, c, da1), w0 * t, dsw)
            dg1 = lin6(1.0, dg1, -1.0, dp1)
            dw2 = lin6(1.0, dza, t, dax)
        za_new, moved1, dza_new = _slid_height(za, p0, p1, p2, d0, d1, a0, a1, w0, w1, w2,
                                               tangent, dza, dp2, dd0, dd1, dg0, dg1, dw2)
        # t2 against the spiral point at 1 - t (from the moved t1 and the old axial distance)
        ang = sw * (1.0 - t)
        c, sn = math.cos(ang), math.sin(ang)
        w0, w1, w2 = c * a0 - sn * a1, sn * a0 + c * a1, za_new + (1.0 - t) * axial
        if tangent:
            dg0 = lin6(1.0, lin6(c, da0, -sn, da1), -w1 * (1.0 - t), dsw)
            dg0 = lin6(1.0, dg0, -1.0, ds0)
            dg1 = lin6(1.0, lin6(sn, da0, c, da1), w0 * (1.0 - t), dsw)
            dg1 = lin6(1.0, dg1, -1.0, ds1)
            dw2 = lin6(1.0, dza_new, 1.0 - t, dax)
        zb, moved2, dzb = _slid_height(zb, s0, s1, s2, e0, e1, b0, b1, w0, w1, w2,
                                       tangent, dzb, ds2, de0, de1, dg0, dg1, dw2)
        moved = moved1 or moved2
        za, dza = za_new, dza_new
        if not moved:
            break
    return za, zb, dza, dzb


@_jit_inline
def _cylinder_select(p0, p1, p2, s0, s1, s2, r, axis, sign):
    """The cylinder's discrete choices: ``(code, q1 (2), q2 (2), far, long_wrap, rp, rs)``.

    ``code`` is INSIDE or NO_WRAP where the segment does not wrap (the rest then unused), else
    MANDATORY/WRAPPED; ``q1``, ``q2`` the tangent points' xy; ``far`` OpenSim's far-side flag for the
    apex, ``long_wrap`` its signed long-wrap rule; ``rp``, ``rs`` the end points' distances from the axis.
    """
    rp, rs = math.hypot(p0, p1), math.hypot(s0, s1)
    if rp < r or rs < r:
        return INSIDE, 0.0, 0.0, 0.0, 0.0, False, False, rp, rs
    # closest approach of the line to the axis; a line parallel to the axis never cuts (it still wraps
    # with a quadrant when both points are off the active side, as in the reference)
    d0, d1, d2 = s0 - p0, s1 - p1, s2 - p2
    dxy2 = d0 * d0 + d1 * d1
    cuts = False
    n0, n1, n2 = p0, p1, p2
    if not dxy2 <= 2e-13 * _dot(d0, d1, d2, d0, d1, d2):
        t12 = -(p0 * d0 + p1 * d1) / dxy2
        n0, n1, n2 = p0 + t12 * d0, p1 + t12 * d1, p2 + t12 * d2
        cuts = n0 * n0 + n1 * n1 < r * r and t12 > 0.0 and t12 < 1.0
    if sign == 0:
        if not cuts:
            return NO_WRAP, 0.0, 0.0, 0.0, 0.0, False, False, rp, rs
        mandatory = True
    else:
        sp, ss = _dsign(_comp(p0, p1, p2, axis)), _dsign(_comp(s0, s1, s2, axis))
        on = sp == sign or ss == sign
        alt = sp != ss and _dsign(_comp(n0, n1, n2, axis)) != sign
        if on and not cuts and not alt:
            return NO_WRAP, 0.0, 0.0, 0.0, 0.0, False, False, rp, rs
        mandatory = on and cuts
    a0, a1, b0, b1 = _cyl_tangents(p0, p1, rp, r)  # r1a, r1b (z = 0)
    c0, c1, e0, e1 = _cyl_tangents(s0, s1, rs, r)  # r2a, r2b
    far = False
    long_wrap = False
    if sign == 0:
        j1 = _dot(a0, a1, 0.0, c0, c1, 0.0)
        j2 = _dot(a0, a1, 0.0, e0, e1, 0.0)
        j3 = _dot(b0, b1, 0.0, c0, c1, 0.0)
        j4 = _dot(b0, b1, 0.0, e0, e1, 0.0)
        k1 = j1 > j2 and j1 > j3 and j1 > j4
        k2 = not k1 and j2 > j3 and j2 > j4
        k3 = not k1 and not k2 and j3 > j4
        first_a, second_a = k1 or k2, k1 or k3
    else:
        A1 = _dsign(_comp(a0, a1, 0.0 + p2, axis)) == sign
        B1 = _dsign(_comp(b0, b1, 0.0 + p2, axis)) == sign
        A2 = _dsign(_comp(c0, c1, 0.0 + s2, axis)) == sign
        B2 = _dsign(_comp(e0, e1, 0.0 + s2, axis)) == sign
        rr = r * r
        alpha = math.acos(_clip1(_dot(a0, a1, 0.0, e0, e1, 0.0) / rr))
        beta = math.acos(_clip1(_dot(b0, b1, 0.0, c0, c1, 0.0) / rr))
        gt = alpha > beta
        if A1 and B1:
            first_a, far = not A2, (not gt) if A2 else gt
        elif A1:
            first_a, far = True, gt
        elif B1 or A2:
            first_a, far = False, not gt
        elif B2:
            first_a, far = True, gt
        else:
            first_a, far = gt, True
        second_a = not first_a
        x0, x1 = (a0, a1) if first_a else (b0, b1)
        y0, y1 = (c0, c1) if second_a else (e0, e1)
        long_wrap = _dot(x0 + y0, x1 + y1, 0.0, ((x0 - p0) + y0) - s0, ((x1 - p1) + y1) - s1, 0.0) < 0.0
    q10, q11 = (a0, a1) if first_a else (b0, b1)
    q20, q21 = (c0, c1) if second_a else (e0, e1)
    return (MANDATORY if mandatory else WRAPPED), q10, q11, q20, q21, far, long_wrap, rp, rs


@_jit
def _tangent_rate(q0, q1, x0, x1, dx0, dx1):
    """6-wide derivative of a 2-D tangent point ``q`` (``q . q = r^2``, ``q . x = r^2``) from that of ``x``:
    ``dq = (q . dx) (2 / det) (q1, -q0)``, ``det = 2 (q0 x1 - q1 x0)``."""
    k = 2.0 / (2.0 * (q0 * x1 - q1 * x0))
    dqx = lin6(q0 * k, dx0, q1 * k, dx1)
    return lin6(q1, dqx, 0.0, dqx), lin6(-q0, dqx, 0.0, dqx)


@_jit
def _cross_rate(A0, A1, A2, B0, B1, B2, dA0, dA1, dA2, dB0, dB1, dB2):
    """6-wide derivative of ``A x B``."""
    return (lin6(1.0, lin6(B2, dA1, A1, dB2), -1.0, lin6(B1, dA2, A2, dB1)),
            lin6(1.0, lin6(B0, dA2, A2, dB0), -1.0, lin6(B2, dA0, A0, dB2)),
            lin6(1.0, lin6(B1, dA0, A0, dB1), -1.0, lin6(B0, dA1, A1, dB0)))


@_jit
def _plane_height(c0, c1, c2, u0, u1, dx2, dc0, dc1, dc2, du0, du1):
    """6-wide derivative of ``z = x2 + (c0 u0 + c1 u1) / c2`` (the height where the plane of normal ``c``
    through ``x`` meets the axis-parallel line at horizontal offset ``-u`` from ``x``)."""
    num = c0 * u0 + c1 * u1
    dnum = lin6(1.0, lin6(u0, dc0, c0, du0), 1.0, lin6(u1, dc1, c1, du1))
    return lin6(1.0, dx2, 1.0 / c2, lin6(1.0, dnum, -num / c2, dc2))


@_jit
def _slide_rates(p0, p1, p2, s0, s1, s2, q10, q11, q20, q21, rp, rs, r, apex_plus, acc1, acc2,
                 dq10, dq11, dq20, dq21, drp, drs):
    """6-wide derivatives of :func:`_slide`'s heights along its choices: the apex on the axis at the
    height ``m2``, its side ``v``, the plane through ``p``, ``s`` and the apex (``dp`` = unit rows)."""
    dp0, dp1, dp2, ds0, ds1, ds2 = _E[0], _E[1], _E[2], _E[3], _E[4], _E[5]
    f = rp / (rp + rs)
    df = lin6(rs / ((rp + rs) * (rp + rs)), drp, -rp / ((rp + rs) * (rp + rs)), drs)
    m2 = p2 + f * (s2 - p2)
    dm2 = lin6(1.0, lin6(1.0 - f, dp2, f, ds2), s2 - p2, df)
    P2, S2 = p2 - m2, s2 - m2
    dP2, dS2 = lin6(1.0, dp2, -1.0, dm2), lin6(1.0, ds2, -1.0, dm2)
    h0, h1 = -(P2 * s0 - p0 * S2), p1 * S2 - P2 * s1  # e_z x ((p - m) x (s - m)), xy
    dh0 = lin6(-1.0, lin6(s0, dP2, P2, ds0), 1.0, lin6(S2, dp0, p0, dS2))
    dh1 = lin6(1.0, lin6(S2, dp1, p1, dS2), -1.0, lin6(s1, dP2, P2, ds1))
    hn = math.hypot(h0, h1)
    v0, v1 = h0 / hn, h1 / hn
    vd = lin6(v0, dh0, v1, dh1)
    dv0, dv1 = lin6(1.0 / hn, dh0, -v0 / hn, vd), lin6(1.0 / hn, dh1, -v1 / hn, vd)
    sg = r if apex_plus else -r
    A0, A1, A2, B0, B1, B2 = p0 - sg * v0, p1 - sg * v1, P2, s0 - sg * v0, s1 - sg * v1, S2
    c0, c1, c2 = _cross(A0, A1, A2, B0, B1, B2)
    dc0, dc1, dc2 = _cross_rate(A0, A1, A2, B0, B1, B2, lin6(1.0, dp0, -sg, dv0), lin6(1.0, dp1, -sg, dv1), dP2,
                                lin6(1.0, ds0, -sg, dv0), lin6(1.0, ds1, -sg, dv1), dS2)
    dz1, dz2 = dp2, ds2
    if acc1:
        dz1 = _plane_height(c0, c1, c2, p0 - q10, p1 - q11, dp2, dc0, dc1, dc2,
                            lin6(1.0, dp0, -1.0, dq10), lin6(1.0, dp1, -1.0, dq11))
    if acc2:
        dz2 = _plane_height(c0, c1, c2, p0 - q20, p1 - q21, dp2, dc0, dc1, dc2,
                            lin6(1.0, dp0, -1.0, dq20), lin6(1.0, dp1, -1.0, dq21))
    return dz1, dz2


#: d(p, s)/d(p, s): the six unit rows
_E = ((1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
      (0.0, 0.0, 0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 1.0))


@_jit
def _cylinder_core(p0, p1, p2, s0, s1, s2, r, length, axis, sign, method, tangent):
    """Scalar core of :func:`cylinder_wrap`: ``(code, t1 (3), t2 (3), arc, sweep)`` and, with ``tangent``,
    the outputs' 6-wide derivatives with respect to ``(p, s)`` (forward mode along every step, each
    discrete choice held): ``(ok, dt1 (3), dt2 (3), darc)``, else ``(False, ZERO6, ...)``."""
    Z = ZERO6
    code, q10, q11, q20, q21, far, long_wrap, rp, rs = _cylinder_select(p0, p1, p2, s0, s1, s2, r, axis, sign)
    if code == INSIDE:
        return (INSIDE, p0, p1, p2, s0, s1, s2, 0.0, 0.0, False, Z, Z, Z, Z, Z, Z, Z)
    if code == NO_WRAP:
        return (NO_WRAP, p0, p1, p2, s0, s1, s2, 0.0, 0.0, False, Z, Z, Z, Z, Z, Z, Z)
    z1, z2, apex_plus, acc1, acc2 = _slide(p0, p1, p2, s0, s1, s2, q10, q11, q20, q21, rp, rs, r, far)
    half = 0.5 * length
    if (z1 < -half or z1 > half) and (z2 < -half or z2 > half):
        # OpenSim: both tangent points beyond the end caps (the code stays "no wrap")
        return (NO_WRAP, p0, p1, p2, s0, s1, s2, 0.0, 0.0, False, Z, Z, Z, Z, Z, Z, Z)
    Y, X = q10 * q21 - q11 * q20, _dot(q10, q11, 0.0, q20, q21, 0.0)
    ths = math.atan2(Y, X)
    sweep = -(_TWO_PI - ths) if long_wrap else ths
    theta = abs(sweep)
    ok = tangent
    dq10 = dq11 = dq20 = dq21 = drp = drs = dz1 = dz2 = dsweep = dtheta = Z
    if tangent:
        dq10, dq11 = _tangent_rate(q10, q11, p0, p1, _E[0], _E[1])
        dq20, dq21 = _tangent_rate(q20, q21, s0, s1, _E[3], _E[4])
        drp, drs = lin6(p0 / rp, _E[0], p1 / rp, _E[1]), lin6(s0 / rs, _E[3], s1 / rs, _E[4])
        dz1, dz2 = _slide_rates(p0, p1, p2, s0, s1, s2, q10, q11, q20, q21, rp, rs, r, apex_plus, acc1, acc2,
                                dq10, dq11, dq20, dq21, drp, drs)
        dY = lin6(1.0, lin6(q21, dq10, q10, dq21), -1.0, lin6(q20, dq11, q11, dq20))
        dX = lin6(1.0, lin6(q20, dq10, q10, dq20), 1.0, lin6(q21, dq11, q11, dq21))
        dsweep = lin6(X / (X * X + Y * Y), dY, -Y / (X * X + Y * Y), dX)
        dtheta = lin6(1.0 if sweep >= 0.0 else -1.0, dsweep, 0.0, dsweep)
    if method == ITERATED:
        z1, z2, dz1, dz2 = _iterate(p0, p1, p2, s0, s1, s2, q10, q11, q20, q21, sweep, z1, z2, r, tangent,
                                    _E[0], _E[1], _E[2], _E[3], _E[4], _E[5], dq10, dq11, dq20, dq21, dsweep,
                                    dz1, dz2)
    elif method == GEODESIC:  # unrolled cylinder: the path is straight in (arc length, z)
        l1 = math.sqrt(max(rp * rp - r * r, 0.0))
        l2 = math.sqrt(max(rs * rs - r * r, 0.0))
        H = l1 + r * theta + l2
        dz = s2 - p2
        if H > 0.0:
            z1 = p2 + dz * l1 / H
            z2 = p2 + dz * (l1 + r * theta) / H
            if tangent and l1 > 0.0 and l2 > 0.0:
                dl1 = lin6(rp / l1, drp, 0.0, drp)
                dl1t = lin6(1.0, dl1, r, dtheta)
                dH = lin6(1.0, dl1t, rs / l2, drs)
                ddz = lin6(1.0, _E[5], -1.0, _E[2])
                dz1 = lin6(1.0, _E[2], 1.0, lin6(l1 / H, ddz, dz / H, lin6(1.0, dl1, -l1 / H, dH)))
                dz2 = lin6(1.0, _E[2], 1.0, lin6((l1 + r * theta) / H, ddz, dz / H,
                                                 lin6(1.0, dl1t, -(l1 + r * theta) / H, dH)))
            else:
                ok = False
        else:
            z1, z2 = p2, s2
            ok = False
    arc = math.hypot(r * theta, z2 - z1)
    darc = Z
    if tangent and arc > 0.0:
        darc = lin6(r * theta * r / arc, dtheta, (z2 - z1) / arc, lin6(1.0, dz2, -1.0, dz1))
    elif tangent:
        ok = False
    return (code, q10, q11, 0.0 + z1, q20, q21, 0.0 + z2, arc, sweep, ok, dq10, dq11, dz1, dq20, dq21, dz2, darc)


@_jit_inline
def _cylinder(p0, p1, p2, s0, s1, s2, r, length, axis, sign, method):
    """Scalar core of :func:`cylinder_wrap`: ``(code, t1 (3), t2 (3), arc, sweep)``."""
    return _cylinder_core(p0, p1, p2, s0, s1, s2, r, length, axis, sign, method, False)[:9]


@numba.njit(_CYLINDER_SIG, **_OPTIONS)
def cylinder_wrap(p, s, radius, length, axis, sign, method, out):
    """Wrap the segment ``p -> s`` over a cylinder (axis local z, ``length`` along z) [m].

    Port of :func:`shoulder_pin.paths.reference.wrapping._cylinder_core` (``inside="straight"``,
    ``long_wrap_rule="opensim"``) for one segment; ``method`` is :data:`OPENSIM`, :data:`ITERATED` or
    :data:`GEODESIC` (any other value: OPENSIM). See the module docstring for the other arguments and
    ``out``. Returns OpenSim's code.
    """
    res = _cylinder(p[0], p[1], p[2], s[0], s[1], s[2], radius, length, axis, sign, method)
    code, out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = res
    return code

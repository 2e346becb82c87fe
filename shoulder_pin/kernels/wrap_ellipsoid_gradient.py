"""Exact gradient of OpenSim's ellipsoid wrap length with respect to the segment's end points.

OpenSim's ellipsoid wrap (:func:`shoulder_pin.kernels.wrap_ellipsoid.ellipsoid_wrap`, methods
"hybrid" and "midpoint") is not a shortest path: it is the shortest path *inside a plane* through the
end points ``X1``, ``X2`` and a surface point ``c1`` chosen by a heuristic. So the wrapped length
``l(X1, X2) = |X1 - T| + arc + |V - X2|`` is not an envelope: its gradient is not the pair of unit
vectors at the ends, and moment arms from those (OpenSim's ``computeMomentArm`` does that) differ from
``-dL/dq`` by up to ~2 mm on the default model. :func:`ellipsoid_wrap_gradient` gives the exact
gradient, in three parts (all in the ellipsoid frame; the wrap's scaling by ``3 / sum(radii)`` leaves
a gradient unchanged):

1. **In the plane** the path is a 2-D shortest path, so moving an end point with the plane fixed
   changes ``l`` by the unit vector from its tangent point: ``dl = e1 . dX1 + e2 . dX2``.
2. **Moving the plane** ``n . x = h`` (end points projected onto it) changes only the arc, which must
   stay on the ellipsoid: a section point ``g`` moves along the plane normal by
   ``dz = dh - dn . g`` and so, to stay on the surface ``phi = x^T diag(1/a^2) x = 1``, along the
   section's inward normal ``N`` by ``-dz (grad phi . n) / (grad phi . N)``. The first variation of a
   C1 curve's length, ``-int kappa N . W ds``, then gives
   ``dl = G_h dh + G_n . dn`` with ``G_h = int kappa q ds``, ``G_n = -int kappa q g ds`` and
   ``q = (grad phi . n) / (grad phi . N)``; the straight parts and the projected ends add nothing.
   On the section ellipse ``g = C + A cos(t) E1 + B sin(t) E2`` the integral runs over the normal
   angle ``psi`` (``kappa ds = d psi``, ``tan psi = (A / B) tan t``), in which the integrand is smooth
   even on slender sections, by :data:`QUAD_POINTS`-point Gauss-Legendre quadrature. For a sphere this
   reduces to ``dl/dh = -span h / rho``, the derivative of ``rho * span`` with ``rho = sqrt(r^2 - h^2)``.
   Where the arc leaves a tangent point against the straight part's direction (a path sent around
   the far side, e.g. by the quadrant's mirror) the path has a corner there, and the tangent point's
   own motion adds ``(u_in - u_out) . dT``; ``dT`` follows from ``T`` on the surface, in the plane and
   seen tangentially from the (projected) end point, by implicit differentiation.
3. **The plane's dependence on the end points**: ``n = unit((X1 - X2) x (X1 - c1))``, ``h = n . c1``,
   and ``c1(X1, X2)`` by the reverse (adjoint) pass through every step of the heuristic: the
   line-ellipsoid cut points ``R = X2 + l D`` (``dR = (I - D nu^T / (nu . D)) (dX2 + l dD)``, ``nu`` the
   surface normal), the closest points (``x = diag(a^2 / (a^2 + t)) u`` with ``t(u)`` OpenSim's
   Newton iterate, below; its 2-D reduction keeps one coordinate), the axial point and its fade, the
   fan of 298 closest points (its unit-vector sum), the blend weight, and the quadrant's mirror and pull.

The derivative is that of what the wrap computes, Newton iterations included: OpenSim's closest
points stop at ``|f| < 1e-9``, short of the surface on chord points deep inside (up to ~3e-3), so
each one is differentiated step by step along its iterates (forward mode), the fan's 298 in lockstep
with the forward pass. Where the heuristic is not smooth (a switch of the fan weight's branch, the
fade's corners, a Newton iteration stopping one step earlier: jumps of ~1e-12 m) it gives the
derivative of the branch it took. For an end point within 1e-4 of the surface (``on`` in OpenSim's
terms, its own tangent point) no gradient is given and the caller keeps the envelope.

Every function is ``@numba.njit(cache=True, error_model="numpy")`` (the fan's adjoint loop also
reassociates its sums, for SIMD), allocation-free (the fan's per-sample ``t`` and ``dt/du`` live on the
stack). A gradient costs ~4.5 µs on top of the wrap (which it also computes, to the bit).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from shoulder_pin.kernels.wrap_ellipsoid import (
    _FAN,
    _FAN_T,
    _MANDATORY,
    _MU_MAX,
    _MU_MIN,
    _NO_WRAP,
    _ROUNDOFF,
    _SV_BLEND,
    _TWO_PI,
    GEODESIC,
    _closest_2d,
    _closest_3d,
    _cross,
    _dot,
    _newton_2d_steps,
    _newton_3d_steps,
    _norm,
    _planar,
    _prelude,
    _quadrant,
    _special_axis,
    _stack_block,
    _start_3d,
    _unit,
    _unwrapped,
    _wrap_plane,
    ellipsoid_wrap,
)

__all__ = ["QUAD_POINTS", "RECORD", "ellipsoid_wrap_gradient", "ellipsoid_wrap_record", "ellipsoid_wrap_vjp",
           "ellipsoid_wrap_vjp_recorded"]

#: Gauss-Legendre points of the plane-variation integral
QUAD_POINTS = 24
_GL_X, _GL_W = np.polynomial.legendre.leggauss(QUAD_POINTS)


@numba.njit(cache=True, error_model="numpy")
def _closest_vjp(a0, a1, a2, u0, u1, u2, x0, x1, x2, b0, b1, b2, k):
    """``J^T b`` (= ``J b``) for the EXACT closest point ``x`` on the ellipsoid to ``u``.

    ``x + t diag(1/a^2) x = u`` and ``x^T diag(1/a^2) x = 1`` give ``J = M - m m^T / (nu . m)`` with
    ``nu = diag(1/a^2) x``, ``M = diag(1 / (1 + t / a^2))``, ``m = M nu``. ``k >= 0``: OpenSim's 2-D
    reduction, which keeps coordinate ``k`` (its row of ``J`` is the identity's). Used only for the
    degenerate branches of OpenSim's closest point (a coordinate within 2e-13 of zero), which have no
    Newton iteration to follow.
    """
    s0, s1, s2 = a0 * a0, a1 * a1, a2 * a2
    v0 = 0.0 if k == 0 else x0 / s0
    v1 = 0.0 if k == 1 else x1 / s1
    v2 = 0.0 if k == 2 else x2 / s2
    t = ((u0 - x0) * v0 + (u1 - x1) * v1 + (u2 - x2) * v2) / (v0 * v0 + v1 * v1 + v2 * v2)
    M0 = 1.0 if k == 0 else s0 / (t + s0)
    M1 = 1.0 if k == 1 else s1 / (t + s1)
    M2 = 1.0 if k == 2 else s2 / (t + s2)
    m0, m1, m2 = M0 * v0, M1 * v1, M2 * v2
    coef = (m0 * b0 + m1 * b1 + m2 * b2) / (m0 * v0 + m1 * v1 + m2 * v2)
    return M0 * b0 - coef * m0, M1 * b1 - coef * m1, M2 * b2 - coef * m2


@numba.njit(cache=True, error_model="numpy")
def _closest_2d_vjp(A, B, U, V, bx, by):
    """``J^T b`` of OpenSim's 2-D closest point (:func:`~shoulder_pin.kernels.wrap_ellipsoid._closest_2d`)
    as computed: its Newton iteration differentiated step by step (``_newton_2d_steps``)."""
    if abs(U) <= _ROUNDOFF or abs(V) <= _ROUNDOFF:  # degenerate branches: the exact closest point's J
        x, y = _closest_2d(A, B, U, V)
        rx, ry, _r = _closest_vjp(A, B, 1.0, U, V, 0.0, x, y, 0.0, bx, by, 0.0, 2)
        return rx, ry
    a2, b2 = A * A, B * B
    qu, qv = U / A, V / B
    if qu * qu + qv * qv < 1.0:
        t, gU, gV = 0.0, 0.0, 0.0
    else:
        r = math.hypot(U, V)
        amax = max(A, B)
        t, gU, gV = amax * r, amax * U / r, amax * V / r
    t, gU, gV = _newton_2d_steps(a2, b2, a2 * U * U, b2 * V * V, t, 2.0 * a2 * U, 2.0 * b2 * V, gU, gV, True)
    PA, QB = t + a2, t + b2
    coef = bx * a2 * U / (PA * PA) + by * b2 * V / (QB * QB)
    return bx * a2 / PA - coef * gU, by * b2 / QB - coef * gV


@numba.njit(cache=True, error_model="numpy")
def _closest_axis_vjp(a0, a1, a2, u0, u1, u2, b0, b1, b2, k):
    """``J^T b`` of :func:`~shoulder_pin.kernels.wrap_ellipsoid._closest_axis` (coordinate ``k`` kept)."""
    if k == 0:
        r1, r2 = _closest_2d_vjp(a1, a2, u1, u2, b1, b2)
        return b0, r1, r2
    if k == 1:
        r2, r0 = _closest_2d_vjp(a2, a0, u2, u0, b2, b0)
        return r0, b1, r2
    r0, r1 = _closest_2d_vjp(a0, a1, u0, u1, b0, b1)
    return r0, r1, b2


@numba.njit(cache=True, error_model="numpy")
def _closest3_vjp(a0, a1, a2, u0, u1, u2, x0, x1, x2, b0, b1, b2):
    """``J^T b`` of :func:`~shoulder_pin.kernels.wrap_ellipsoid._closest_3d` as computed: its 2-D cases,
    or its Newton iteration differentiated step by step (``_newton_3d_steps``); ``x`` is unused
    (kept for the call sites' symmetry with the forward pass)."""
    k = _special_axis(a0, a1, a2, u0, u1, u2)
    if k >= 0:
        return _closest_axis_vjp(a0, a1, a2, u0, u1, u2, b0, b1, b2, k)
    s0, s1, s2 = a0 * a0, a1 * a1, a2 * a2
    t = _start_3d(a0, a1, a2, u0, u1, u2)
    g0 = g1 = g2 = 0.0
    if t != 0.0:
        nu = _norm(u0, u1, u2)
        amax = max(a0, a1, a2)
        g0, g1, g2 = amax * u0 / nu, amax * u1 / nu, amax * u2 / nu
    t, g0, g1, g2 = _newton_3d_steps(s0, s1, s2, s0 * u0 * u0, s1 * u1 * u1, s2 * u2 * u2, t,
                                     2.0 * s0 * u0, 2.0 * s1 * u1, 2.0 * s2 * u2, g0, g1, g2, True)
    P, Q, R = t + s0, t + s1, t + s2
    coef = b0 * s0 * u0 / (P * P) + b1 * s1 * u1 / (Q * Q) + b2 * s2 * u2 / (R * R)
    return b0 * s0 / P - coef * g0, b1 * s1 / Q - coef * g1, b2 * s2 / R - coef * g2


@numba.njit(cache=True, error_model="numpy", inline="always")
def _add_sample(rb0, rb1, rb2, db0, db1, db2, tt, ub0, ub1, ub2):
    """A fan sample's adjoint ``ub`` of ``u = r + tt d`` added to those of ``r`` and ``d``."""
    return rb0 + ub0, rb1 + ub1, rb2 + ub2, db0 + tt * ub0, db1 + tt * ub1, db2 + tt * ub2


@numba.njit(cache=True, error_model="numpy", fastmath={"reassoc"})
def _fan_vjp(a0, a1, a2, r0, r1, r2, d0, d1, d2, T, GT0, GT1, GT2, g0, g1, g2, nv, gb0, gb1, gb2):
    """Adjoints of the chord start ``r`` and direction ``d`` from that of the fan direction ``g``.

    ``g = v / nv``, ``v = sum_j unit(x_j - u_j)``, ``u_j = r + t_j d``, ``x_j`` the closest point to ``u_j``
    as computed (``x_j = a^2 u_j / (t_j + a^2)``); ``T`` and ``GT0..2`` hold the forward pass's Newton
    ``t_j`` and ``dt_j/du_j`` (nan ``t``: a sample redone by ``_closest_3d``, differentiated here, one by
    one after the vectorised loop over the others; the sums are reassociated for SIMD).
    """
    n = _FAN - 2
    s0, s1, s2 = a0 * a0, a1 * a1, a2 * a2
    gg = _dot(g0, g1, g2, gb0, gb1, gb2)
    vb0, vb1, vb2 = (gb0 - gg * g0) / nv, (gb1 - gg * g1) / nv, (gb2 - gg * g2) / nv
    rb0 = rb1 = rb2 = db0 = db1 = db2 = 0.0
    odd = False
    for j in range(n):
        tt = _FAN_T[j]
        t = T[j]
        odd |= math.isnan(t)
        u0, u1, u2 = r0 + tt * d0, r1 + tt * d1, r2 + tt * d2
        nan_t = math.isnan(t)
        tz = 0.0 if nan_t else t  # nan samples below; their terms here are zeroed
        iP, iQ, iR = 1.0 / (tz + s0), 1.0 / (tz + s1), 1.0 / (tz + s2)
        x0, x1, x2 = s0 * u0 * iP, s1 * u1 * iQ, s2 * u2 * iR
        e0, e1, e2 = x0 - u0, x1 - u1, x2 - u2
        ne = math.sqrt((e0 * e0 + e2 * e2) + e1 * e1)
        use = (ne > 0.0) & (not nan_t)
        ine = 1.0 / ne if use else 0.0
        w0, w1, w2 = e0 * ine, e1 * ine, e2 * ine
        ww = w0 * vb0 + w1 * vb1 + w2 * vb2
        eb0, eb1, eb2 = (vb0 - ww * w0) * ine, (vb1 - ww * w1) * ine, (vb2 - ww * w2) * ine
        coef = eb0 * x0 * iP + eb1 * x1 * iQ + eb2 * x2 * iR  # x = a^2 u / (t(u) + a^2)
        gt0, gt1, gt2 = (GT0[j], GT1[j], GT2[j]) if use else (0.0, 0.0, 0.0)
        ub0 = eb0 * s0 * iP - coef * gt0 - eb0
        ub1 = eb1 * s1 * iQ - coef * gt1 - eb1
        ub2 = eb2 * s2 * iR - coef * gt2 - eb2
        rb0, rb1, rb2, db0, db1, db2 = _add_sample(rb0, rb1, rb2, db0, db1, db2, tt, ub0, ub1, ub2)
    if odd:
        for j in range(n):
            if not math.isnan(T[j]):
                continue
            tt = _FAN_T[j]
            u0, u1, u2 = r0 + tt * d0, r1 + tt * d1, r2 + tt * d2
            x0, x1, x2 = _closest_3d(a0, a1, a2, u0, u1, u2)
            e0, e1, e2 = x0 - u0, x1 - u1, x2 - u2
            ne = _norm(e0, e1, e2)
            if not ne > 0.0:
                continue
            w0, w1, w2 = e0 / ne, e1 / ne, e2 / ne
            ww = _dot(w0, w1, w2, vb0, vb1, vb2)
            eb0, eb1, eb2 = (vb0 - ww * w0) / ne, (vb1 - ww * w1) / ne, (vb2 - ww * w2) / ne
            j0, j1, j2 = _closest3_vjp(a0, a1, a2, u0, u1, u2, x0, x1, x2, eb0, eb1, eb2)
            rb0, rb1, rb2, db0, db1, db2 = _add_sample(rb0, rb1, rb2, db0, db1, db2, tt, j0 - eb0, j1 - eb1, j2 - eb2)
    return rb0, rb1, rb2, db0, db1, db2


@numba.njit(cache=True, error_model="numpy")
def _normal_angle_offset(A, B, th):
    """``phi(th) - th`` in (-pi, pi]: ``phi = atan2(A sin th, B cos th)`` is the section ellipse's normal angle."""
    d = math.atan2(A * math.sin(th), B * math.cos(th)) - th
    return d - _TWO_PI * math.floor((d + math.pi) / _TWO_PI)


@numba.njit(cache=True, error_model="numpy")
def _plane_adjoint(a0, a1, a2, n0, n1, n2, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, start, span):
    """``G_h`` and ``G_n`` (see the module docstring, part 2) for the arc ``[start, start + span]``.

    Integrated over the normal angle ``phi`` (``kappa ds = dphi``), in which the integrand is smooth
    even on a slender section (``A << B``), where the curvature peaks sharply in ``t``.
    """
    s0, s1, s2 = 1.0 / (a0 * a0), 1.0 / (a1 * a1), 1.0 / (a2 * a2)
    p_start = start + _normal_angle_offset(A, B, start)
    turn = span + _normal_angle_offset(A, B, start + span) - _normal_angle_offset(A, B, start)
    half = 0.5 * turn
    gh = gn0 = gn1 = gn2 = 0.0
    for i in range(_GL_X.shape[0]):
        phi = p_start + half * (1.0 + _GL_X[i])
        cp, sp = math.cos(phi), math.sin(phi)
        r = math.hypot(A * cp, B * sp)
        c, s = A * cp / r, B * sp / r  # cos, sin of the section angle t with normal angle phi
        p0 = C0 + A * c * E10 + B * s * E20
        p1 = C1 + A * c * E11 + B * s * E21
        p2 = C2 + A * c * E12 + B * s * E22
        # inward unit normal of the section ellipse: -(cos phi E1 + sin phi E2)
        N0, N1, N2 = -(cp * E10 + sp * E20), -(cp * E11 + sp * E21), -(cp * E12 + sp * E22)
        q0, q1, q2 = p0 * s0, p1 * s1, p2 * s2  # grad phi / 2
        q = _dot(q0, q1, q2, n0, n1, n2) / _dot(q0, q1, q2, N0, N1, N2)
        f = half * _GL_W[i] * q
        gh += f
        gn0 -= f * p0
        gn1 -= f * p1
        gn2 -= f * p2
    return gh, gn0, gn1, gn2


@numba.njit(cache=True, error_model="numpy")
def _cut_vjp(a0, a1, a2, R0, R1, R2, l, D0, D1, D2, rb0, rb1, rb2):
    """Adjoints ``(X2b, Db)`` of the cut point ``R = X2 + l D`` kept on the surface."""
    v0, v1, v2 = R0 / (a0 * a0), R1 / (a1 * a1), R2 / (a2 * a2)
    coef = _dot(D0, D1, D2, rb0, rb1, rb2) / _dot(v0, v1, v2, D0, D1, D2)
    z0, z1, z2 = rb0 - coef * v0, rb1 - coef * v1, rb2 - coef * v2
    return z0, z1, z2, l * z0, l * z1, l * z2


@numba.njit(cache=True, error_model="numpy")
def ellipsoid_wrap_gradient(p, s, radii, axis, sign, method, out, grad):
    """:func:`~shoulder_pin.kernels.wrap_ellipsoid.ellipsoid_wrap` and the gradient of its wrapped length.

    Args: as ``ellipsoid_wrap`` (``out`` (7,) receives exactly its ``t1``, ``t2``, arc); ``grad`` (7,)
    float64 receives ``dl/dp`` (0:3) and ``dl/ds`` (3:6) [m/m] of ``l = |p - t1| + arc + |t2 - s|`` in
    the ellipsoid frame and, in ``grad[6]``, 1.0 where it was computed: a MANDATORY wrap by the
    HYBRID or MIDPOINT method with neither end point on the surface (elsewhere 0.0, ``grad`` zero: the
    segment is straight, or a geodesic, whose gradient is the envelope's).

    Returns the wrap's code, as ``ellipsoid_wrap``.
    """
    return _ellipsoid_adjoint(p, s, radii, axis, sign, method, out, grad, True, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@numba.njit(cache=True, error_model="numpy")
def ellipsoid_wrap_vjp(p, s, radii, axis, sign, method, out, grad, t1b, t2b, arcb):
    """Vector–Jacobian product of the wrap's outputs: ``grad[0:3]`` = ``d(t1b . t1 + t2b . t2 + arcb arc)/dp``
    and ``grad[3:6]`` the same for ``s`` (ellipsoid frame; cotangents ``t1b``, ``t2b`` (3,), ``arcb``).

    The arc is ``l - |p - t1| - |s - t2|``, so ``d arc = dl - e1 . (dp - dt1) - e2 . (ds - dt2)``: the
    length's adjoint (scaled by ``arcb``) plus the tangent points' own motion, each by the implicit
    derivative of ``t`` on the surface, in the plane and seen tangentially from its end point (as the
    corner terms), which reaches the end points directly and through the plane. Other arguments and
    ``grad[6]`` as :func:`ellipsoid_wrap_gradient`; returns the wrap's code.
    """
    return _ellipsoid_adjoint(p, s, radii, axis, sign, method, out, grad, False,
                              t1b[0], t1b[1], t1b[2], t2b[0], t2b[1], t2b[2], arcb)


@numba.njit(cache=True, error_model="numpy")
def _ellipsoid_adjoint(p, s, radii, axis, sign, method, out, grad, of_length, tb0, tb1, tb2, vb0, vb1, vb2, ab):
    """The reverse pass of :func:`ellipsoid_wrap_gradient` (``of_length``: the gradient of ``l``) and of
    :func:`ellipsoid_wrap_vjp` (else: the product with the cotangents ``tb``, ``vb``, ``ab``)."""
    for i in range(7):
        grad[i] = 0.0
    T = numba.carray(_stack_block(), _FAN - 2)
    GT0 = numba.carray(_stack_block(), _FAN - 2)
    GT1 = numba.carray(_stack_block(), _FAN - 2)
    GT2 = numba.carray(_stack_block(), _FAN - 2)
    return _wrap_and_adjoint(p, s, radii, axis, sign, method, out, T, GT0, GT1, GT2, T, False, grad, of_length,
                             tb0, tb1, tb2, vb0, vb1, vb2, ab)


@numba.njit(cache=True, error_model="numpy")
def _wrap_and_adjoint(p, s, radii, axis, sign, method, out, T, GT0, GT1, GT2, record, record_only, grad, of_length,
                      tb0, tb1, tb2, vb0, vb1, vb2, ab):
    """The wrap in gradient mode (its fan's ``T``, ``GT0..2`` kept), then either its adjoint
    (:func:`_adjoint_core`) or, with ``record_only``, the heuristic's intermediates into ``record``."""
    if record_only:
        record[RECORD - 1] = 0.0
    if method == GEODESIC:
        return ellipsoid_wrap(p, s, radii, axis, sign, method, out)
    _unwrapped(p, s, out)
    pre = _prelude(p, s, radii)
    if pre[0] >= 0:
        return pre[0]
    fac, on1, on2 = pre[1], pre[11], pre[12]
    c1r, quad, plan = _wrap_plane(pre, axis, sign, method, T, GT0, GT1, GT2, not (on1 or on2))
    if not record_only:
        return _adjoint_core(pre, c1r, quad, plan, T, GT0, GT1, GT2, axis, out, grad, of_length,
                             tb0, tb1, tb2, vb0, vb1, vb2, ab)
    if not plan[0]:
        return _NO_WRAP
    out[0], out[1], out[2] = plan[17] / fac, plan[18] / fac, plan[19] / fac
    out[3], out[4], out[5] = plan[20] / fac, plan[21] / fac, plan[22] / fac
    out[6] = plan[23] / fac
    if not (on1 or on2):
        (record[0], record[1], record[2], record[3], record[4], record[5], record[6], record[7], record[8],
         record[9], record[10], record[11], record[12], record[13], record[14], record[15], record[16],
         record[17], record[18], record[19], record[20], record[21]) = c1r
        record[RECORD - 1] = 1.0
    return _MANDATORY


#: length of a :func:`ellipsoid_wrap_record` row: the heuristic's 22 intermediates and a "recorded" flag
RECORD = 23


@numba.njit(cache=True, error_model="numpy")
def ellipsoid_wrap_record(p, s, radii, axis, sign, method, out, record, fan):
    """:func:`~shoulder_pin.kernels.wrap_ellipsoid.ellipsoid_wrap` (``out`` to the bit) that keeps what its
    vector–Jacobian product needs, so that :func:`ellipsoid_wrap_vjp_recorded` need not wrap again:
    ``record`` (:data:`RECORD`,) the heuristic's ``c1`` and intermediates (``record[22]`` 1.0 where kept:
    a MANDATORY planar wrap, neither end point on the surface), ``fan`` (4, 296) its fan's Newton ``t``
    and ``dt/du``. Returns the wrap's code."""
    return _wrap_and_adjoint(p, s, radii, axis, sign, method, out, fan[0], fan[1], fan[2], fan[3], record, True,
                             record, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@numba.njit(cache=True, error_model="numpy")
def ellipsoid_wrap_vjp_recorded(p, s, radii, axis, sign, method, record, fan, out, grad, t1b, t2b, arcb):
    """:func:`ellipsoid_wrap_vjp` from an :func:`ellipsoid_wrap_record` of the same segment (its fan is not
    run again; the cut points, the quadrant rule and the planar path are). ``grad[6]`` 0.0 where nothing
    was recorded."""
    for i in range(7):
        grad[i] = 0.0
    if method == GEODESIC or record[RECORD - 1] != 1.0:
        return _NO_WRAP
    pre = _prelude(p, s, radii)
    if pre[0] >= 0:
        return pre[0]
    a0, a1, a2 = pre[2], pre[3], pre[4]
    c1r = (record[0], record[1], record[2], record[3], int(record[4]), record[5], record[6], record[7],
           record[8], int(record[9]), record[10], record[11], record[12] != 0.0, record[13], record[14],
           record[15], record[16], record[17], record[18], record[19], record[20], record[21])
    quad = _quadrant(a0, a1, a2, c1r[0], c1r[1], c1r[2], c1r[3], axis, sign)
    plan = _planar(a0, a1, a2, pre[5], pre[6], pre[7], pre[8], pre[9], pre[10], quad[0], quad[1], quad[2],
                   pre[11], pre[12])
    return _adjoint_core(pre, c1r, quad, plan, fan[0], fan[1], fan[2], fan[3], axis, out, grad, False,
                         t1b[0], t1b[1], t1b[2], t2b[0], t2b[1], t2b[2], arcb)


@numba.njit(cache=True, error_model="numpy")
def _adjoint_core(pre, c1r, quad, plan, T, GT0, GT1, GT2, axis, out, grad, of_length, tb0, tb1, tb2, vb0, vb1, vb2,
                  ab):
    """The adjoint of one wrap from its forward intermediates (:func:`_prelude`'s ``pre``, ``_c1``'s
    ``c1r``, ``_quadrant``'s ``quad``, ``_planar``'s ``plan``, the fan's ``T``, ``GT0..2``); writes
    ``out`` and ``grad`` (see :func:`_ellipsoid_adjoint`). Returns the wrap's code."""
    (_code, fac, a0, a1, a2, X10, X11, X12, X20, X21, X22, on1, on2,
     R10, R11, R12, R20, R21, R22, l1, l2, D0, D1, D2) = pre
    (cp0, cp1, cp2, fw, branch, F0, F1, F2, tb, best, mub_raw, fade, faded, mub, g0, g1, g2, nv,
     H0, H1, H2, wgt) = c1r
    c0, c1, c2, mirrored, wq = quad
    (good, n0, n1, n2, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, start, span,
     T0, T1, T2, V0, V1, V2, arc, th1, th2, from_t1) = plan
    if not good:
        return _NO_WRAP
    out[0], out[1], out[2] = T0 / fac, T1 / fac, T2 / fac
    out[3], out[4], out[5] = V0 / fac, V1 / fac, V2 / fac
    out[6] = arc / fac
    if on1 or on2:
        return _MANDATORY
    # 1. in the plane
    e0, e1, e2 = _unit(X10 - T0, X11 - T1, X12 - T2)
    f0, f1, f2 = _unit(X20 - V0, X21 - V1, X22 - V2)
    if of_length:  # dl = e1 . dX1 + e2 . dX2 with the plane fixed
        wt0 = wt1 = wt2 = wv0 = wv1 = wv2 = 0.0
        ab = 1.0
    else:  # arc = l - |X1 - T| - |X2 - V|: the in-plane terms cancel; T and V move with their cotangents
        wt0, wt1, wt2 = tb0 + ab * e0, tb1 + ab * e1, tb2 + ab * e2
        wv0, wv1, wv2 = vb0 + ab * f0, vb1 + ab * f1, vb2 + ab * f2
        e0 = e1 = e2 = f0 = f1 = f2 = 0.0
    # 2. the plane (n, h): dl = G_h dh + G_n . dn, h = n . c
    gh, gn0, gn1, gn2 = _plane_adjoint(a0, a1, a2, n0, n1, n2, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22,
                                       start, span)
    gh, gn0, gn1, gn2 = ab * gh, ab * gn0, ab * gn1, ab * gn2
    nb0, nb1, nb2 = gn0 + gh * c0, gn1 + gh * c1, gn2 + gh * c2
    cb0, cb1, cb2 = gh * n0, gh * n1, gh * n2
    # 2b. corners: where the arc leaves a tangent point against the straight part's direction (OpenSim's
    # path around the far side, e.g. after the quadrant's mirror) the tangent points' own motion counts
    sgn = 1.0 if from_t1 else -1.0
    x1j0 = x1j1 = x1j2 = x2j0 = x2j1 = x2j2 = 0.0
    for end in range(2):
        if end == 0:
            Y0, Y1, Y2, X0, Xa1, Xa2, th = T0, T1, T2, X10, X11, X12, th1
            v0, v1, v2 = _unit(T0 - X10, T1 - X11, T2 - X12)  # travel X1 -> T
        else:
            Y0, Y1, Y2, X0, Xa1, Xa2, th = V0, V1, V2, X20, X21, X22, th2
            v0, v1, v2 = _unit(X20 - V0, X21 - V1, X22 - V2)  # travel V -> X2
        sa, ca = math.sin(th), math.cos(th)
        t0, t1, t2 = _unit(sgn * (-A * sa * E10 + B * ca * E20), sgn * (-A * sa * E11 + B * ca * E21),
                           sgn * (-A * sa * E12 + B * ca * E22))  # arc's travel direction there
        if end == 0:
            w0, w1, w2 = v0 - t0, v1 - t1, v2 - t2
        else:
            w0, w1, w2 = t0 - v0, t1 - v1, t2 - v2
        if not _norm(w0, w1, w2) > 1e-9:
            w0 = w1 = w2 = 0.0
        # the tangent point's cotangent: the corner's (scaled) plus its own (zero for l)
        if end == 0:
            w0, w1, w2 = ab * w0 + wt0, ab * w1 + wt1, ab * w2 + wt2
        else:
            w0, w1, w2 = ab * w0 + wv0, ab * w1 + wv1, ab * w2 + wv2
        if not _norm(w0, w1, w2) > 0.0:
            continue
        # Y on the surface, in the plane, seen tangentially from X: F(Y; X, n, h) = 0
        r10, r11, r12 = 2.0 * Y0 / (a0 * a0), 2.0 * Y1 / (a1 * a1), 2.0 * Y2 / (a2 * a2)
        r30, r31, r32 = (2.0 * Y0 - X0) / (a0 * a0), (2.0 * Y1 - Xa1) / (a1 * a1), (2.0 * Y2 - Xa2) / (a2 * a2)
        q0, q1, q2 = _cross(n0, n1, n2, r30, r31, r32)
        det = _dot(r10, r11, r12, q0, q1, q2)
        # lambda = -J^-T w: lambda_j = -(r_k x r_l) . w / det
        lam2 = -_dot(*_cross(r30, r31, r32, r10, r11, r12), w0, w1, w2) / det
        lam3 = -_dot(*_cross(r10, r11, r12, n0, n1, n2), w0, w1, w2) / det
        # dF2 = T . dn - dh (h = n . c), dF3 = -(D Y) . dX
        nb0, nb1, nb2 = nb0 + lam2 * (Y0 - c0), nb1 + lam2 * (Y1 - c1), nb2 + lam2 * (Y2 - c2)
        cb0, cb1, cb2 = cb0 - lam2 * n0, cb1 - lam2 * n1, cb2 - lam2 * n2
        j0, j1, j2 = -lam3 * Y0 / (a0 * a0), -lam3 * Y1 / (a1 * a1), -lam3 * Y2 / (a2 * a2)
        if end == 0:
            x1j0, x1j1, x1j2 = j0, j1, j2
        else:
            x2j0, x2j1, x2j2 = j0, j1, j2
    # n = unit(k), k = bb x aa with bb = X1 - X2, aa = X1 - c
    bb0, bb1, bb2 = X10 - X20, X11 - X21, X12 - X22
    aa0, aa1, aa2 = X10 - c0, X11 - c1, X12 - c2
    k0, k1, k2 = _cross(bb0, bb1, bb2, aa0, aa1, aa2)
    nk = _norm(k0, k1, k2)
    nn = _dot(n0, n1, n2, nb0, nb1, nb2)
    kb0, kb1, kb2 = (nb0 - nn * n0) / nk, (nb1 - nn * n1) / nk, (nb2 - nn * n2) / nk
    ak0, ak1, ak2 = _cross(aa0, aa1, aa2, kb0, kb1, kb2)  # d(k)/d(bb) adjoint
    kb_0, kb_1, kb_2 = _cross(kb0, kb1, kb2, bb0, bb1, bb2)  # d(k)/d(aa) adjoint
    x1b0, x1b1, x1b2 = e0 + ak0 + kb_0 + x1j0, e1 + ak1 + kb_1 + x1j1, e2 + ak2 + kb_2 + x1j2
    x2b0, x2b1, x2b2 = f0 - ak0 + x2j0, f1 - ak1 + x2j1, f2 - ak2 + x2j2
    cb0, cb1, cb2 = cb0 - kb_0, cb1 - kb_1, cb2 - kb_2
    # 3a. the quadrant rule
    wgt_b = 0.0
    if mirrored:
        if wq > 0:
            um0, um1, um2 = cp0, cp1, cp2
            if axis == 0:
                um0 = -cp0 * (1.0 - wq)
            elif axis == 1:
                um1 = -cp1 * (1.0 - wq)
            else:
                um2 = -cp2 * (1.0 - wq)
            cb0, cb1, cb2 = _closest3_vjp(a0, a1, a2, um0, um1, um2, c0, c1, c2, cb0, cb1, cb2)
            cax = cp0 if axis == 0 else (cp1 if axis == 1 else cp2)
            bax = cb0 if axis == 0 else (cb1 if axis == 1 else cb2)
            if fw < 1.0:  # w = fw = 1 - wgt (branch 3)
                wgt_b -= cax * bax
            scale = -(1.0 - wq)
        else:
            scale = -1.0
        if axis == 0:
            cb0 *= scale
        elif axis == 1:
            cb1 *= scale
        else:
            cb2 *= scale
    # 3b. the heuristic's c1 from the cut points R1, R2 (and D)
    d0, d1, d2 = R20 - R10, R21 - R11, R22 - R12
    m0, m1, m2 = R10 + 0.5 * d0, R11 + 0.5 * d1, R12 + 0.5 * d2
    r1b0 = r1b1 = r1b2 = db0 = db1 = db2 = Db0 = Db1 = Db2 = 0.0
    mb0 = mb1 = mb2 = 0.0
    Fb0 = Fb1 = Fb2 = Hb0 = Hb1 = Hb2 = 0.0
    if branch == 0:
        mb0, mb1, mb2 = _closest3_vjp(a0, a1, a2, m0, m1, m2, cp0, cp1, cp2, cb0, cb1, cb2)
    elif branch == 1:
        Fb0, Fb1, Fb2 = cb0, cb1, cb2
    elif branch == 2:
        Hb0, Hb1, Hb2 = cb0, cb1, cb2
    else:
        z0, z1, z2 = wgt * F0 + (1 - wgt) * H0, wgt * F1 + (1 - wgt) * H1, wgt * F2 + (1 - wgt) * H2
        zb0, zb1, zb2 = _closest3_vjp(a0, a1, a2, z0, z1, z2, cp0, cp1, cp2, cb0, cb1, cb2)
        Fb0, Fb1, Fb2 = wgt * zb0, wgt * zb1, wgt * zb2
        Hb0, Hb1, Hb2 = (1 - wgt) * zb0, (1 - wgt) * zb1, (1 - wgt) * zb2
        wgt_b += _dot(F0 - H0, F1 - H1, F2 - H2, zb0, zb1, zb2)
        raw_w = (mub - _MU_MIN) / (_MU_MAX - _MU_MIN)
        mub_b = wgt_b / (_MU_MAX - _MU_MIN) if 0.0 < raw_w < 1.0 else 0.0
        raw_b = mub_b * fade if faded else mub_b
        fade_b = mub_b * (mub_raw - _MU_MIN) if faded else 0.0
        tb_fade = 0.0
        if 0.0 <= tb < _SV_BLEND:
            tb_fade = fade_b / _SV_BLEND
        elif 1.0 - _SV_BLEND < tb <= 1.0:
            tb_fade = -fade_b / _SV_BLEND
        # mub_raw = |D_best| / |D|
        nD = _norm(D0, D1, D2)
        Dk = D0 if best == 0 else (D1 if best == 1 else D2)
        sk = 1.0 if Dk >= 0 else -1.0
        cD = -raw_b * abs(Dk) / (nD * nD * nD)
        Db0, Db1, Db2 = cD * D0, cD * D1, cD * D2
        if best == 0:
            Db0 += raw_b * sk / nD
        elif best == 1:
            Db1 += raw_b * sk / nD
        else:
            Db2 += raw_b * sk / nD
    if branch == 1 or branch == 3:
        # F = OpenSim's 2-D closest point of u = R1 + tb d (coordinate `best` kept), tb = -R1[best] / d[best]
        u0, u1, u2 = R10 + tb * d0, R11 + tb * d1, R12 + tb * d2
        ub0, ub1, ub2 = _closest_axis_vjp(a0, a1, a2, u0, u1, u2, Fb0, Fb1, Fb2, best)
        r1b0, r1b1, r1b2 = r1b0 + ub0, r1b1 + ub1, r1b2 + ub2
        db0, db1, db2 = db0 + tb * ub0, db1 + tb * ub1, db2 + tb * ub2
        tb_b = _dot(d0, d1, d2, ub0, ub1, ub2) + (tb_fade if branch == 3 else 0.0)
        if best == 0:
            r1b0 -= tb_b / d0
            db0 += tb_b * R10 / (d0 * d0)
        elif best == 1:
            r1b1 -= tb_b / d1
            db1 += tb_b * R11 / (d1 * d1)
        else:
            r1b2 -= tb_b / d2
            db2 += tb_b * R12 / (d2 * d2)
    if branch == 2 or branch == 3:
        yb0, yb1, yb2 = _closest3_vjp(a0, a1, a2, m0 + g0, m1 + g1, m2 + g2, H0, H1, H2, Hb0, Hb1, Hb2)
        mb0, mb1, mb2 = yb0, yb1, yb2
        fr0, fr1, fr2, fd0, fd1, fd2 = _fan_vjp(a0, a1, a2, R10, R11, R12, d0, d1, d2, T, GT0, GT1, GT2,
                                                g0, g1, g2, nv, yb0, yb1, yb2)
        r1b0, r1b1, r1b2 = r1b0 + fr0, r1b1 + fr1, r1b2 + fr2
        db0, db1, db2 = db0 + fd0, db1 + fd1, db2 + fd2
    # m = R1 + d / 2, d = R2 - R1
    r1b0, r1b1, r1b2 = r1b0 + mb0, r1b1 + mb1, r1b2 + mb2
    db0, db1, db2 = db0 + 0.5 * mb0, db1 + 0.5 * mb1, db2 + 0.5 * mb2
    r2b0, r2b1, r2b2 = db0, db1, db2
    r1b0, r1b1, r1b2 = r1b0 - db0, r1b1 - db1, r1b2 - db2
    # 3c. the cut points R = X2 + l D on the surface; D = X1 - X2
    z0, z1, z2, y0, y1, y2 = _cut_vjp(a0, a1, a2, R10, R11, R12, l1, D0, D1, D2, r1b0, r1b1, r1b2)
    x2b0, x2b1, x2b2 = x2b0 + z0, x2b1 + z1, x2b2 + z2
    Db0, Db1, Db2 = Db0 + y0, Db1 + y1, Db2 + y2
    z0, z1, z2, y0, y1, y2 = _cut_vjp(a0, a1, a2, R20, R21, R22, l2, D0, D1, D2, r2b0, r2b1, r2b2)
    x2b0, x2b1, x2b2 = x2b0 + z0, x2b1 + z1, x2b2 + z2
    Db0, Db1, Db2 = Db0 + y0, Db1 + y1, Db2 + y2
    grad[0], grad[1], grad[2] = x1b0 + Db0, x1b1 + Db1, x1b2 + Db2
    grad[3], grad[4], grad[5] = x2b0 - Db0, x2b1 - Db1, x2b2 - Db2
    grad[6] = 1.0
    return _MANDATORY


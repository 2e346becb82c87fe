"""Compiled vector–Jacobian products of the sphere and cylinder wraps (obstacle frame, metres).

A path with two wrap objects reads, in OpenSim 4.6, tangent points of one pass and arcs of another
(see :mod:`shoulder_pin.paths`), so its length is not an envelope and its exact gradient needs, for
every wrap evaluation the length depends on, the full derivative of what that evaluation returns —
the tangent points ``t1``, ``t2`` and the arc — with respect to the segment's end points ``p``, ``s``.
The reverse pass of :mod:`shoulder_pin.kernels.path_adjoint` asks for it as a vector–Jacobian
product: given cotangents ``t1b``, ``t2b`` (3,) and ``arcb`` (scalar), ``grad[0:3]`` receives
``d(t1b . t1 + t2b . t2 + arcb * arc)/dp`` and ``grad[3:6]`` the same with respect to ``s``.

* **Sphere** (:func:`sphere_wrap_vjp`): OpenSim's tangent points are exact: ``t1`` lies on the sphere,
  is seen tangentially from ``p`` (``t1 . p = r^2``) and lies in the plane of ``p``, ``s`` and the
  centre (``t1 . (p x s) = 0``); ``t2`` likewise from ``s``. Their derivatives follow by implicit
  differentiation of these three equations, the arc ``r acos(t1 . t2 / r^2)`` (or OpenSim's far-side
  ``-r (2 pi - acos)``, same derivative) by the chain rule.
* **Cylinder** (:func:`cylinder_wrap_vjp`): OpenSim's tangent points are not exact: their xy parts are
  the 2-D tangents (``q . q = r^2``, ``q . x = r^2``, differentiated implicitly), their heights come
  from the plane through ``p``, ``s`` and an apex on the axis (``_slide``) and then from the 0.1 deg
  iteration (``_iterate``), which runs a floor-counted number of 1.5x slides. The heights are
  differentiated in forward mode through every step of both, all six input directions at once
  (derivatives as 6-tuples), with every discrete choice (apex side, accepted heights, step counts, the tangency test)
  held at the forward pass's: the derivative of the branch the wrap took.

The degenerate cases (a segment through the sphere's centre, an arc of 0 or pi on the sphere,
a cylinder wrap that is not one) give no product (``grad[6] = 0``); elsewhere ``grad[6] = 1``.
Allocation-free, ``error_model="numpy"``. Tested against central differences of the wraps
(``tests/test_wrap_gradient.py``).
"""

from __future__ import annotations

import math

import numba

from shoulder_pin.kernels.wrap_sphere_cylinder import (
    GEODESIC,
    ITERATED,
    _TWO_PI,
    _cross,
    ZERO6,
    _cylinder_select,
    _dot,
    _iterate,
    _norm,
    _slide,
    _sphere,
    lin6,
)
from shoulder_pin.wrapping import MANDATORY, WRAPPED

__all__ = ["cylinder_wrap_vjp", "sphere_wrap_vjp"]

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def _solve_transposed(r10, r11, r12, r20, r21, r22, r30, r31, r32, b0, b1, b2):
    """``lam`` with ``lam1 r1 + lam2 r2 + lam3 r3 = b`` (``Aᵀ lam = b`` for the rows ``r`` of ``A``), Cramer."""
    c0, c1, c2 = _cross(r20, r21, r22, r30, r31, r32)
    det = _dot(r10, r11, r12, c0, c1, c2)
    l1 = _dot(b0, b1, b2, c0, c1, c2) / det
    l2 = _dot(b0, b1, b2, *_cross(r30, r31, r32, r10, r11, r12)) / det
    l3 = _dot(b0, b1, b2, *_cross(r10, r11, r12, r20, r21, r22)) / det
    return l1, l2, l3, det


@_jit
def sphere_wrap_vjp(p, s, radius, axis, sign, t1b, t2b, arcb, grad):
    """Vector–Jacobian product of :func:`~shoulder_pin.kernels.wrap_sphere_cylinder.sphere_wrap`.

    ``p``, ``s`` (3,): the segment's end points in the sphere frame [m]; ``radius`` [m]; ``axis``,
    ``sign``: the quadrant; ``t1b``, ``t2b`` (3,), ``arcb``: cotangents of the tangent points and the
    arc. ``grad`` (7,): see the module docstring. Returns the wrap's code.
    """
    for i in range(7):
        grad[i] = 0.0
    code, x0, x1, x2, y0, y1, y2, arc, _far = _sphere(p[0], p[1], p[2], s[0], s[1], s[2], radius, axis, sign)
    if code != MANDATORY and code != WRAPPED:
        return code
    p0, p1, p2, s0, s1, s2 = p[0], p[1], p[2], s[0], s[1], s[2]
    r = radius
    m0, m1, m2 = _cross(p0, p1, p2, s0, s1, s2)  # normal of the wrap plane (unnormalised)
    cosang = _dot(x0, x1, x2, y0, y1, y2) / (r * r)
    sin2 = (1.0 - cosang) * (1.0 + cosang)
    if not (_norm(m0, m1, m2) > 1e-12 * _norm(p0, p1, p2) * _norm(s0, s1, s2) and sin2 > 1e-24):
        return code
    # arc = r * acos(t1 . t2 / r^2) (+ constant): its cotangent moves to the tangent points
    k = -arcb / (r * math.sqrt(sin2))
    a0, a1, a2 = t1b[0] + k * y0, t1b[1] + k * y1, t1b[2] + k * y2
    b0, b1, b2 = t2b[0] + k * x0, t2b[1] + k * x1, t2b[2] + k * x2
    # t1: |t1|^2 = r^2, t1 . p = r^2, t1 . m = 0;  dF = A dt1 + [0, t1 . dp, (s x t1) . dp + (t1 x p) . ds]
    l1, l2, l3, det = _solve_transposed(2.0 * x0, 2.0 * x1, 2.0 * x2, p0, p1, p2, m0, m1, m2, a0, a1, a2)
    u0, u1, u2 = _cross(s0, s1, s2, x0, x1, x2)
    w0, w1, w2 = _cross(x0, x1, x2, p0, p1, p2)
    gp0, gp1, gp2 = -(l2 * x0 + l3 * u0), -(l2 * x1 + l3 * u1), -(l2 * x2 + l3 * u2)
    gs0, gs1, gs2 = -l3 * w0, -l3 * w1, -l3 * w2
    # t2: |t2|^2 = r^2, t2 . s = r^2, t2 . m = 0;  dF = A dt2 + [0, t2 . ds, (s x t2) . dp + (t2 x p) . ds]
    n1, n2, n3, det2 = _solve_transposed(2.0 * y0, 2.0 * y1, 2.0 * y2, s0, s1, s2, m0, m1, m2, b0, b1, b2)
    u0, u1, u2 = _cross(s0, s1, s2, y0, y1, y2)
    w0, w1, w2 = _cross(y0, y1, y2, p0, p1, p2)
    gp0, gp1, gp2 = gp0 - n3 * u0, gp1 - n3 * u1, gp2 - n3 * u2
    gs0, gs1, gs2 = gs0 - (n2 * y0 + n3 * w0), gs1 - (n2 * y1 + n3 * w1), gs2 - (n2 * y2 + n3 * w2)
    if not (abs(det) > 0.0 and abs(det2) > 0.0):
        return code
    grad[0], grad[1], grad[2], grad[3], grad[4], grad[5] = gp0, gp1, gp2, gs0, gs1, gs2
    grad[6] = 1.0
    return code


@_jit
def _tangent_rate(q0, q1, x0, x1, dx0, dx1):
    """6-wide derivative of a 2-D tangent point ``q`` (``q . q = r^2``, ``q . x = r^2``) from that of ``x``."""
    k = 2.0 / (2.0 * (q0 * x1 - q1 * x0))
    dqx = lin6(q0 * k, dx0, q1 * k, dx1)  # d(q . x)-part: dq = (q . dx) (2 / det) (q1, -q0)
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


_E = ((1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
      (0.0, 0.0, 0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 1.0))


@_jit
def _cylinder_jacobian(p0, p1, p2, s0, s1, s2, r, length, axis, sign, method):
    """``(ok, dt1 (3 x 6), dt2 (3 x 6), darc (6))``: the cylinder wrap's outputs differentiated with
    respect to ``(p, s)``, six directions at once (6-wide forward mode)."""
    Z = ZERO6
    fail = (False, Z, Z, Z, Z, Z, Z, Z)
    code, q10, q11, q20, q21, far, long_wrap, rp, rs = _cylinder_select(p0, p1, p2, s0, s1, s2, r, axis, sign)
    if code != MANDATORY and code != WRAPPED:
        return fail
    z1, z2, apex_plus, acc1, acc2 = _slide(p0, p1, p2, s0, s1, s2, q10, q11, q20, q21, rp, rs, r, far)
    half = 0.5 * length
    if (z1 < -half or z1 > half) and (z2 < -half or z2 > half):
        return fail
    dp0, dp1, dp2, ds0, ds1, ds2 = _E[0], _E[1], _E[2], _E[3], _E[4], _E[5]
    # the tangent points' xy
    dq10, dq11 = _tangent_rate(q10, q11, p0, p1, dp0, dp1)
    dq20, dq21 = _tangent_rate(q20, q21, s0, s1, ds0, ds1)
    drp, drs = lin6(p0 / rp, dp0, p1 / rp, dp1), lin6(s0 / rs, ds0, s1 / rs, ds1)
    # _slide: the apex on the axis at the height m2, its side v, the plane through p, s and the apex
    f = rp / (rp + rs)
    df = lin6(rs / ((rp + rs) * (rp + rs)), drp, -rp / ((rp + rs) * (rp + rs)), drs)
    m2 = p2 + f * (s2 - p2)
    dm2 = lin6(1.0 - f, dp2, f, ds2)
    dm2 = lin6(1.0, dm2, s2 - p2, df)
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
    a0, a1 = sg * v0, sg * v1
    A0, A1, A2, B0, B1, B2 = p0 - a0, p1 - a1, P2, s0 - a0, s1 - a1, S2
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
    # the sweep angle
    Y, X = q10 * q21 - q11 * q20, _dot(q10, q11, 0.0, q20, q21, 0.0)
    dY = lin6(1.0, lin6(q21, dq10, q10, dq21), -1.0, lin6(q20, dq11, q11, dq20))
    dX = lin6(1.0, lin6(q20, dq10, q10, dq20), 1.0, lin6(q21, dq11, q11, dq21))
    ths = math.atan2(Y, X)
    sweep = -(_TWO_PI - ths) if long_wrap else ths
    dsweep = lin6(X / (X * X + Y * Y), dY, -Y / (X * X + Y * Y), dX)
    theta = abs(sweep)
    dtheta = lin6(1.0 if sweep >= 0.0 else -1.0, dsweep, 0.0, dsweep)
    if method == ITERATED:
        z1, z2, dz1, dz2 = _iterate(p0, p1, p2, s0, s1, s2, q10, q11, q20, q21, sweep, z1, z2, r,
                                    True, dp0, dp1, dp2, ds0, ds1, ds2, dq10, dq11, dq20, dq21, dsweep, dz1, dz2)
    elif method == GEODESIC:
        l1, l2 = math.sqrt(max(rp * rp - r * r, 0.0)), math.sqrt(max(rs * rs - r * r, 0.0))
        H = l1 + r * theta + l2
        if not (H > 0.0 and l1 > 0.0 and l2 > 0.0):
            return fail
        dl1, dl2 = lin6(rp / l1, drp, 0.0, drp), lin6(rs / l2, drs, 0.0, drs)
        dH = lin6(1.0, lin6(1.0, dl1, r, dtheta), 1.0, dl2)
        dz, l1t = s2 - p2, l1 + r * theta
        dl1t = lin6(1.0, dl1, r, dtheta)
        ddz = lin6(1.0, ds2, -1.0, dp2)
        z1 = p2 + dz * l1 / H
        z2 = p2 + dz * l1t / H
        dz1 = lin6(1.0, dp2, 1.0, lin6(l1 / H, ddz, dz / H, lin6(1.0, dl1, -l1 / H, dH)))
        dz2 = lin6(1.0, dp2, 1.0, lin6(l1t / H, ddz, dz / H, lin6(1.0, dl1t, -l1t / H, dH)))
    arc = math.hypot(r * theta, z2 - z1)
    if not arc > 0.0:
        return fail
    darc = lin6(r * theta * r / arc, dtheta, (z2 - z1) / arc, lin6(1.0, dz2, -1.0, dz1))
    return True, dq10, dq11, dz1, dq20, dq21, dz2, darc


@_jit
def cylinder_wrap_vjp(p, s, radius, length, axis, sign, method, t1b, t2b, arcb, grad):
    """Vector–Jacobian product of :func:`~shoulder_pin.kernels.wrap_sphere_cylinder.cylinder_wrap`.

    Arguments as ``cylinder_wrap`` (cylinder frame, metres), then the cotangents ``t1b``, ``t2b`` (3,)
    and ``arcb``; ``grad`` (7,): see the module docstring. One 6-wide forward-mode pass. Returns ``grad[6]``.
    """
    for i in range(7):
        grad[i] = 0.0
    ok, e0, e1, e2, f0, f1, f2, da = _cylinder_jacobian(p[0], p[1], p[2], s[0], s[1], s[2], radius, length, axis,
                                                        sign, method)
    if not ok:
        return 0.0
    for k in range(6):
        grad[k] = (t1b[0] * e0[k] + t1b[1] * e1[k] + t1b[2] * e2[k] + t2b[0] * f0[k] + t2b[1] * f1[k]
                   + t2b[2] * f2[k] + arcb * da[k])
    grad[6] = 1.0
    return 1.0

"""Compiled vector–Jacobian products of the sphere and cylinder wraps (obstacle frame, metres).

A path with two wrap objects reads, in OpenSim 4.6, tangent points of one pass and arcs of another
(see :mod:`shoulder_pin.paths.assemble`), so its length is not an envelope and its exact gradient needs, for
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
* **Cylinder** (:func:`cylinder_wrap_jacobian`, computed with the wrap; :func:`jacobian_vjp` the
  product): OpenSim's tangent points are not exact: their xy parts are
  the 2-D tangents (``q . q = r^2``, ``q . x = r^2``, differentiated implicitly), their heights come
  from the plane through ``p``, ``s`` and an apex on the axis (``_slide``) and then from the 0.1 deg
  iteration (``_iterate``), which runs a floor-counted number of 1.5x slides. The heights are
  differentiated in forward mode through every step of both, all six input directions at once
  (derivatives as 6-tuples), with every discrete choice (apex side, accepted heights, step counts, the tangency test)
  held at the forward pass's: the derivative of the branch the wrap took.

The degenerate cases (a segment through the sphere's centre, an arc of 0 or pi on the sphere,
a cylinder wrap that is not one) give no product (``grad[6] = 0``); elsewhere ``grad[6] = 1``.
Allocation-free, ``error_model="numpy"``. Tested against central differences of the wraps
(``tests/test_wrap_jacobian.py``).
"""

from __future__ import annotations

import math

import numba

from shoulder_pin.kernels.records import JACOBIAN, JACOBIAN_FLAG
from shoulder_pin.kernels.wrap_sphere_cylinder import (
    _cross,
    _cylinder_core,
    _dot,
    _norm,
    _sphere,
)
from shoulder_pin.paths.reference.wrapping import MANDATORY, WRAPPED

__all__ = ["JACOBIAN", "JACOBIAN_FLAG", "cylinder_wrap_jacobian", "jacobian_vjp", "sphere_wrap_vjp"]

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
    code, x0, x1, x2, y0, y1, y2, _arc, _far = _sphere(p[0], p[1], p[2], s[0], s[1], s[2], radius, axis, sign)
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
    _l1, l2, l3, det = _solve_transposed(2.0 * x0, 2.0 * x1, 2.0 * x2, p0, p1, p2, m0, m1, m2, a0, a1, a2)
    u0, u1, u2 = _cross(s0, s1, s2, x0, x1, x2)
    w0, w1, w2 = _cross(x0, x1, x2, p0, p1, p2)
    gp0, gp1, gp2 = -(l2 * x0 + l3 * u0), -(l2 * x1 + l3 * u1), -(l2 * x2 + l3 * u2)
    gs0, gs1, gs2 = -l3 * w0, -l3 * w1, -l3 * w2
    # t2: |t2|^2 = r^2, t2 . s = r^2, t2 . m = 0;  dF = A dt2 + [0, t2 . ds, (s x t2) . dp + (t2 x p) . ds]
    _n1, n2, n3, det2 = _solve_transposed(2.0 * y0, 2.0 * y1, 2.0 * y2, s0, s1, s2, m0, m1, m2, b0, b1, b2)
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
def cylinder_wrap_jacobian(p, s, radius, length, axis, sign, method, out, jac):
    """:func:`~shoulder_pin.kernels.wrap_sphere_cylinder.cylinder_wrap` (``out`` (8,) as there, to the bit)
    and its Jacobian in one 6-wide forward-mode pass: ``jac`` (43,) receives ``dt1/d(p, s)`` (rows 0:18, one
    row of 6 per coordinate), ``dt2/d(p, s)`` (18:36), ``d arc/d(p, s)`` (36:42) and in ``jac[42]`` 1.0
    where they were computed (a wrap that is one), else 0.0. Returns the wrap's code."""
    res = _cylinder_core(p[0], p[1], p[2], s[0], s[1], s[2], radius, length, axis, sign, method, True)
    code, out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = res[:9]
    ok, rows = res[9], res[10:]
    for i in range(7):
        row = rows[i]
        for k in range(6):
            jac[6 * i + k] = row[k]
    jac[JACOBIAN_FLAG] = 1.0 if ok else 0.0
    return code


@_jit
def jacobian_vjp(jac, t1b, t2b, arcb, grad):
    """``grad`` (7,) = the product of a :func:`cylinder_wrap_jacobian` ``jac`` with the cotangents
    (``grad[6]`` its flag)."""
    for k in range(6):
        grad[k] = (t1b[0] * jac[k] + t1b[1] * jac[6 + k] + t1b[2] * jac[12 + k] + t2b[0] * jac[18 + k]
                   + t2b[1] * jac[24 + k] + t2b[2] * jac[30 + k] + arcb * jac[36 + k])
    grad[6] = jac[JACOBIAN_FLAG]

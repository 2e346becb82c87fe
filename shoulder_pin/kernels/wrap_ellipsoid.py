"""Compiled ellipsoid wrapping: OpenSim 4.6's planar "hybrid" / "midpoint" path and the geodesic, one segment per call.

:func:`ellipsoid_wrap` wraps ONE straight segment ``p -> s`` over an ellipsoid centred at the origin
with semi-axes ``radii`` along the local x, y, z axes (the ellipsoid's frame; points and radii in
metres). It writes the tangent points ``t1`` (after ``p``), ``t2`` (before ``s``) and the arc length
on the surface between them, and returns OpenSim's ``WrapObject::WrapAction`` code
(:data:`shoulder_pin.paths.reference.wrapping.NO_WRAP`, ``INSIDE`` or ``MANDATORY``; OpenSim's ellipsoid never
returns ``WRAPPED``). An unwrapped segment gets ``t1 = p``, ``t2 = s``, arc 0.

The algorithm and every rule (scaling by ``3 / sum(radii)``, the inside test, the line-ellipsoid
cut, the plane point ``c1`` by the midpoint / axial / hybrid fan of 298 closest points, Eberly's
Newton closest points with OpenSim's 2-D reduction, quadrant mirroring and the fan-weight pull, the
plane section's tangent points in closed form, the exact arc length) are those of the numpy
reference :func:`shoulder_pin.paths.reference.wrap_ellipsoid.ellipsoid_core` with ``inside="straight"``, whose
module docstring derives them; that reference reproduces OpenSim 4.6's ``WrapEllipsoid::wrapLine``
(``OpenSim/Simulation/Wrap/WrapEllipsoid.cpp``). This module is a scalar port of the reference
(same operations in the same order, plain float arithmetic, no numpy temporaries, no allocation),
tested against it to round-off. Drawing data stay in the reference.

``method=GEODESIC`` is the reference's ``"geodesic"``: the hybrid path, then :func:`_geodesic` (Newton
shooting of the geodesic ODE from the horizon of ``p``: RK4 with 32 steps, at most 15 iterations to a
residual below 1e-13, the 2x2 Jacobian by forward differences of 1e-7, steps limited to 0.2), kept
only if it converged and is no longer than the planar path (+1e-12), else the hybrid result. Newton
usually lands on the reference's geodesic to ~1e-14 m; but on some segments its step-limited start
wanders for ~10 iterations and converges right at the 15-iteration cap, so the round-off of the
planar start (or of libm's vs numpy's cos / sin in the shooting) decides whether the geodesic or the
hybrid result is returned: about 1 in 1300 random shoulder-like segments, none of the model's own
(there the reference's own choice flips when ``p`` or ``s`` moves by one ulp). ~20-40 us per call.

The hybrid fan (298 closest-point Newton iterations along the chord, most of the cost) runs the
reference's iteration on all samples in lockstep, in loops over the samples that LLVM vectorises
(SIMD); every sample keeps the reference's start (0 inside, ``max(a) |u|`` outside) and stopping
rule (``|f| < 1e-9``, at most 64 evaluations, stop on a non-finite step, the ``t`` of the last
evaluation), so it ends on exactly the reference's iterate. Its scratch arrays live on the stack
(:func:`_stack_block`), nothing is allocated. Warm-starting each sample from its neighbour's root
was tried and rejected: the reference's ``t`` is only as accurate as ``|f| < 1e-9`` allows (for
samples near the centre or a principal plane its closest point can be far from converged), so a
warm start lands elsewhere and moves the path by up to ~3e-5 m on random shoulder-like segments
(1e-11 m on the model's own); and a chain of warm starts cannot be vectorised (it was 3x slower).

The incomplete elliptic integral of the second kind (:func:`ellipeinc`, ``scipy.special.ellipeinc``'s
convention ``E(phi | m)``) is computed with Carlson's symmetric integrals ``R_F`` and ``R_D`` by the
duplication algorithm (B. C. Carlson, Numer. Algorithms 10 (1995) 13-26) and the periodicity
``E(phi + k pi) = E(phi) + 2 k E(m)``.

Every function is ``@numba.njit(cache=True, error_model="numpy")`` (IEEE division: no exception,
and vectorisable loops). They compile on the first call (about 4-6 s) and are cached beside the
module (loading the cache takes ~0.2 s).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["GEODESIC", "HYBRID", "MIDPOINT", "ellipe", "ellipeinc", "ellipsoid_wrap"]

#: ``method`` argument of :func:`ellipsoid_wrap`
HYBRID, MIDPOINT, GEODESIC = 0, 1, 2

# OpenSim's WrapAction codes (shoulder_pin.paths.reference.wrapping)
_NO_WRAP, _INSIDE, _MANDATORY = 0, 1, 3

_ROUNDOFF = 2e-13  # |coordinate| below which OpenSim reduces the closest point to 2-D
_NEWTON_STEPS = 64
_NEWTON_TOL = 1e-9
_MU_MIN, _MU_MAX, _FAN, _SV_BLEND = 0.7073, 0.9, 300, 0.3
_FAN_T = np.arange(1, _FAN - 1) / _FAN  # chord fractions of the fan samples (as the reference's)
_TWO_PI = 2.0 * math.pi
_SURFACE = 1e-4  # |(x/a)^2 - 1| below which an end point is on the surface (its own tangent point)
# geodesic shooting (the reference's _geodesic): RK4 steps, Newton iterations, residual tolerance,
# forward-difference step of the Jacobian, largest Newton step (in psi [rad] and scaled length)
_GEO_STEPS, _GEO_ITERS, _GEO_TOL, _GEO_EPS, _GEO_MAX_STEP = 32, 15, 1e-13, 1e-7, 0.2

# Carlson's tolerances: (3 r)^(-1/6) for R_F, (r/4)^(-1/6) for R_D, r = 2^-53 (relative error r)
_RF_Q = (3.0 * 2.0 ** -53) ** (-1.0 / 6.0)
_RD_Q = (0.25 * 2.0 ** -53) ** (-1.0 / 6.0)


# ------------------------------------------------------------------------------------ small helpers
@numba.njit(cache=True, error_model="numpy")
def _dot(a0, a1, a2, b0, b1, b2):
    # the order in which numpy's einsum (x86-64 SIMD build) sums three products: results agree to the bit
    return (a0 * b0 + a2 * b2) + a1 * b1


@numba.njit(cache=True, error_model="numpy")
def _norm(v0, v1, v2):
    return math.sqrt((v0 * v0 + v1 * v1) + v2 * v2)


@numba.njit(cache=True, error_model="numpy")
def _unit(v0, v1, v2):
    """``v / |v|``, zero for a zero vector (the reference's ``_unit``)."""
    n = _norm(v0, v1, v2)
    if n > 0.0:
        return v0 / n, v1 / n, v2 / n
    return 0.0, 0.0, 0.0


@numba.njit(cache=True, error_model="numpy")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True, error_model="numpy")
def _sign(x):
    """``np.sign`` (NaN stays NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return x


@numba.njit(cache=True, error_model="numpy")
def _mod_2pi(x):
    """``np.mod(x, 2 pi)``: the remainder with the sign of ``2 pi`` (Python's float ``%``, as numpy's)."""
    return x % _TWO_PI


# ------------------------------------------------------------------------- elliptic integral E(phi|m)
@numba.njit(cache=True, error_model="numpy")
def _rf_rd(x, y, z):
    """Carlson's ``R_F(x, y, z)`` and ``R_D(x, y, z)`` (``x, y >= 0``, at most one zero, ``z > 0``).

    One duplication sequence serves both (they share the arguments); it runs until both series
    have converged to double precision, then the fifth-order series of Carlson (1995) are summed.
    """
    af0 = (x + y + z) / 3.0
    ad0 = (x + y + 3.0 * z) / 5.0
    qf = _RF_Q * max(abs(af0 - x), abs(af0 - y), abs(af0 - z))
    qd = _RD_Q * max(abs(ad0 - x), abs(ad0 - y), abs(ad0 - z))
    af, ad = af0, ad0
    xn, yn, zn = x, y, z
    fac = 1.0  # 4^-n
    tail = 0.0  # sum of 4^-k / (sqrt(z_k) (z_k + lambda_k))
    for _ in range(64):
        if qf * fac < abs(af) and qd * fac < abs(ad):
            break
        sx, sy, sz = math.sqrt(xn), math.sqrt(yn), math.sqrt(zn)
        lam = sx * (sy + sz) + sy * sz
        tail += fac / (sz * (zn + lam))
        fac *= 0.25
        xn, yn, zn = 0.25 * (xn + lam), 0.25 * (yn + lam), 0.25 * (zn + lam)
        af, ad = 0.25 * (af + lam), 0.25 * (ad + lam)
    X = (af0 - x) * fac / af
    Y = (af0 - y) * fac / af
    Z = -(X + Y)
    e2 = X * Y - Z * Z
    e3 = X * Y * Z
    rf = (1.0 - e2 / 10.0 + e3 / 14.0 + e2 * e2 / 24.0 - 3.0 * e2 * e3 / 44.0) / math.sqrt(af)
    X = (ad0 - x) * fac / ad
    Y = (ad0 - y) * fac / ad
    Z = -(X + Y) / 3.0
    xy, zz = X * Y, Z * Z
    e2 = xy - 6.0 * zz
    e3 = (3.0 * xy - 8.0 * zz) * Z
    e4 = 3.0 * (xy - zz) * zz
    e5 = xy * zz * Z
    series = (1.0 - 3.0 * e2 / 14.0 + e3 / 6.0 + 9.0 * e2 * e2 / 88.0 - 3.0 * e4 / 22.0
              - 9.0 * e2 * e3 / 52.0 + 3.0 * e5 / 26.0)
    rd = fac * series / (ad * math.sqrt(ad)) + 3.0 * tail
    return rf, rd


@numba.njit(cache=True, error_model="numpy")
def ellipe(m):
    """Complete elliptic integral of the second kind ``E(m)`` (``scipy.special.ellipe``), ``m < 1``."""
    y = 1.0 - m
    rf, rd = _rf_rd(0.0, y, 1.0)
    return rf - m / 3.0 * rd


@numba.njit(cache=True, error_model="numpy")
def _ellipeinc_reduced(r, m):
    """``E(r | m)`` for ``|r| <= pi/2`` (a hair beyond is harmless)."""
    sn = math.sin(r)
    cn = math.cos(r)
    if sn == 0.0:
        return r
    rf, rd = _rf_rd(cn * cn, 1.0 - m * sn * sn, 1.0)
    return sn * rf - m / 3.0 * (sn * sn * sn) * rd


@numba.njit(cache=True, error_model="numpy")
def _split(phi):
    """``phi = k pi + r`` with ``|r| <= pi/2``; returns ``(k, r)``."""
    k = math.floor(phi / math.pi + 0.5)
    return k, phi - k * math.pi


@numba.njit(cache=True, error_model="numpy")
def ellipeinc(phi, m):
    """Incomplete elliptic integral of the second kind ``E(phi | m)`` (``scipy.special.ellipeinc``).

    Any real ``phi`` [rad] (``E(phi + k pi) = E(phi) + 2 k E(m)``), parameter ``m < 1``.
    """
    k, r = _split(phi)
    e = _ellipeinc_reduced(r, m)
    if k != 0.0:
        e += 2.0 * k * ellipe(m)
    return e


@numba.njit(cache=True, error_model="numpy")
def _arc(B, m, th0, dth):
    """``B (E(th0 + dth | m) - E(th0 | m))``: the reference's ``_arc`` (one complete ``E(m)`` at most)."""
    k1, r1 = _split(th0 + dth)
    k0, r0 = _split(th0)
    e1 = _ellipeinc_reduced(r1, m)
    e0 = _ellipeinc_reduced(r0, m)
    if k0 != 0.0 or k1 != 0.0:
        ec = ellipe(m)
        e1 += 2.0 * k1 * ec
        e0 += 2.0 * k0 * ec
    return B * (e1 - e0)


# ----------------------------------------------------------------------- closest points (Eberly)
@numba.njit(cache=True, error_model="numpy")
def _newton_2d_steps(a2, b2, au, bv, t, eU, eV, gU, gV, want_grad):
    """Eberly's 2-D iteration (OpenSim's stopping rule); the ``t`` of the last evaluated ``f``.

    With ``want_grad`` it also carries ``dt/d(U, V)`` along the iterates (forward mode, for
    :mod:`shoulder_pin.kernels.wrap_ellipsoid_gradient`): ``g`` its start, ``e = d(au, bv)/d(U, V)``.
    """
    used, hU, hV = t, gU, gV
    for _ in range(_NEWTON_STEPS):
        used, hU, hV = t, gU, gV
        P = t + a2
        Q = t + b2
        f = P * P * Q * Q - au * Q * Q - bv * P * P
        if not abs(f) >= _NEWTON_TOL:
            break
        den = 2.0 * (P * Q * (P + Q) - au * Q - bv * P)
        if den == 0.0:
            break
        step = f / den
        if not math.isfinite(step):
            break
        if want_grad:  # t' = t - f/f_t: dt' = dt - ((f_t dt + f_c dc) f_t - f (f_tt dt + f_tc dc)) / f_t^2
            dd = 2.0 * ((P + Q) * (P + Q) + 2.0 * P * Q - au - bv)
            inv = 1.0 / (den * den)
            gU = gU - ((den * gU - Q * Q * eU) * den - f * (dd * gU - 2.0 * Q * eU)) * inv
            gV = gV - ((den * gV - P * P * eV) * den - f * (dd * gV - 2.0 * P * eV)) * inv
        t = t - step
    return used, hU, hV


@numba.njit(cache=True, error_model="numpy")
def _newton_2d(a2, b2, au, bv, t):
    """Eberly's 2-D iteration (OpenSim's stopping rule); the ``t`` of the last evaluated ``f``."""
    return _newton_2d_steps(a2, b2, au, bv, t, 0.0, 0.0, 0.0, 0.0, False)[0]


@numba.njit(cache=True, error_model="numpy")
def _f3(t, s0, s1, s2, c0, c1, c2):
    """Eberly's 3-D function ``f(t)`` and ``f'(t)`` (``s = a^2``, ``c = a^2 u^2``) with its products."""
    P = t + s0
    Q = t + s1
    R = t + s2
    PQ = P * Q
    QR = Q * R
    PR = P * R
    PQR = PQ * R
    f = PQR * PQR - c0 * (QR * QR) - c1 * (PR * PR) - c2 * (PQ * PQ)
    fp = 2.0 * (PQR * (QR + PR + PQ) - c0 * Q * R * (Q + R) - c1 * P * R * (P + R) - c2 * P * Q * (P + Q))
    return f, fp, P, Q, R, PQ, QR, PR, PQR


@numba.njit(cache=True, error_model="numpy")
def _tangent_3d(f, fp, P, Q, R, PQ, QR, PR, PQR, c0, c1, c2, e0, e1, e2, g0, g1, g2):
    """``dt/du`` after one Newton step ``t' = t - f/f_t`` from ``dt/du = g`` (``e = dc/du``, diagonal):
    ``dt' = dt - ((f_t dt + f_c dc) f_t - f (f_tt dt + f_tc dc)) / f_t^2``."""
    S2 = QR + PR + PQ
    fpp = 2.0 * (S2 * S2 + 2.0 * PQR * (P + Q + R) - c0 * ((Q + R) * (Q + R) + 2.0 * QR)
                 - c1 * ((P + R) * (P + R) + 2.0 * PR) - c2 * ((P + Q) * (P + Q) + 2.0 * PQ))
    inv = 1.0 / (fp * fp)
    return (g0 - ((fp * g0 - QR * QR * e0) * fp - f * (fpp * g0 - 2.0 * QR * (Q + R) * e0)) * inv,
            g1 - ((fp * g1 - PR * PR * e1) * fp - f * (fpp * g1 - 2.0 * PR * (P + R) * e1)) * inv,
            g2 - ((fp * g2 - PQ * PQ * e2) * fp - f * (fpp * g2 - 2.0 * PQ * (P + Q) * e2)) * inv)


@numba.njit(cache=True, error_model="numpy")
def _newton_3d_steps(s0, s1, s2, c0, c1, c2, t, e0, e1, e2, g0, g1, g2, want_grad):
    """Eberly's 3-D iteration (``s = a^2``, ``c = a^2 u^2``, OpenSim's stopping rule); the ``t`` of the
    last evaluated ``f``, and with ``want_grad`` its ``dt/du`` carried along the iterates
    (:func:`_tangent_3d`; ``g`` its start, ``e = dc/du``)."""
    used, h0, h1, h2 = t, g0, g1, g2
    for _ in range(_NEWTON_STEPS):
        used, h0, h1, h2 = t, g0, g1, g2
        f, fp, P, Q, R, PQ, QR, PR, PQR = _f3(t, s0, s1, s2, c0, c1, c2)
        if not abs(f) >= _NEWTON_TOL:
            break
        if fp == 0.0:
            break
        step = f / fp
        if not math.isfinite(step):
            break
        if want_grad:
            g0, g1, g2 = _tangent_3d(f, fp, P, Q, R, PQ, QR, PR, PQR, c0, c1, c2, e0, e1, e2, g0, g1, g2)
        t = t - step
    return used, h0, h1, h2


@numba.njit(cache=True, error_model="numpy")
def _newton_3d(s0, s1, s2, c0, c1, c2, t):
    """Eberly's 3-D iteration (``s = a^2``, ``c = a^2 u^2``, OpenSim's stopping rule); the ``t`` of the
    last evaluated ``f``."""
    return _newton_3d_steps(s0, s1, s2, c0, c1, c2, t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False)[0]


@numba.njit(cache=True, error_model="numpy")
def _closest_2d(A, B, U, V):
    """``WrapEllipsoid::closestPointToEllipse``: closest point on ``(x/A)^2 + (y/B)^2 = 1`` to ``(U, V)``."""
    nx = abs(U) <= _ROUNDOFF
    ny = abs(V) <= _ROUNDOFF
    if nx and ny:
        if A < B:
            return (-A if U < 0 else A), V
        return U, (-B if V < 0 else B)
    if nx:
        if A >= B or abs(V) >= B - A * A / B:
            return U, (B if V >= 0 else -B)
        yx = B * B * V / (B * B - A * A)
        q = yx / B
        return A * math.sqrt(abs(1 - q * q)), yx
    if ny:
        if B >= A or abs(U) >= A - B * B / A:
            return (A if U >= 0 else -A), V
        xy = A * A * U / (A * A - B * B)
        q = xy / A
        return xy, B * math.sqrt(abs(1 - q * q))
    a2 = A * A
    b2 = B * B
    qu = U / A
    qv = V / B
    t = 0.0 if qu * qu + qv * qv < 1.0 else max(A, B) * math.hypot(U, V)
    t = _newton_2d(a2, b2, a2 * U * U, b2 * V * V, t)
    return a2 * U / (t + a2), b2 * V / (t + b2)


@numba.njit(cache=True, error_model="numpy")
def _closest_axis(a0, a1, a2, u0, u1, u2, k):
    """OpenSim's 2-D reduction: keep coordinate ``k`` and solve in the other two (its argument order)."""
    if k == 0:
        x1, x2 = _closest_2d(a1, a2, u1, u2)
        return u0, x1, x2
    if k == 1:
        x2, x0 = _closest_2d(a2, a0, u2, u0)
        return x0, u1, x2
    x0, x1 = _closest_2d(a0, a1, u0, u1)
    return x0, x1, u2


@numba.njit(cache=True, error_model="numpy")
def _special_axis(a0, a1, a2, u0, u1, u2):
    """The coordinate OpenSim drops (``|u_i| <= 2e-13``, smallest sum of the other radii), or -1."""
    special = -1
    best = math.inf
    if abs(u0) <= _ROUNDOFF and a1 + a2 < best:
        special, best = 0, a1 + a2
    if abs(u1) <= _ROUNDOFF and a0 + a2 < best:
        special, best = 1, a0 + a2
    if abs(u2) <= _ROUNDOFF and a0 + a1 < best:
        special = 2
    return special


@numba.njit(cache=True, error_model="numpy")
def _start_3d(a0, a1, a2, u0, u1, u2):
    """The reference's Newton start: 0 inside, ``max(a) |u|`` outside."""
    q0 = u0 / a0
    q1 = u1 / a1
    q2 = u2 / a2
    if _dot(q0, q1, q2, q0, q1, q2) < 1.0:
        return 0.0
    return max(a0, a1, a2) * _norm(u0, u1, u2)


@numba.njit(cache=True, error_model="numpy")
def _closest_3d(a0, a1, a2, u0, u1, u2):
    """``WrapEllipsoid::findClosestPoint`` (no forced axis): closest surface point to ``u``."""
    k = _special_axis(a0, a1, a2, u0, u1, u2)
    if k >= 0:
        return _closest_axis(a0, a1, a2, u0, u1, u2, k)
    s0, s1, s2 = a0 * a0, a1 * a1, a2 * a2
    t = _start_3d(a0, a1, a2, u0, u1, u2)
    t = _newton_3d(s0, s1, s2, s0 * u0 * u0, s1 * u1 * u1, s2 * u2 * u2, t)
    return s0 * u0 / (t + s0), s1 * u1 / (t + s1), s2 * u2 / (t + s2)


# ----------------------------------------------------------------------------------- wrapping plane
@intrinsic
def _stack_block(typingctx):
    """A pointer to ``_FAN - 2`` float64 on the calling function's stack (its own alloca, no heap)."""
    sig = types.CPointer(types.float64)()

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, context.get_value_type(types.float64), size=_FAN - 2)

    return sig, codegen


@numba.njit(cache=True, error_model="numpy")
def _fan_direction(a0, a1, a2, r0, r1, r2, d0, d1, d2, T, GT0, GT1, GT2, want_grad):
    """Unit sum of the unit vectors from the 298 chord points ``r + k/300 d`` to their closest points.

    The reference's operations per sample, in loops over the samples that the compiler turns into SIMD
    code: set-up, the 298 Newton iterations in lockstep (a stopped sample is re-evaluated at the same
    ``t`` and stays stopped, so each gets exactly the reference's iterates), the unit vectors, then
    their sum in the reference's order. Samples with a coordinate within 2e-13 of zero (OpenSim's 2-D
    reduction) are marked with ``t = nan`` and redone one by one; so are samples whose inside test
    ``sum((u/a)^2) < 1`` is too close to call with reciprocals. ``T`` (``_FAN - 2``, the caller's stack
    block) receives each sample's final Newton ``t`` (nan for those redone); with ``want_grad``,
    ``GT0..2`` receive ``dt/du`` carried through the same iterates (forward mode, as
    :func:`_newton_3d_steps`), for the gradient's ``_fan_vjp``. Returns the unit sum
    and the length of the sum.
    """
    n = _FAN - 2
    s0, s1, s2 = a0 * a0, a1 * a1, a2 * a2
    i0, i1, i2 = 1.0 / a0, 1.0 / a1, 1.0 / a2
    amax = max(a0, a1, a2)
    U0 = numba.carray(_stack_block(), n)
    U1 = numba.carray(_stack_block(), n)
    U2 = numba.carray(_stack_block(), n)
    W0 = numba.carray(_stack_block(), n)
    W1 = numba.carray(_stack_block(), n)
    W2 = numba.carray(_stack_block(), n)
    G = numba.carray(_stack_block(), n)  # 1: the sample's iteration goes on
    odd = 0
    for j in range(n):
        tt = _FAN_T[j]
        u0 = r0 + tt * d0
        u1 = r1 + tt * d1
        u2 = r2 + tt * d2
        U0[j], U1[j], U2[j] = u0, u1, u2
        W0[j], W1[j], W2[j] = s0 * u0 * u0, s1 * u1 * u1, s2 * u2 * u2
        q0, q1, q2 = u0 * i0, u1 * i1, u2 * i2
        qq = _dot(q0, q1, q2, q0, q1, q2)
        special = (abs(u0) <= _ROUNDOFF) | (abs(u1) <= _ROUNDOFF) | (abs(u2) <= _ROUNDOFF)
        special |= abs(qq - 1.0) <= 1e-12
        T[j] = math.nan if special else (0.0 if qq < 1.0 else amax * _norm(u0, u1, u2))
        odd += special
        if want_grad:
            nu = _norm(u0, u1, u2)
            inside = qq < 1.0
            GT0[j] = 0.0 if inside else amax * u0 / nu
            GT1[j] = 0.0 if inside else amax * u1 / nu
            GT2[j] = 0.0 if inside else amax * u2 / nu
    lo, hi = 0, n  # samples outside [lo, hi) have stopped
    for _ in range(_NEWTON_STEPS - 1):  # 63 updates: t ends at the 64th iterate at most
        # views from lo (a loop index from 0 lets numba drop negative-index handling, so it vectorises)
        Tv, C0v, C1v, C2v, Gv = T[lo:hi], W0[lo:hi], W1[lo:hi], W2[lo:hi], G[lo:hi]
        if want_grad:  # the same step, with dt/du carried through it
            U0v, U1v, U2v = U0[lo:hi], U1[lo:hi], U2[lo:hi]
            H0v, H1v, H2v = GT0[lo:hi], GT1[lo:hi], GT2[lo:hi]
            for j in range(hi - lo):
                t, c0, c1, c2 = Tv[j], C0v[j], C1v[j], C2v[j]
                f, fp, P, Q, R, PQ, QR, PR, PQR = _f3(t, s0, s1, s2, c0, c1, c2)
                step = f / fp
                go = (abs(f) >= _NEWTON_TOL) & (abs(step) < math.inf)
                h0, h1, h2 = _tangent_3d(f, fp, P, Q, R, PQ, QR, PR, PQR, c0, c1, c2, 2.0 * s0 * U0v[j],
                                         2.0 * s1 * U1v[j], 2.0 * s2 * U2v[j], H0v[j], H1v[j], H2v[j])
                if go:
                    H0v[j], H1v[j], H2v[j] = h0, h1, h2
                Tv[j] = t - step if go else t
                Gv[j] = 1.0 if go else 0.0
        else:
            for j in range(hi - lo):
                t, c0, c1, c2 = Tv[j], C0v[j], C1v[j], C2v[j]
                f, fp, _P, _Q, _R, _PQ, _QR, _PR, _PQR = _f3(t, s0, s1, s2, c0, c1, c2)
                step = f / fp
                go = (abs(f) >= _NEWTON_TOL) & (abs(step) < math.inf)  # the reference's rule; nan stops
                Tv[j] = t - step if go else t
                Gv[j] = 1.0 if go else 0.0
        while lo < hi and G[lo] == 0.0:
            lo += 1
        while hi > lo and G[hi - 1] == 0.0:
            hi -= 1
        if lo == hi:
            break
    for j in range(n):
        t, u0, u1, u2 = T[j], U0[j], U1[j], U2[j]
        e0 = s0 * u0 / (t + s0) - u0
        e1 = s1 * u1 / (t + s1) - u1
        e2 = s2 * u2 / (t + s2) - u2
        nrm = _norm(e0, e1, e2)
        ok = nrm > 0.0
        W0[j] = e0 / nrm if ok else 0.0
        W1[j] = e1 / nrm if ok else 0.0
        W2[j] = e2 / nrm if ok else 0.0
    if odd:
        for j in range(n):
            if math.isnan(T[j]):
                u0, u1, u2 = U0[j], U1[j], U2[j]
                x0, x1, x2 = _closest_3d(a0, a1, a2, u0, u1, u2)
                W0[j], W1[j], W2[j] = _unit(x0 - u0, x1 - u1, x2 - u2)
    v0 = v1 = v2 = 0.0
    for j in range(n):
        v0 += W0[j]
        v1 += W1[j]
        v2 += W2[j]
    g0, g1, g2 = _unit(v0, v1, v2)
    return g0, g1, g2, _norm(v0, v1, v2)


@numba.njit(cache=True, error_model="numpy")
def _axial(a0, a1, a2, R10, R11, R12, d0, d1, d2, D0, D1, D2):
    """The axial ("Frans") point of the hybrid rule and its fan weight inputs.

    The chord ``R1 + tb d`` crosses the central plane normal to the axis ``best`` most parallel to ``D``;
    ``F`` is OpenSim's 2-D closest point there. ``mub`` is ``|D_best| / |D|``, faded towards
    :data:`_MU_MIN` when the crossing is near a chord end (``fade < 1``; ``faded`` says whether it was).
    """
    w0, w1, w2 = _unit(D0, D1, D2)
    w0, w1, w2 = abs(w0), abs(w1), abs(w2)
    best, mub = 0, w0
    if w1 > mub:
        best, mub = 1, w1
    if w2 > mub:
        best, mub = 2, w2
    if best == 0:
        tb = -R10 / d0
    elif best == 1:
        tb = -R11 / d1
    else:
        tb = -R12 / d2
    f0, f1, f2 = _closest_axis(a0, a1, a2, R10 + tb * d0, R11 + tb * d1, R12 + tb * d2, best)
    if tb < 0 or tb > 1:
        fade = 0.0
    elif tb < _SV_BLEND:
        fade = tb / _SV_BLEND
    elif tb > 1 - _SV_BLEND:
        fade = (1 - tb) / _SV_BLEND
    else:
        fade = 1.0
    mub_raw = mub
    faded = mub > _MU_MIN and fade < 1.0
    if faded:
        mub = _MU_MIN + fade * (mub - _MU_MIN)
    return f0, f1, f2, tb, best, mub_raw, fade, faded, mub


@numba.njit(cache=True, error_model="numpy")
def _c1(method, a0, a1, a2, R10, R11, R12, R20, R21, R22, D0, D1, D2, T, GT0, GT1, GT2, want_grad):
    """Surface point ``c1`` fixing the plane (midpoint / hybrid) and the fan weight ``fw`` (-inf: no fan).

    ``T``, ``GT0..2``, ``want_grad``: passed to :func:`_fan_direction`. Also returns the intermediates the exact gradient
    (:mod:`shoulder_pin.kernels.wrap_ellipsoid_gradient`) needs: ``branch`` (0 midpoint, 1 axial point
    only, 2 fan point only, 3 blend of the two), the axial point ``F`` with its chord parameter ``tb``,
    axis ``best``, ``mub_raw``, ``fade``, ``faded``, ``mub``; the fan direction ``g`` and the length of
    the fan's unit-vector sum, the fan point ``H`` and the blend weight ``w`` (0 where unused).
    """
    d0, d1, d2 = R20 - R10, R21 - R11, R22 - R12
    m0, m1, m2 = R10 + 0.5 * d0, R11 + 0.5 * d1, R12 + 0.5 * d2
    z = 0.0
    if method == MIDPOINT:
        x0, x1, x2 = _closest_3d(a0, a1, a2, m0, m1, m2)
        return x0, x1, x2, -math.inf, 0, z, z, z, z, 0, z, z, False, z, z, z, z, z, z, z, z, z
    f0, f1, f2, tb, best, mub_raw, fade, faded, mub = _axial(a0, a1, a2, R10, R11, R12, d0, d1, d2, D0, D1, D2)
    if not mub < _MU_MAX:
        return f0, f1, f2, -math.inf, 1, f0, f1, f2, tb, best, mub_raw, fade, faded, mub, z, z, z, z, z, z, z, z
    g0, g1, g2, nv = _fan_direction(a0, a1, a2, R10, R11, R12, d0, d1, d2, T, GT0, GT1, GT2, want_grad)
    h0, h1, h2 = _closest_3d(a0, a1, a2, m0 + g0, m1 + g1, m2 + g2)
    if mub <= _MU_MIN:
        return (h0, h1, h2, 1.0, 2, f0, f1, f2, tb, best, mub_raw, fade, faded, mub, g0, g1, g2, nv,
                h0, h1, h2, z)
    w = (mub - _MU_MIN) / (_MU_MAX - _MU_MIN)
    w = min(max(w, 0.0), 1.0)
    x0, x1, x2 = _closest_3d(a0, a1, a2, w * f0 + (1 - w) * h0, w * f1 + (1 - w) * h1,
                             w * f2 + (1 - w) * h2)
    return x0, x1, x2, 1.0 - w, 3, f0, f1, f2, tb, best, mub_raw, fade, faded, mub, g0, g1, g2, nv, h0, h1, h2, w


# ---------------------------------------------------------------------------- plane section and path
@numba.njit(cache=True, error_model="numpy")
def _on(C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, th):
    """Point at angle ``th`` on the section ellipse."""
    ca = A * math.cos(th)
    sb = B * math.sin(th)
    return C0 + ca * E10 + sb * E20, C1 + ca * E11 + sb * E21, C2 + ca * E12 + sb * E22


@numba.njit(cache=True, error_model="numpy")
def _section(a0, a1, a2, n0, n1, n2, h):
    """Ellipse cut from the ellipsoid by the plane ``n . x = h`` (unit ``n``; the reference's ``_section``).

    Returns centre ``C``, minor/major radii ``A <= B`` and unit axes ``E1``, ``E2 = n x E1``.
    """
    an0, an1, an2 = abs(n0), abs(n1), abs(n2)
    j, amin = 0, an0
    if an1 < amin:
        j, amin = 1, an1
    if an2 < amin:
        j = 2
    nj = n0 if j == 0 else (n1 if j == 1 else n2)
    r0 = (1.0 if j == 0 else 0.0) - nj * n0
    r1 = (1.0 if j == 1 else 0.0) - nj * n1
    r2 = (1.0 if j == 2 else 0.0) - nj * n2
    u0, u1, u2 = _unit(r0, r1, r2)
    v0, v1, v2 = _cross(n0, n1, n2, u0, u1, u2)
    dv0, dv1, dv2 = 1.0 / (a0 * a0), 1.0 / (a1 * a1), 1.0 / (a2 * a2)
    x00, x01, x02 = h * n0, h * n1, h * n2
    m11 = _dot(u0 * dv0, u1 * dv1, u2 * dv2, u0, u1, u2)
    m12 = _dot(u0 * dv0, u1 * dv1, u2 * dv2, v0, v1, v2)
    m22 = _dot(v0 * dv0, v1 * dv1, v2 * dv2, v0, v1, v2)
    b1 = _dot(u0 * dv0, u1 * dv1, u2 * dv2, x00, x01, x02)
    b2 = _dot(v0 * dv0, v1 * dv1, v2 * dv2, x00, x01, x02)
    cc = _dot(x00 * dv0, x01 * dv1, x02 * dv2, x00, x01, x02)
    det = m11 * m22 - m12 * m12
    z1 = -(m22 * b1 - m12 * b2) / det
    z2 = -(m11 * b2 - m12 * b1) / det
    kk = max(1.0 - cc - (b1 * z1 + b2 * z2), 1e-300)
    half = 0.5 * (m11 + m22)
    rad = math.hypot(0.5 * (m11 - m22), m12)
    phi = 0.5 * math.atan2(2.0 * m12, m11 - m22)
    cp, sp = math.cos(phi), math.sin(phi)
    E10, E11, E12 = cp * u0 + sp * v0, cp * u1 + sp * v1, cp * u2 + sp * v2
    C0, C1, C2 = x00 + z1 * u0 + z2 * v0, x01 + z1 * u1 + z2 * v1, x02 + z1 * u2 + z2 * v2
    A = math.sqrt(kk / (half + rad))
    B = math.sqrt(kk / (half - rad))
    E20, E21, E22 = _cross(n0, n1, n2, E10, E11, E12)
    return C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22


# --------------------------------------------------------------------------------------- geodesic
@numba.njit(cache=True, error_model="numpy")
def _acc(x0, x1, x2, v0, v1, v2, dv0, dv1, dv2):
    """Geodesic acceleration ``-(v^T D v) / |D x|^2 D x`` (``D = diag(dv)``, the reference's ``acc``)."""
    g0, g1, g2 = x0 * dv0, x1 * dv1, x2 * dv2
    r = -(_dot(v0 * dv0, v1 * dv1, v2 * dv2, v0, v1, v2) / _dot(g0, g1, g2, g0, g1, g2))
    return r * g0, r * g1, r * g2


@numba.njit(cache=True, error_model="numpy")
def _shoot(X10, X11, X12, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, dv0, dv1, dv2, psi, ell):
    """RK4 (``_GEO_STEPS`` steps) of the geodesic from horizon angle ``psi`` along ``unit(x - X1)`` for
    length ``ell`` (the reference's ``_shoot``, same operations). Returns start ``x0``, end ``x``, end ``v``."""
    y0, y1, y2 = _on(C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, psi)
    x0, x1, x2 = y0, y1, y2
    v0, v1, v2 = _unit(x0 - X10, x1 - X11, x2 - X12)
    h = ell / _GEO_STEPS
    hh = 0.5 * h
    h6 = h / 6.0
    for _ in range(_GEO_STEPS):
        # k1x = v; k2x = v + h/2 k1v (also the velocity argument of k2v), and so on
        a0, a1, a2 = _acc(x0, x1, x2, v0, v1, v2, dv0, dv1, dv2)
        b0, b1, b2 = v0 + hh * a0, v1 + hh * a1, v2 + hh * a2
        c0, c1, c2 = _acc(x0 + hh * v0, x1 + hh * v1, x2 + hh * v2, b0, b1, b2, dv0, dv1, dv2)
        d0, d1, d2 = v0 + hh * c0, v1 + hh * c1, v2 + hh * c2
        e0, e1, e2 = _acc(x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, d0, d1, d2, dv0, dv1, dv2)
        f0, f1, f2 = v0 + h * e0, v1 + h * e1, v2 + h * e2
        g0, g1, g2 = _acc(x0 + h * d0, x1 + h * d1, x2 + h * d2, f0, f1, f2, dv0, dv1, dv2)
        x0 = x0 + h6 * (((v0 + 2 * b0) + 2 * d0) + f0)
        x1 = x1 + h6 * (((v1 + 2 * b1) + 2 * d1) + f1)
        x2 = x2 + h6 * (((v2 + 2 * b2) + 2 * d2) + f2)
        v0 = v0 + h6 * (((a0 + 2 * c0) + 2 * e0) + g0)
        v1 = v1 + h6 * (((a1 + 2 * c1) + 2 * e1) + g1)
        v2 = v2 + h6 * (((a2 + 2 * c2) + 2 * e2) + g2)
    return y0, y1, y2, x0, x1, x2, v0, v1, v2


@numba.njit(cache=True, error_model="numpy")
def _residual(sq0, sq1, sq2, X20, X21, X22, x0, x1, x2, v0, v1, v2):
    """The reference's ``_residual``: ``X2`` on the end's tangent plane, end velocity towards ``X2``
    (``sq = a^2``)."""
    g0, g1, g2 = x0 / sq0, x1 / sq1, x2 / sq2
    w0, w1, w2 = _unit(X20 - x0, X21 - x1, X22 - x2)
    k0, k1, k2 = _cross(v0, v1, v2, w0, w1, w2)
    u0, u1, u2 = _unit(g0, g1, g2)
    return _dot(X20, X21, X22, g0, g1, g2) - 1.0, _dot(k0, k1, k2, u0, u1, u2)


@numba.njit(cache=True, error_model="numpy")
def _geodesic(a0, a1, a2, X10, X11, X12, X20, X21, X22, t10, t11, t12, arc):
    """The reference's ``_geodesic`` (scaled coordinates): Newton shooting from the planar ``t1`` and
    ``arc``. Returns ``ok``, ``t1``, ``t2``, arc."""
    sq0, sq1, sq2 = a0 * a0, a1 * a1, a2 * a2
    dv0, dv1, dv2 = 1.0 / sq0, 1.0 / sq1, 1.0 / sq2
    g0, g1, g2 = X10 / sq0, X11 / sq1, X12 / sq2
    gn = _norm(g0, g1, g2)
    # the horizon of X1: the ellipse X1^T D x = 1
    C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22 = _section(a0, a1, a2, g0 / gn, g1 / gn, g2 / gn, 1.0 / gn)
    xi = _dot(t10 - C0, t11 - C1, t12 - C2, E10, E11, E12) / A
    eta = _dot(t10 - C0, t11 - C1, t12 - C2, E20, E21, E22) / B
    psi = math.atan2(eta, xi)
    ell = arc
    eps = _GEO_EPS
    ok = False
    for _ in range(_GEO_ITERS):
        r = _shoot(X10, X11, X12, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, dv0, dv1, dv2, psi, ell)
        F0, F1 = _residual(sq0, sq1, sq2, X20, X21, X22, r[3], r[4], r[5], r[6], r[7], r[8])
        ok = abs(F0) < _GEO_TOL and abs(F1) < _GEO_TOL  # max(|F|) < tol, NaN is not ok
        if ok:
            break
        r = _shoot(X10, X11, X12, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, dv0, dv1, dv2, psi + eps, ell)
        P0, P1 = _residual(sq0, sq1, sq2, X20, X21, X22, r[3], r[4], r[5], r[6], r[7], r[8])
        r = _shoot(X10, X11, X12, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, dv0, dv1, dv2, psi, ell + eps)
        L0, L1 = _residual(sq0, sq1, sq2, X20, X21, X22, r[3], r[4], r[5], r[6], r[7], r[8])
        J00, J01 = (P0 - F0) / eps, (L0 - F0) / eps
        J10, J11 = (P1 - F1) / eps, (L1 - F1) / eps
        det = J00 * J11 - J01 * J10
        if not abs(det) > 1e-300:
            det = 1e-300
        dpsi = -(J11 * F0 - J01 * F1) / det
        dell = -(-J10 * F0 + J00 * F1) / det
        m0, m1 = abs(dpsi), abs(dell)
        lim = (m0 if m0 >= m1 or math.isnan(m0) else m1) / _GEO_MAX_STEP  # np.maximum: NaN wins
        scale = 1.0 / lim if lim > 1.0 else 1.0
        psi, ell = psi + scale * dpsi, ell + scale * dell
    r = _shoot(X10, X11, X12, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, dv0, dv1, dv2, psi, ell)
    ok = ok and math.isfinite(r[3]) and math.isfinite(r[4]) and math.isfinite(r[5]) and ell >= 0.0
    return ok, r[0], r[1], r[2], r[3], r[4], r[5], ell


@numba.njit(cache=True, error_model="numpy")
def _prelude(p, s, radii):
    """Scaling, OpenSim's inside / no-wrap tests and the line-ellipsoid cut of ``p -> s``.

    Returns ``code`` (-1: the segment wraps, go on; else the final WrapAction), the scale ``fac``, the
    scaled radii ``a``, end points ``X1``, ``X2``, their on-surface flags, the cut points ``R1``, ``R2``
    (roots ``l1``, ``l2`` of ``X2 + l D``) and ``D = X1 - X2``; all scaled by ``fac``.
    """
    fac = 3.0 / ((radii[0] + radii[1]) + radii[2])
    a0, a1, a2 = radii[0] * fac, radii[1] * fac, radii[2] * fac
    X10, X11, X12 = p[0] * fac, p[1] * fac, p[2] * fac
    X20, X21, X22 = s[0] * fac, s[1] * fac, s[2] * fac
    D0, D1, D2 = X10 - X20, X11 - X21, X12 - X22
    code = -1
    l1 = l2 = 0.0
    y0, y1, y2 = X10 / a0, X11 / a1, X12 / a2
    q1 = _dot(y0, y1, y2, y0, y1, y2)
    y0, y1, y2 = X20 / a0, X21 / a1, X22 / a2
    q2 = _dot(y0, y1, y2, y0, y1, y2)
    e0, e1, e2 = _unit(X10, X11, X12)
    g0, g1, g2 = _unit(X20, X21, X22)
    if q1 - 1 < -_SURFACE or q2 - 1 < -_SURFACE:
        code = _INSIDE
    elif abs(_dot(e0, e1, e2, g0, g1, g2) - 1.0) < 1e-4:
        code = _NO_WRAP
    else:
        # line-ellipsoid cut: X2 + l D, both roots strictly inside (0, 1)
        f0, f1, f2 = D0 / a0, D1 / a1, D2 / a2
        qa = _dot(f0, f1, f2, f0, f1, f2)
        qb = 2.0 * _dot(f0, f1, f2, y0, y1, y2)
        qc = _dot(y0, y1, y2, y0, y1, y2) - 1.0
        disc = qb * qb - 4.0 * qa * qc
        if not disc >= 0:
            code = _NO_WRAP
        else:
            sq = math.sqrt(disc)
            l1 = (-qb + sq) / (2 * qa)
            l2 = (-qb - sq) / (2 * qa)
            if not (l1 > 0 and l1 < 1 and l2 > 0 and l2 < 1):
                code = _NO_WRAP
    R10, R11, R12 = X20 + l1 * D0, X21 + l1 * D1, X22 + l1 * D2
    R20, R21, R22 = X20 + l2 * D0, X21 + l2 * D1, X22 + l2 * D2
    on1 = abs(q1 - 1) < _SURFACE
    on2 = abs(q2 - 1) < _SURFACE
    return (code, fac, a0, a1, a2, X10, X11, X12, X20, X21, X22, on1, on2,
            R10, R11, R12, R20, R21, R22, l1, l2, D0, D1, D2)


@numba.njit(cache=True, error_model="numpy")
def _quadrant(a0, a1, a2, c0, c1, c2, fw, axis, sign):
    """OpenSim's quadrant rule on ``c1``: mirror it when on the wrong side; a fan's ``c1`` (weight
    ``w = min(fw, 1) > 0``) is also pulled towards the quadrant plane by ``1 - w`` and put back on the
    surface. Returns the new ``c1``, ``mirrored`` and ``w`` (``w > 0``: pulled)."""
    if sign == 0:
        return c0, c1, c2, False, 0.0
    ca = c0 if axis == 0 else (c1 if axis == 1 else c2)
    if (1 if ca >= 0 else -1) == sign:
        return c0, c1, c2, False, 0.0
    w = min(fw, 1.0)
    if axis == 0:
        c0 = -c0
    elif axis == 1:
        c1 = -c1
    else:
        c2 = -c2
    if w > 0:
        if axis == 0:
            c0 *= 1.0 - w
        elif axis == 1:
            c1 *= 1.0 - w
        else:
            c2 *= 1.0 - w
        c0, c1, c2 = _closest_3d(a0, a1, a2, c0, c1, c2)
    return c0, c1, c2, True, w


@numba.njit(cache=True, error_model="numpy")
def _planar(a0, a1, a2, X10, X11, X12, X20, X21, X22, c0, c1, c2, on1, on2):
    """The planar path in the plane through ``X1``, ``X2`` and ``c1`` (scaled frame).

    Returns ``ok`` (False: degenerate plane, the reference's NO_WRAP), the plane's unit normal ``n``, the
    section ellipse (centre ``C``, radii ``A <= B``, axes ``E1``, ``E2``), the arc's start angle and
    span (increasing section angle), the tangent points ``T`` (after X1) and ``V`` (before X2), the arc
    length, the tangent points' section angles ``th1``, ``th2`` and ``from_t1`` (the arc starts at ``T``).
    """
    n0, n1, n2 = _cross(X10 - X20, X11 - X21, X12 - X22, X10 - c0, X11 - c1, X12 - c2)
    good = _norm(n0, n1, n2) > 1e-12
    if not good:
        z = 0.0
        return good, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, good
    n0, n1, n2 = _unit(n0, n1, n2)
    h = _dot(n0, n1, n2, c0, c1, c2)
    # section ellipse of the plane n . x = h: centre C, radii A <= B, axes E1, E2 = n x E1
    C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22 = _section(a0, a1, a2, n0, n1, n2, h)
    # side of line X1 X2 (in the plane) that holds c1; tangent angles theta = alpha +- acos(1/rho)
    w0, w1, w2 = X20 - X10, X21 - X11, X22 - X12
    k0, k1, k2 = _cross(w0, w1, w2, c0 - X10, c1 - X11, c2 - X12)
    sc = _sign(_dot(k0, k1, k2, n0, n1, n2))
    th1 = 0.0
    th2 = 0.0
    for i in range(2):
        if i == 0:
            Y0, Y1, Y2, on = X10, X11, X12, on1
        else:
            Y0, Y1, Y2, on = X20, X21, X22, on2
        xi = _dot(Y0 - C0, Y1 - C1, Y2 - C2, E10, E11, E12) / A
        eta = _dot(Y0 - C0, Y1 - C1, Y2 - C2, E20, E21, E22) / B
        alpha = math.atan2(eta, xi)
        if on:
            th = alpha
        else:
            rho = math.hypot(xi, eta)
            rr = rho if rho >= 1.0 or math.isnan(rho) else 1.0
            ratio = min(max(1.0 / rr, -1.0), 1.0)
            delta = math.acos(ratio)
            T0, T1, T2 = _on(C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, alpha + delta)
            k0, k1, k2 = _cross(w0, w1, w2, T0 - X10, T1 - X11, T2 - X12)
            th = alpha + delta if _sign(_dot(k0, k1, k2, n0, n1, n2)) == sc else alpha - delta
        if i == 0:
            th1 = th
        else:
            th2 = th
    ccw = _mod_2pi(th2 - th1)
    T0, T1, T2 = _on(C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, th1 + 0.5 * ccw)
    k0, k1, k2 = _cross(w0, w1, w2, T0 - X10, T1 - X11, T2 - X12)
    from_t1 = _sign(_dot(k0, k1, k2, n0, n1, n2)) == sc
    if from_t1:
        start, span = th1, ccw
    else:
        start, span = th2, _TWO_PI - ccw
    if on1:
        T0, T1, T2 = X10, X11, X12
    else:
        T0, T1, T2 = _on(C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, th1)
    if on2:
        V0, V1, V2 = X20, X21, X22
    else:
        V0, V1, V2 = _on(C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, th2)
    ab = A / B
    arc = _arc(B, 1.0 - ab * ab, start, span)
    return (good, n0, n1, n2, C0, C1, C2, A, B, E10, E11, E12, E20, E21, E22, start, span,
            T0, T1, T2, V0, V1, V2, arc, th1, th2, from_t1)


@numba.njit(cache=True, error_model="numpy")
def _unwrapped(p, s, out):
    """``out`` of a segment that does not wrap: ``t1 = p``, ``t2 = s``, arc 0."""
    out[0], out[1], out[2] = p[0], p[1], p[2]
    out[3], out[4], out[5] = s[0], s[1], s[2]
    out[6] = 0.0


@numba.njit(cache=True, error_model="numpy")
def _wrap_plane(pre, axis, sign, method, T, GT0, GT1, GT2, want_grad):
    """From the :func:`_prelude` ``pre`` of a segment that cuts the ellipsoid: its ``c1`` (:func:`_c1`,
    the fan's scratch ``T`` and tangents ``GT0..2``), the quadrant rule (:func:`_quadrant`) and the planar
    path (:func:`_planar`); the three results as they are."""
    (_code, _fac, a0, a1, a2, X10, X11, X12, X20, X21, X22, on1, on2,
     R10, R11, R12, R20, R21, R22, _l1, _l2, D0, D1, D2) = pre
    c1r = _c1(MIDPOINT if method == MIDPOINT else HYBRID, a0, a1, a2, R10, R11, R12, R20, R21, R22, D0, D1, D2,
              T, GT0, GT1, GT2, want_grad)
    quad = _quadrant(a0, a1, a2, c1r[0], c1r[1], c1r[2], c1r[3], axis, sign)
    plan = _planar(a0, a1, a2, X10, X11, X12, X20, X21, X22, quad[0], quad[1], quad[2], on1, on2)
    return c1r, quad, plan


@numba.njit(cache=True, error_model="numpy")
def ellipsoid_wrap(p, s, radii, axis, sign, method, out):
    """Wrap the segment ``p -> s`` over the ellipsoid ``radii`` (its frame, metres); see the module doc.

    Args:
        p, s: ``(3,)`` float64 end points of the segment [m].
        radii: ``(3,)`` float64 semi-axes along local x, y, z [m].
        axis, sign: int quadrant as returned by ``shoulder_pin.paths.reference.wrapping._parse_quadrant`` (sign 0 = all).
        method: :data:`HYBRID`, :data:`MIDPOINT` or :data:`GEODESIC` (the hybrid path refined to a
            geodesic by Newton shooting; the hybrid result where that fails or is longer).
        out: ``(7,)`` float64, written: ``t1`` (0:3), ``t2`` (3:6), arc length [m] (6); ``p``, ``s``,
            0 when the segment does not wrap.

    Returns:
        OpenSim's code: 0 (``NO_WRAP``; also for a degenerate wrapping plane, as the reference),
        1 (``INSIDE``: an end point inside) or 3 (``MANDATORY``: wrapped).
    """
    _unwrapped(p, s, out)
    pre = _prelude(p, s, radii)
    if pre[0] >= 0:
        return pre[0]
    fac, a0, a1, a2, X10, X11, X12, X20, X21, X22 = pre[1:11]
    # the geodesic starts from the hybrid solution (as the reference's)
    T = numba.carray(_stack_block(), _FAN - 2)
    plan = _wrap_plane(pre, axis, sign, method, T, T, T, T, False)[2]
    if not plan[0]:
        return _NO_WRAP  # the reference's `good == False`: not wrapped, code left at NO_WRAP
    T0, T1, T2, V0, V1, V2, arc = plan[17:24]
    if method == GEODESIC:
        ok, G0, G1, G2, H0, H1, H2, garc = _geodesic(a0, a1, a2, X10, X11, X12, X20, X21, X22, T0, T1, T2, arc)
        # keep only a geodesic no longer than the planar path (Newton can land on a saddle)
        if ok:
            span_g = (_norm(X10 - G0, X11 - G1, X12 - G2) + garc) + _norm(H0 - X20, H1 - X21, H2 - X22)
            span_p = (_norm(X10 - T0, X11 - T1, X12 - T2) + arc) + _norm(V0 - X20, V1 - X21, V2 - X22)
            if span_g <= span_p + 1e-12:
                T0, T1, T2, V0, V1, V2, arc = G0, G1, G2, H0, H1, H2, garc
    out[0], out[1], out[2] = T0 / fac, T1 / fac, T2 / fac
    out[3], out[4], out[5] = V0 / fac, V1 / fac, V2 / fac
    out[6] = arc / fac
    return _MANDATORY

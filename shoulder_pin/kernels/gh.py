"""Compiled source GH coordinates: :func:`shoulder_pin.posture.pose.opensim_gh_coordinates` without numpy temporaries.

The source's joint is ``R_gh = Rot(Y, q1) Rot(−X, q2) Rot(a3, q3)`` (body-fixed; a3 nearly Y). Of the
two solutions for shoulder_elv ``q2 = φ ± acos(v_y / ρ)`` (``v = R a3``, ``φ``, ``ρ`` from a3) the one
inside the coordinate's range with the smaller ``|q3|`` is taken. Rates: ``∂q/∂ω`` (ω the humerus
angular velocity relative to the scapula, humerus frame) is the inverse of ``G = [R3ᵀR2ᵀa1, R3ᵀa2, a3]``;
the shoulder_elv row uses the numpy reference's closed form (it grows as 1/δ at a distance δ from the
coordinate's own singularity, where the kernel reports G singular and the caller takes the reference
whole). Angles in radians.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["gh_coordinates"]


@njit(cache=True)
def _rot(axis, angle, out):
    """Rodrigues rotation matrix of a unit ``axis`` (3,) by ``angle`` [rad] into ``out`` (3, 3)."""
    x, y, z = axis[0], axis[1], axis[2]
    s, c = math.sin(angle), math.cos(angle)
    v = 1.0 - c
    out[0, 0], out[0, 1], out[0, 2] = 1.0 + v * (-(y * y) - z * z), -s * z + v * x * y, s * y + v * x * z
    out[1, 0], out[1, 1], out[1, 2] = s * z + v * x * y, 1.0 + v * (-(x * x) - z * z), -s * x + v * y * z
    out[2, 0], out[2, 1], out[2, 2] = -s * y + v * x * z, s * x + v * y * z, 1.0 + v * (-(x * x) - y * y)


@njit(cache=True)
def _wrap(a):
    return -((-a + math.pi) % (2.0 * math.pi) - math.pi)


@njit(cache=True)
def _mul(A, B, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True)
def _mul_tn(A, B, out):
    """``out = Aᵀ B``."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]


@njit(cache=True)
def gh_coordinates(R, a1, a2, a3, lo, hi, q, rates, work):
    """Fill ``q`` (3,) [rad] and ``rates`` (3, 3) for the GH rotation ``R`` (3, 3); returns False where
    ``G`` is singular (then ``rates`` rows 0 and 2 are not set: use the numpy reference's pseudo-inverse).

    ``a1``, ``a2``, ``a3``: the joint's axes (3,); ``lo``, ``hi``: shoulder_elv's range [rad];
    ``work``: scratch (5, 3, 3).
    """
    v0 = R[0, 0] * a3[0] + R[0, 1] * a3[1] + R[0, 2] * a3[2]
    v1 = R[1, 0] * a3[0] + R[1, 1] * a3[1] + R[1, 2] * a3[2]
    v2 = R[2, 0] * a3[0] + R[2, 1] * a3[1] + R[2, 2] * a3[2]
    rho = math.hypot(a3[1], a3[2])
    phi = math.atan2(a3[2], a3[1])
    delta = math.acos(min(max(v1 / rho, -1.0), 1.0))
    # u = unit(a3 × x̂)
    u0, u1, u2 = 0.0, a3[2], -a3[1]
    un = math.sqrt(u1 * u1 + u2 * u2)
    u1, u2 = u1 / un, u2 / un
    R1, R2, M = work[0], work[1], work[2]
    best = math.inf
    for k in range(2):
        q2 = _wrap(phi + delta if k == 0 else phi - delta)
        c2, s2 = math.cos(q2), math.sin(q2)
        w0, w1, w2 = a3[0], a3[1] * c2 + a3[2] * s2, -a3[1] * s2 + a3[2] * c2
        q1 = math.atan2(w2 * v0 - w0 * v2, w0 * v0 + w2 * v2)
        _rot(a1, q1, R1)
        _rot(a2, q2, R2)
        _mul(R1, R2, work[3])
        _mul_tn(work[3], R, M)  # R3 = (R1 R2)ᵀ R
        mu0 = M[0, 0] * u0 + M[0, 1] * u1 + M[0, 2] * u2
        mu1 = M[1, 0] * u0 + M[1, 1] * u1 + M[1, 2] * u2
        mu2 = M[2, 0] * u0 + M[2, 1] * u1 + M[2, 2] * u2
        c0, c1, cz = u1 * mu2 - u2 * mu1, u2 * mu0 - u0 * mu2, u0 * mu1 - u1 * mu0
        q3 = math.atan2(a3[0] * c0 + a3[1] * c1 + a3[2] * cz, u0 * mu0 + u1 * mu1 + u2 * mu2)
        score = abs(q3) + (0.0 if lo - 1e-9 <= q2 <= hi + 1e-9 else 10.0)
        if score < best:
            best = score
            q[0], q[1], q[2] = q1, q2, q3
    # G = [R3ᵀ R2ᵀ a1, R3ᵀ a2, a3]
    R2, R3, G = work[0], work[1], work[4]
    _rot(a2, q[1], R2)
    _rot(a3, q[2], R3)
    for i in range(3):
        t = R2[0, i] * a1[0] + R2[1, i] * a1[1] + R2[2, i] * a1[2]  # (R2ᵀ a1)_i
        work[2, 0, i] = t
    for i in range(3):
        G[i, 0] = R3[0, i] * work[2, 0, 0] + R3[1, i] * work[2, 0, 1] + R3[2, i] * work[2, 0, 2]
        G[i, 1] = R3[0, i] * a2[0] + R3[1, i] * a2[1] + R3[2, i] * a2[2]
        G[i, 2] = a3[i]
    det = (G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1]) - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
           + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]))
    regular = abs(det) > 1e-7
    if regular:
        for i in range(3):
            i1, i2 = (i + 1) % 3, (i + 2) % 3
            for j in range(3):
                j1, j2 = (j + 1) % 3, (j + 2) % 3
                rates[i, j] = (G[j1, i1] * G[j2, i2] - G[j1, i2] * G[j2, i1]) / det
    # shoulder_elv row: w = a3 × (Rᵀ ŷ), rate = −w / (ρ sin(q2 − φ))
    y0, y1, y2 = R[1, 0], R[1, 1], R[1, 2]
    denom = rho * math.sin(q[1] - phi)
    w0, w1, w2 = a3[1] * y2 - a3[2] * y1, a3[2] * y0 - a3[0] * y2, a3[0] * y1 - a3[1] * y0
    if abs(denom) > 1e-9:
        rates[1, 0], rates[1, 1], rates[1, 2] = -w0 / denom, -w1 / denom, -w2 / denom
    else:
        rates[1, 0] = rates[1, 1] = rates[1, 2] = 0.0
    return regular

"""Ellipsoid wrapping: OpenSim 4.6's planar algorithm and a true geodesic (obstacle frame, metres).

What OpenSim computes (``OpenSim/Simulation/Wrap/WrapEllipsoid.cpp``, ``WrapEllipsoid::wrapLine``),
as re-derived here; the code below is an independent vectorised implementation:

1. All coordinates are scaled by ``f = 3 / sum(radii)``. An end point with
   ``sum((x/a)^2) - 1 < -1e-4`` is inside (no wrap); one within ``1e-4`` of the surface is its own
   tangent point. Points whose directions from the centre nearly coincide
   (``u_p . u_s - 1 > -1e-4``) do not wrap.
2. The segment wraps only if the line cuts the ellipsoid with both roots strictly inside ``(0, 1)``
   -- also with a quadrant (unlike the sphere and cylinder rules). ``r1``, ``r2`` are the cut points.
3. A surface point ``c1`` fixes the wrapping PLANE through ``p``, ``s`` and ``c1``:

   * ``midpoint``: closest surface point to the middle of ``r1 r2``.
   * "axial" ("Frans", a part of hybrid): take the axis most parallel to the segment, the point
     ``sv`` where ``r1 r2`` crosses the central plane normal to that axis, and the closest point to
     ``sv`` on that central ellipse (a 2-D problem). (OpenSim's stand-alone ``axial`` method is not
     offered: when ``sv`` is off the chord OpenSim starts its tangent search elsewhere.)
   * ``hybrid`` (default): with ``mu`` the largest direction cosine of the segment, the axial point
     when ``mu >= 0.9``; the "fan" when ``mu <= 0.7073``; a blend in between. The fan sums the unit
     vectors from 298 points ``r1 + k/300 (r2 - r1)`` to their closest surface points, adds that unit
     direction (one unit in scaled coordinates) to the chord's midpoint and takes the closest
     surface point. The axial result is faded out when ``sv`` is within 30 % of the chord's ends.
   * Closest points use Eberly's Newton iteration on the sextic (start 0 inside, ``max(a)|u|``
     outside, stop at ``|f| < 1e-9``, 64 steps), and OpenSim's 2-D reduction when a coordinate is
     within 2e-13 of zero; both are reproduced.
4. Quadrant: when ``c1`` is on the wrong side its coordinate is mirrored; if a fan was used it is
   pulled by the fan weight towards the quadrant plane and re-projected. (OpenSim's test for an
   unset fan weight compares ``-inf`` with ``-inf`` through ``fabs(a-b)``, which is NaN, so a pure
   axial or midpoint ``c1`` is only mirrored.)
5. Tangent points: OpenSim solves ``r`` on the ellipsoid, in the plane, tangent plane through ``p``
   by a Levenberg-Marquardt loop started at ``c1`` (stop at squared residual 1e-8). We solve the
   same conditions in closed form: the plane cuts the ellipsoid in an ellipse, and the tangent from
   ``p`` to it on the side of line ``p s`` that holds ``c1`` is ``theta = alpha +- acos(1/rho)``.
6. Arc: OpenSim sums chords of about 1 mm (rays from a point on an axis, at most 499 chords; the
   chord ``|r1 r2|`` below 1 mm) along the plane's ellipse. We integrate that ellipse's arc exactly
   (incomplete elliptic integral of the second kind) along the side that holds ``c1``; the chord sum
   is shorter by about ``kappa^2 h^2 L / 24`` (< 1e-5 m here) and jumps by ~1e-7 m whenever its
   chord count changes, which would spoil derivatives.

This planar path is not a geodesic: the plane is chosen by the heuristic above, not by minimising
length, so the envelope property ``dL/dp = unit(p - t1)`` fails at first order for it. (OpenSim's
own ``GeometryPath::computeMomentArm`` uses the path's force directions, i.e. exactly that envelope
formula with these tangent points, so it differs from ``-dL/dq`` of OpenSim's length; checked
numerically with a pin joint.)

Quadrants: when ``c1`` has to be mirrored, OpenSim's tangent search often converges to the tangent
on the far side of line ``p s`` (a self-crossing path) or its arc sampling returns NaN; we keep the
consistent path on ``c1``'s side, so such segments differ from OpenSim. Unmirrored segments match.
``method="geodesic"`` starts from the hybrid solution and shoots the geodesic ODE
``x'' = -(x'^T D x') / |D x|^2 D x`` (``D = diag(1/a^2)``; RK4 with 32 steps, lengths within 1e-7 m
of 128 steps) from a point on the horizon of ``p`` (the ellipse ``p^T D x = 1``) along
``unit(x - p)``, and solves by Newton for the horizon position and arc length that make the end
tangent pass through ``s``. Segments where Newton fails or lands on a geodesic longer than the
planar path (about 1 % of shoulder-like segments on the Thorax ellipsoid) keep the hybrid result.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ellipeinc

from shoulder_pin.errors import WrappingError

_ROUNDOFF = 2e-13
_MU_MIN, _MU_MAX, _FAN, _SV_BLEND = 0.7073, 0.9, 300, 0.3
_METHODS = ("hybrid", "midpoint", "geodesic")
_NEXT = np.array([1, 2, 0]), np.array([2, 0, 1])  # OpenSim's 2-D argument order per dropped axis


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0.0)


def _cross(a, b):
    """Row-wise cross product of ``(n, 3)`` arrays (the same arithmetic as ``np.cross``, less overhead)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


# --------------------------------------------------------------------------- closest points (Eberly)
# Eberly's Newton iteration on t (the closest point is a^2 u / (t + a^2) per axis), as OpenSim runs
# it: at most 64 steps, stop when |f(t)| < 1e-9 or the step is not finite. Only rows still iterating
# are computed (compacted arrays). The one-point-at-a-time form is the compiled kernel's
# (shoulder_pin.kernels.wrap_ellipsoid), tested against this.
_NEWTON_STEPS = 64


def _newton_2d(a2, b2, a2u2, b2v2, t):
    """Eberly's 2-D iteration; returns the ``t`` at which the last accepted ``f`` was evaluated."""
    t = np.array(t, dtype=float)
    used = t.copy()
    idx = np.arange(len(t))
    A2, B2, AU, BV, tt = a2, b2, a2u2, b2v2, t
    for _ in range(_NEWTON_STEPS):
        if not len(idx):
            break
        used[idx] = tt
        P, Q = tt + A2, tt + B2
        f = P * P * Q * Q - AU * Q * Q - BV * P * P
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            step = f / (2.0 * (P * Q * (P + Q) - AU * Q - BV * P))
        ok = (np.abs(f) >= 1e-9) & np.isfinite(step)
        tt = tt - step
        if not ok.all():
            idx, A2, B2, AU, BV, tt = idx[ok], A2[ok], B2[ok], AU[ok], BV[ok], tt[ok]
    return used


def _newton_3d(a2, c, t):
    """Eberly's 3-D iteration (``(m, 3)`` ``a^2`` and ``a^2 u^2``); returns the ``t`` of the last ``f``."""
    t = np.array(t, dtype=float)
    used = t.copy()
    idx = np.arange(len(t))
    A0, A1, A2 = (np.ascontiguousarray(x) for x in a2.T)
    C0, C1, C2 = (np.ascontiguousarray(x) for x in c.T)
    tt = t
    for _ in range(_NEWTON_STEPS):
        if not len(idx):
            break
        used[idx] = tt
        P, Q, R = tt + A0, tt + A1, tt + A2
        PQ, QR, PR = P * Q, Q * R, P * R
        PQR = PQ * R
        f = PQR * PQR - C0 * (QR * QR) - C1 * (PR * PR) - C2 * (PQ * PQ)
        fp = 2.0 * (PQR * (QR + PR + PQ) - C0 * Q * R * (Q + R) - C1 * P * R * (P + R) - C2 * P * Q * (P + Q))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            step = f / fp
        ok = (np.abs(f) >= 1e-9) & np.isfinite(step)
        tt = tt - step
        if not ok.all():
            idx, A0, A1, A2, C0, C1, C2, tt = idx[ok], A0[ok], A1[ok], A2[ok], C0[ok], C1[ok], C2[ok], tt[ok]
    return used


def _closest_2d(A, B, U, V):
    """``WrapEllipsoid::closestPointToEllipse``: closest point on (x/A)^2+(y/B)^2=1 to (U, V)."""
    A, B, U, V = np.broadcast_arrays(*(np.asarray(z, float) for z in (A, B, U, V)))
    x, y = np.array(U, copy=True), np.array(V, copy=True)
    nx, ny = np.abs(U) <= _ROUNDOFF, np.abs(V) <= _ROUNDOFF
    both = nx & ny
    x = np.where(both & (A < B), np.where(U < 0, -A, A), x)
    y = np.where(both & ~(A < B), np.where(V < 0, -B, B), y)
    with np.errstate(divide="ignore", invalid="ignore"):
        ox = nx & ~ny
        on_b = A >= B
        on_b |= np.abs(V) >= B - A * A / B
        yx = B * B * V / (B * B - A * A)
        x = np.where(ox, np.where(on_b, U, A * np.sqrt(np.abs(1 - (yx / B) ** 2))), x)
        y = np.where(ox, np.where(on_b, np.where(V >= 0, B, -B), yx), y)
        oy = ny & ~nx
        on_a = (B >= A) | (np.abs(U) >= A - B * B / A)
        xy = A * A * U / (A * A - B * B)
        x = np.where(oy, np.where(on_a, np.where(U >= 0, A, -A), xy), x)
        y = np.where(oy, np.where(on_a, V, B * np.sqrt(np.abs(1 - (xy / A) ** 2))), y)
    gen = ~nx & ~ny
    if gen.any():
        a2, b2 = A[gen] ** 2, B[gen] ** 2
        u, v = U[gen], V[gen]
        a2u2, b2v2 = a2 * u * u, b2 * v * v
        t = np.where((u / A[gen]) ** 2 + (v / B[gen]) ** 2 < 1.0, 0.0,
                     np.maximum(A[gen], B[gen]) * np.hypot(u, v))
        t = _newton_2d(a2, b2, a2u2, b2v2, t)
        x[gen], y[gen] = a2 * u / (t + a2), b2 * v / (t + b2)
    return x, y


def _closest_axis(a, U, k):
    """OpenSim's 2-D reduction: keep coordinate ``k`` (per row) and solve in the other two.

    ``a``: radii, ``(3,)`` or one row per point ``(m, 3)``.
    """
    i1, i2 = _NEXT[0][k], _NEXT[1][k]
    rows = np.arange(len(U))
    a = np.broadcast_to(a, U.shape)
    x, y = _closest_2d(a[rows, i1], a[rows, i2], U[rows, i1], U[rows, i2])
    out = U.copy()
    out[rows, i1], out[rows, i2] = x, y
    return out


def _closest_3d(a, U):
    """``WrapEllipsoid::findClosestPoint`` (no forced axis): closest surface point to rows of ``U``.

    ``a``: radii, ``(3,)`` or one row per point ``(m, 3)``.
    """
    U = np.asarray(U, float)
    a = np.broadcast_to(a, U.shape)
    out = U.copy()
    near = np.abs(U) <= _ROUNDOFF
    gen = np.ones(len(U), bool)
    if near.any():
        sums = np.stack([a[:, 1] + a[:, 2], a[:, 0] + a[:, 2], a[:, 0] + a[:, 1]], axis=1)
        special, best = np.full(len(U), -1), np.full(len(U), np.inf)
        for i in range(3):
            take = near[:, i] & (sums[:, i] < best)
            special[take], best[take] = i, sums[take, i]
        sp = special >= 0
        if sp.any():
            out[sp] = _closest_axis(a[sp], U[sp], special[sp])
        gen = ~sp
    if gen.all():
        u = U
        a2 = a * a
        c = a2 * u * u
        t = np.where(_dot(u / a, u / a) < 1.0, 0.0, a.max(axis=1) * np.linalg.norm(u, axis=1))
        t = _newton_3d(a2, c, t)
        return a2 * u / (t[:, None] + a2)
    if gen.any():
        u = U[gen]
        a = a[gen]
        a2 = a * a
        c = a2 * u * u
        t = np.where(_dot(u / a, u / a) < 1.0, 0.0, a.max(axis=1) * np.linalg.norm(u, axis=1))
        t = _newton_3d(a2, c, t)
        out[gen] = a2 * u / (t[:, None] + a2)
    return out


# ----------------------------------------------------------------------------------- wrapping plane
def _c1(method, R1, R2, D, a):
    """Surface point ``c1`` fixing the plane (OpenSim's midpoint / axial / hybrid), and fan weight."""
    m = len(R1)
    rows = np.arange(m)
    r12 = R2 - R1
    mid = R1 + 0.5 * r12
    fw = np.full(m, -np.inf)
    a = np.broadcast_to(a, R1.shape)
    if method == "midpoint":
        return _closest_3d(a, mid), fw
    mu = np.abs(_unit(D))
    best = np.argmax(mu, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tb = -R1[rows, best] / r12[rows, best]
    cF = _closest_axis(a, R1 + tb[:, None] * r12, best)
    if method == "axial":
        return cF, fw
    mub = mu[rows, best]
    fade = np.where((tb < 0) | (tb > 1), 0.0, np.where(tb < _SV_BLEND, tb / _SV_BLEND,
                    np.where(tb > 1 - _SV_BLEND, (1 - tb) / _SV_BLEND, 1.0)))
    mub = np.where((mub > _MU_MIN) & (fade < 1.0), _MU_MIN + fade * (mub - _MU_MIN), mub)
    c1 = cF.copy()
    fan = mub < _MU_MAX
    if fan.any():
        tt = np.arange(1, _FAN - 1) / _FAN
        sv = R1[fan, None, :] + tt[None, :, None] * r12[fan, None, :]
        cs = _closest_3d(np.repeat(a[fan], _FAN - 2, axis=0), sv.reshape(-1, 3)).reshape(sv.shape)
        vsum = _unit(_unit(cs - sv).sum(axis=1))
        cfan = _closest_3d(a[fan], mid[fan] + vsum)
        w = np.clip((mub[fan] - _MU_MIN) / (_MU_MAX - _MU_MIN), 0.0, 1.0)
        pure = mub[fan] <= _MU_MIN
        blend = _closest_3d(a[fan], w[:, None] * cF[fan] + (1 - w)[:, None] * cfan)
        c1[fan] = np.where(pure[:, None], cfan, blend)
        fw[fan] = np.where(pure, 1.0, 1.0 - w)
    return c1, fw


def _section(a, n, h):
    """Ellipse cut from the ellipsoid by the plane ``n . x = h`` (unit ``n``).

    Returns centre ``C``, minor/major radii ``A <= B`` and unit axes ``E1``, ``E2 = n x E1``.
    """
    ref = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    e1 = _unit(ref - _dot(ref, n)[:, None] * n)
    e2 = _cross(n, e1)
    dv = 1.0 / (a * a)
    x0 = h[:, None] * n
    m11, m12, m22 = _dot(e1 * dv, e1), _dot(e1 * dv, e2), _dot(e2 * dv, e2)
    b1, b2, c0 = _dot(e1 * dv, x0), _dot(e2 * dv, x0), _dot(x0 * dv, x0)
    det = m11 * m22 - m12 * m12
    y1, y2 = -(m22 * b1 - m12 * b2) / det, -(m11 * b2 - m12 * b1) / det
    k = np.maximum(1.0 - c0 - (b1 * y1 + b2 * y2), 1e-300)
    half, rad = 0.5 * (m11 + m22), np.hypot(0.5 * (m11 - m22), m12)
    phi = 0.5 * np.arctan2(2.0 * m12, m11 - m22)  # direction of the largest eigenvalue
    E1 = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    C = x0 + y1[:, None] * e1 + y2[:, None] * e2
    return C, np.sqrt(k / (half + rad)), np.sqrt(k / (half - rad)), E1, _cross(n, E1)


def _on(sec, th):
    C, A, B, E1, E2 = sec
    return C + (A * np.cos(th))[:, None] * E1 + (B * np.sin(th))[:, None] * E2


def _angle_of(sec, X):
    C, A, B, E1, E2 = sec
    xi, eta = _dot(X - C, E1) / A, _dot(X - C, E2) / B
    return np.arctan2(eta, xi), np.hypot(xi, eta)


def _arc(sec, th0, dth):
    """Arc length of the section ellipse from angle ``th0`` over ``dth >= 0`` (counter-clockwise)."""
    _, A, B, _, _ = sec
    m = 1.0 - (A / B) ** 2
    return B * (ellipeinc(th0 + dth, m) - ellipeinc(th0, m))


def _plane_path(X1, X2, c1, a, on1, on2):
    """Tangent points and arc in the plane through ``X1``, ``X2``, ``c1`` (scaled coordinates)."""
    n = _cross(X1 - X2, X1 - c1)
    good = np.linalg.norm(n, axis=1) > 1e-12
    n = _unit(n)
    sec = _section(a, n, _dot(n, c1))
    side = lambda Y: np.sign(_dot(_cross(X2 - X1, Y - X1), n))  # noqa: E731
    sc = side(c1)
    ths = []
    for X, on in ((X1, on1), (X2, on2)):
        alpha, rho = _angle_of(sec, X)
        delta = np.arccos(np.clip(1.0 / np.maximum(rho, 1.0), -1.0, 1.0))
        plus = side(_on(sec, alpha + delta)) == sc
        ths.append(np.where(on, alpha, np.where(plus, alpha + delta, alpha - delta)))
    th1, th2 = ths
    ccw = np.mod(th2 - th1, 2.0 * np.pi)
    use_ccw = side(_on(sec, th1 + 0.5 * ccw)) == sc
    start = np.where(use_ccw, th1, th2)
    span = np.where(use_ccw, ccw, 2.0 * np.pi - ccw)
    t1 = np.where(on1[:, None], X1, _on(sec, th1))
    t2 = np.where(on2[:, None], X2, _on(sec, th2))
    return good, t1, t2, _arc(sec, start, span), (sec, start, span, use_ccw)


# --------------------------------------------------------------------------------------- geodesic
def _shoot(X1, sec, psi, ell, a, nsteps, record=False):
    """Integrate the geodesic from horizon angle ``psi`` along ``unit(x - X1)`` for length ``ell``."""
    dv = 1.0 / (a * a)
    x = _on(sec, psi)
    v = _unit(x - X1)
    h = (ell / nsteps)[:, None]

    def acc(x, v):
        g = x * dv
        return -(_dot(v * dv, v) / _dot(g, g))[:, None] * g

    x0, track = x, [x]
    for _ in range(nsteps):
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
        x = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if record:
            track.append(x)
    return x0, x, v, (np.stack(track, 1) if record else None)


def _residual(X2, xe, ve, a):
    g = xe / (a * a)
    w = _unit(X2 - xe)
    return np.stack([_dot(X2, g) - 1.0, _dot(_cross(ve, w), _unit(g))], axis=1)


def _geodesic(X1, X2, t1, arc, a, nsteps=32, iters=15, tol=1e-13):
    """Newton-shooting refinement of a wrap to the geodesic. Returns ok, t1, t2, arc (scaled)."""
    m = len(X1)
    g = X1 / (a * a)
    gn = np.linalg.norm(g, axis=1)
    sec = _section(a, g / gn[:, None], 1.0 / gn)
    psi, _ = _angle_of(sec, t1)
    ell = arc.copy()
    eps = 1e-7
    rep = lambda z: np.concatenate([z, z, z])  # noqa: E731
    sec3 = tuple(rep(z) for z in sec)
    a3 = rep(np.broadcast_to(a, X1.shape)) if np.ndim(a) == 2 else a
    ok = np.zeros(m, bool)
    for _ in range(iters):
        P3 = np.concatenate([psi, psi + eps, psi])
        L3 = np.concatenate([ell, ell, ell + eps])
        _, xe, ve, _ = _shoot(rep(X1), sec3, P3, L3, a3, nsteps)
        F = _residual(rep(X2), xe, ve, a3).reshape(3, m, 2)
        ok = np.abs(F[0]).max(axis=1) < tol
        if ok.all():
            break
        J = np.stack([(F[1] - F[0]) / eps, (F[2] - F[0]) / eps], axis=2)  # (m, 2, 2)
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        det = np.where(np.abs(det) > 1e-300, det, 1e-300)
        dpsi = -(J[:, 1, 1] * F[0, :, 0] - J[:, 0, 1] * F[0, :, 1]) / det
        dell = -(-J[:, 1, 0] * F[0, :, 0] + J[:, 0, 0] * F[0, :, 1]) / det
        lim = np.maximum(np.abs(dpsi), np.abs(dell)) / 0.2
        scale = np.where(lim > 1.0, 1.0 / lim, 1.0)
        psi, ell = np.where(ok, psi, psi + scale * dpsi), np.where(ok, ell, ell + scale * dell)
    x0, xe, _, _ = _shoot(X1, sec, psi, ell, a, nsteps)
    ok &= np.isfinite(xe).all(axis=1) & (ell >= 0.0)
    return ok, x0, xe, ell, (sec, psi)


# ------------------------------------------------------------------------------------------ driver
def ellipsoid_core(p, s, radii, axis, sign, method, inside, geometry=False):
    """Wrap ``(n,3)`` segments over the ellipsoid; returns the dict used by ``WrapBatch``.

    See the module docstring for the algorithm. ``geometry=True`` adds drawing data.
    """
    from shoulder_pin.paths.reference.wrapping import _empty, _inside

    if method not in _METHODS:
        raise WrappingError(f"unknown ellipsoid wrap method {method!r}; valid: {', '.join(_METHODS)}")
    res = _empty(p, s)
    radii = np.broadcast_to(np.asarray(radii, float), p.shape)  # one row of radii per segment
    fac = 3.0 / radii.sum(axis=1)
    a, X1all, X2all = radii * fac[:, None], p * fac[:, None], s * fac[:, None]
    q1, q2 = _dot(X1all / a, X1all / a), _dot(X2all / a, X2all / a)
    depth = lambda x, q: np.linalg.norm(x, axis=1) * (1.0 - 1.0 / np.sqrt(np.maximum(q, 1e-300)))  # noqa
    ins = _inside(q1 - 1 < -1e-4, q2 - 1 < -1e-4, -depth(p, q1), -depth(s, q2),
                  lambda i: f"ellipsoid (radii {radii[i, 0]:g}, {radii[i, 1]:g}, {radii[i, 2]:g} m; depth along "
                  "the ray from the centre)", inside)
    col = np.abs(_dot(_unit(X1all), _unit(X2all)) - 1.0) < 1e-4
    D = X1all - X2all
    f1, f2 = D / a, X2all / a
    qa, qb, qc = _dot(f1, f1), 2.0 * _dot(f1, f2), _dot(f2, f2) - 1.0
    disc = qb * qb - 4.0 * qa * qc
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        l1, l2 = (-qb + sq) / (2 * qa), (-qb - sq) / (2 * qa)
    hit = ~ins & ~col & (disc >= 0) & (l1 > 0) & (l1 < 1) & (l2 > 0) & (l2 < 1)
    res["code"][ins] = 1  # INSIDE
    if not hit.any():
        return res
    X1, X2, D, a, fac_all, fac = X1all[hit], X2all[hit], D[hit], a[hit], fac, fac[hit]
    R1, R2 = X2 + l1[hit, None] * D, X2 + l2[hit, None] * D
    c1, fw = _c1("hybrid" if method == "geodesic" else method, R1, R2, D, a)
    wrong = np.zeros(len(c1), bool)
    if sign != 0:
        wrong = np.where(c1[:, axis] >= 0, 1, -1) != sign
        if wrong.any():
            cw = c1[wrong].copy()
            cw[:, axis] = -cw[:, axis]
            w = np.minimum(fw[wrong], 1.0)
            pull = w > 0
            if pull.any():
                moved = cw[pull].copy()
                moved[:, axis] *= 1.0 - w[pull]
                cw[pull] = _closest_3d(a[wrong][pull], moved)
            c1[wrong] = cw
    on1, on2 = np.abs(q1[hit] - 1) < 1e-4, np.abs(q2[hit] - 1) < 1e-4
    good, t1, t2, arc, draw = _plane_path(X1, X2, c1, a, on1, on2)
    if method == "geodesic":
        ok, g1, g2, garc, gdraw = _geodesic(X1, X2, t1, arc, a)
        # keep only a geodesic that is no longer than the planar path (Newton can land on a saddle)
        span = lambda u, v, w: (np.linalg.norm(X1 - u, axis=1) + w + np.linalg.norm(v - X2, axis=1))  # noqa
        ok &= good & (span(g1, g2, garc) <= span(t1, t2, arc) + 1e-12)
        t1, t2, arc = np.where(ok[:, None], g1, t1), np.where(ok[:, None], g2, t2), np.where(ok, garc, arc)
        draw = draw + (ok, gdraw, X1)
    idx = np.flatnonzero(hit)[good]
    res["wrapped"][idx] = True
    res["code"][idx] = 3  # MANDATORY: OpenSim's ellipsoid returns mandatoryWrap whenever it wraps
    fg = fac[good]
    res["t1"][idx], res["t2"][idx], res["arc"][idx] = t1[good] / fg[:, None], t2[good] / fg[:, None], arc[good] / fg
    if geometry:
        res["draw"], res["good"], res["fac"], res["a"] = draw, good, fac_all, a
        res["mirrored"] = np.zeros(len(p), bool)
        res["mirrored"][np.flatnonzero(hit)] = wrong
    return res


def ellipsoid_surface_path(p, s, radii, axis, sign, method, k):
    """``(k, 3)`` surface polyline of the first segment in ``p``, ``s`` (``(0, 3)`` if not wrapped)."""
    res = ellipsoid_core(p[:1], s[:1], radii, axis, sign, method, "straight", geometry=True)
    if not res["wrapped"][0]:
        return np.zeros((0, 3))
    fac, a = float(res["fac"][0]), res["a"]
    sec, start, span, use_ccw = res["draw"][:4]
    if method == "geodesic" and res["draw"][4][0]:
        gsec, psi = res["draw"][5]
        ell = np.array([res["arc"][0] * fac])
        _, _, _, track = _shoot(res["draw"][6], gsec, psi, ell, a, k - 1, record=True)
        return track[0] / fac
    th = start[0] + np.linspace(0.0, span[0], k)
    if not use_ccw[0]:
        th = th[::-1]
    sec0 = tuple(z[:1].repeat(k, axis=0) for z in sec)
    pts = _on(sec0, th) / fac
    pts[0], pts[-1] = res["t1"][0], res["t2"][0]
    return pts

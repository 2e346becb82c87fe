"""Tests of shoulder_pin.paths.reference.wrapping (pure geometry; OpenSim comparisons are marked ``opensim``)."""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

from shoulder_pin.errors import WrappingError
from shoulder_pin.paths.reference import wrapping as W

THORAX = (0.0740668, 0.169952, 0.0704834)  # Seth 2019 'Thorax' radii [m]
DELTSCA = (0.0403287, 0.0906472, 0.0300459)
HHEAD_INFRA = (0.0298252, 0.0233659, 0.0302255)


def _pairs(kind, dims, n, seed, angle=(30.0, 130.0), gap=(0.005, 0.05)):
    """Shoulder-like random segments: p, s a few cm off the surface, 30-130 deg apart."""
    rng = np.random.default_rng(seed)
    d1 = rng.normal(size=(n, 3))
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    perp = np.cross(d1, rng.normal(size=(n, 3)))
    perp /= np.linalg.norm(perp, axis=1, keepdims=True)
    ang = np.radians(rng.uniform(*angle, size=(n, 1)))
    d2 = np.cos(ang) * d1 + np.sin(ang) * perp
    out = []
    for d in (d1, d2):
        if kind == "sphere":
            x = d * dims
            nrm = d
        elif kind == "cylinder":
            r, L = dims
            d[:, 2] = rng.uniform(-0.8, 0.8, n)
            rho = np.hypot(d[:, 0], d[:, 1])[:, None]
            x = np.concatenate([d[:, :2] / rho * r, d[:, 2:] * 0.5 * L], axis=1)
            nrm = np.concatenate([d[:, :2] / rho, np.zeros((n, 1))], axis=1)
        else:
            a = np.asarray(dims)
            x = d / np.sqrt(((d / a) ** 2).sum(axis=1, keepdims=True))
            nrm = x / a ** 2
            nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        out.append(x + rng.uniform(*gap, size=(n, 1)) * nrm)
    return out[0], out[1]


def _envelope_error(fn, p, s, h=1e-6):
    """Max over p, s of |central-difference gradient of the total length - unit(x - t)|, wrapped rows."""
    b = fn(p, s)
    p, s = p[b.wrapped], s[b.wrapped]
    b = fn(p, s)
    u1 = (p - b.t1) / np.linalg.norm(p - b.t1, axis=1, keepdims=True)
    u2 = (s - b.t2) / np.linalg.norm(s - b.t2, axis=1, keepdims=True)
    g1, g2 = np.zeros_like(p), np.zeros_like(s)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        g1[:, k] = (fn(p + e, s).total_length(p + e, s) - fn(p - e, s).total_length(p - e, s)) / (2 * h)
        g2[:, k] = (fn(p, s + e).total_length(p, s + e) - fn(p, s - e).total_length(p, s - e)) / (2 * h)
    err = np.maximum(np.linalg.norm(g1 - u1, axis=1), np.linalg.norm(g2 - u2, axis=1))
    return err[b.wrapped]


# ---------------------------------------------------------------------------------------------- sphere
def test_sphere_symmetric_known_answer():
    r, x0, y0 = 0.02, 0.05, 0.005
    p, s = np.array([[-x0, y0, 0.0]]), np.array([[x0, y0, 0.0]])
    b = W.wrap_sphere(p, s, r)
    D = np.hypot(x0, y0)
    alpha, beta = np.arctan2(y0, x0), np.arccos(r / D)
    arc = r * (np.pi - 2 * alpha - 2 * beta)
    assert b.wrapped[0]
    assert b.arc_length[0] == pytest.approx(arc, abs=1e-12)
    assert b.total_length(p, s)[0] == pytest.approx(2 * np.sqrt(D * D - r * r) + arc, abs=1e-12)
    assert b.t1[0] == pytest.approx([r * np.cos(np.pi - alpha - beta), r * np.sin(np.pi - alpha - beta), 0], abs=1e-12)
    assert b.t1[0, 1] > 0 and b.t2[0, 1] > 0  # the short way, over +y


def test_sphere_tangent_geometry_random():
    p, s = _pairs("sphere", 0.0245, 300, 1, angle=(60.0, 170.0))
    b = W.wrap_sphere(p, s, 0.0245)
    w = b.wrapped
    assert w.sum() > 50
    for t, x in ((b.t1[w], p[w]), (b.t2[w], s[w])):
        assert np.allclose(np.linalg.norm(t, axis=1), 0.0245, atol=1e-12)
        assert np.allclose(np.einsum("ij,ij->i", t, x - t), 0.0, atol=1e-12)  # tangency
        # path plane contains the centre
        nrm = np.cross(p[w], s[w])
        assert np.allclose(np.einsum("ij,ij->i", nrm, t), 0, atol=1e-12)
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", b.t1[w], b.t2[w]) / 0.0245 ** 2, -1, 1))
    assert np.allclose(b.arc_length[w], 0.0245 * ang, atol=1e-12)
    nw = ~w
    assert np.array_equal(b.t1[nw], p[nw]) and np.array_equal(b.t2[nw], s[nw]) and (b.arc_length[nw] == 0).all()
    assert np.allclose(b.total_length(p, s)[nw], np.linalg.norm(p - s, axis=1)[nw])


def test_sphere_quadrant():
    p, s = np.array([[-0.05, 0.005, 0.0]]), np.array([[0.05, 0.005, 0.0]])
    top = W.wrap_sphere(p, s, 0.02, "+y")
    free = W.wrap_sphere(p, s, 0.02, "all")
    bottom = W.wrap_sphere(p, s, 0.02, "-y")
    assert np.allclose(top.t1, free.t1) and top.arc_length[0] == pytest.approx(free.arc_length[0])
    assert bottom.wrapped[0] and bottom.t1[0, 1] < 0 and bottom.t2[0, 1] < 0
    assert bottom.total_length(p, s)[0] > free.total_length(p, s)[0]
    # OpenSim wraps a sphere only when the segment actually cuts it, whatever the quadrant
    miss = np.array([[-0.05, 0.03, 0.0]]), np.array([[0.05, 0.03, 0.0]])
    assert not W.wrap_sphere(*miss, 0.02, "-y").wrapped[0]


def test_quadrant_names():
    p, s = np.array([[-0.05, 0.005, 0.0]]), np.array([[0.05, 0.005, 0.0]])
    for q in ("x", "+X", "-Z", "ALL", "All"):
        W.wrap_sphere(p, s, 0.02, q)
    with pytest.raises(WrappingError, match="quadrant"):
        W.wrap_sphere(p, s, 0.02, "up")


# -------------------------------------------------------------------------------------------- cylinder
def test_cylinder_helix_known_answer():
    r, x0, y0, z1, z2 = 0.01, 0.04, 0.004, -0.02, 0.03
    p, s = np.array([[-x0, y0, z1]]), np.array([[x0, y0, z2]])
    b = W.wrap_cylinder(p, s, r, 0.2)
    D = np.hypot(x0, y0)
    arc2d = r * (np.pi - 2 * np.arctan2(y0, x0) - 2 * np.arccos(r / D))
    H = 2 * np.sqrt(D * D - r * r) + arc2d
    assert b.total_length(p, s)[0] == pytest.approx(np.hypot(H, z2 - z1), abs=1e-12)
    assert b.arc_length[0] == pytest.approx(arc2d * np.hypot(H, z2 - z1) / H, abs=1e-12)
    assert np.hypot(*b.t1[0, :2]) == pytest.approx(r, abs=1e-14)


def test_cylinder_end_caps_and_quadrant():
    p, s = np.array([[-0.04, 0.004, 0.15]]), np.array([[0.04, 0.004, 0.16]])
    assert W.wrap_cylinder(p, s, 0.01, 0.4).wrapped[0]
    assert not W.wrap_cylinder(p, s, 0.01, 0.2).wrapped[0]  # tangent points beyond the end cap
    # OpenSim: with both points off the active side the path always wraps (round the active side)
    p, s = np.array([[-0.04, 0.03, 0.0]]), np.array([[0.04, 0.03, 0.0]])
    assert not W.wrap_cylinder(p, s, 0.01, 0.2).wrapped[0]
    b = W.wrap_cylinder(p, s, 0.01, 0.2, "-y")
    assert b.wrapped[0] and b.t1[0, 1] < 0 and b.t2[0, 1] < 0


def test_cylinder_methods_agree_to_second_order():
    p, s = _pairs("cylinder", (0.0126, 0.0857), 300, 2)
    g = W.wrap_cylinder(p, s, 0.0126, 0.0857, "all")
    o = W.wrap_cylinder(p, s, 0.0126, 0.0857, "all", method="opensim")
    assert np.array_equal(g.wrapped, o.wrapped)
    d = o.total_length(p, s) - g.total_length(p, s)
    assert (d >= -1e-12).all()  # the geodesic is the shortest
    assert np.median(d) < 1e-5


def test_cylinder_iterated_is_close_to_geodesic():
    p, s = _pairs("cylinder", (0.0126, 0.0857), 300, 3)
    g = W.wrap_cylinder(p, s, 0.0126, 0.0857, "all")
    it = W.wrap_cylinder(p, s, 0.0126, 0.0857, "all", method="iterated")
    o = W.wrap_cylinder(p, s, 0.0126, 0.0857, "all", method="opensim")
    assert np.array_equal(g.wrapped, it.wrapped)
    Lg, Li, Lo = (b.total_length(p, s) for b in (g, it, o))
    assert (Li >= Lg - 1e-12).all()  # the geodesic is the shortest
    assert np.abs(Li - Lg).max() < 1e-5
    assert np.abs(Li - Lg).sum() < np.abs(Lo - Lg).sum()  # iterating moves towards the geodesic
    assert np.array_equal(np.hypot(it.t1[:, 0], it.t1[:, 1]), np.hypot(o.t1[:, 0], o.t1[:, 1]))  # axial slide


def test_opensim_return_codes():
    """WrapBatch.code is OpenSim's WrapAction: it decides how a path picks among candidate segments."""
    p, s = np.array([[-0.05, 0.005, 0.0], [-0.05, 0.05, 0.0], [-0.01, 0.0, 0.0]]), \
        np.array([[0.05, 0.005, 0.0], [0.05, 0.05, 0.0], [0.05, 0.0, 0.0]])
    sph = W.wrap_sphere(p, s, 0.02)
    assert sph.code.tolist() == [W.WRAPPED, W.NO_WRAP, W.INSIDE]  # an unconstrained sphere is never mandatory
    ell = W.wrap_ellipsoid(p, s, (0.02, 0.025, 0.03))
    assert ell.code.tolist() == [W.MANDATORY, W.NO_WRAP, W.INSIDE]  # the ellipsoid always is
    cyl = W.wrap_cylinder(p, s, 0.02, 0.1)
    assert cyl.code.tolist() == [W.MANDATORY, W.NO_WRAP, W.INSIDE]
    # quadrant, both points off the active side: OpenSim wraps but says "wrapped", not mandatory
    q = W.wrap_cylinder(np.array([[-0.04, 0.03, 0.0]]), np.array([[0.04, 0.03, 0.0]]), 0.01, 0.2, "-y")
    assert q.wrapped[0] and q.code[0] == W.WRAPPED
    for b in (sph, ell, cyl):
        assert np.array_equal(b.wrapped, np.isin(b.code, (W.WRAPPED, W.MANDATORY)))


def test_cylinder_long_wrap_rule():
    # both points on the inactive side, clockwise signed angle: OpenSim 4.6 goes round 1 + turns
    p, s = np.array([[0.0018, 0.0401, 0.0341]]), np.array([[0.0066, 0.0674, -0.0097]])
    bo = W.wrap_cylinder(p, s, 0.0126, 0.0857, "-y")
    bg = W.wrap_cylinder(p, s, 0.0126, 0.0857, "-y", long_wrap_rule="geometric")
    assert bo.arc_length[0] > 0.0126 * 2 * np.pi > bg.arc_length[0] > 0.0126 * np.pi


# ------------------------------------------------------------------------------------------- ellipsoid
@pytest.mark.parametrize("method", ["hybrid", "midpoint", "geodesic"])
def test_ellipsoid_reduces_to_sphere(method):
    p, s = _pairs("sphere", 0.03, 200, 3)
    bs = W.wrap_sphere(p, s, 0.03)
    be = W.wrap_ellipsoid(p, s, (0.03, 0.03, 0.03), method=method)
    assert np.array_equal(bs.wrapped, be.wrapped)
    assert np.abs(be.total_length(p, s) - bs.total_length(p, s)).max() < 1e-9


@pytest.mark.parametrize("radii", [THORAX, DELTSCA, HHEAD_INFRA])
def test_ellipsoid_tangent_points_on_surface_and_tangent(radii):
    p, s = _pairs("ellipsoid", radii, 200, 4)
    a = np.asarray(radii)
    for method in ("hybrid", "geodesic"):
        b = W.wrap_ellipsoid(p, s, radii, method=method)
        w = b.wrapped
        assert w.sum() > 20
        for t, x in ((b.t1[w], p[w]), (b.t2[w], s[w])):
            assert np.allclose(((t / a) ** 2).sum(1), 1.0, atol=1e-8)
            nrm = t / a ** 2
            cosang = np.einsum("ij,ij->i", nrm, x - t) / np.linalg.norm(nrm, axis=1) / np.linalg.norm(x - t, axis=1)
            assert np.abs(cosang).max() < 1e-6
        L, straight = b.total_length(p, s), np.linalg.norm(p - s, axis=1)
        assert (L[w] >= straight[w] - 1e-12).all()


def test_geodesic_not_longer_than_opensim_plane():
    p, s = _pairs("ellipsoid", THORAX, 300, 5)
    h = W.wrap_ellipsoid(p, s, THORAX).total_length(p, s)
    g = W.wrap_ellipsoid(p, s, THORAX, method="geodesic").total_length(p, s)
    assert (g <= h + 1e-12).all()


def test_ellipsoid_quadrant_moves_wrap_to_active_side():
    p, s = np.array([[-0.12, 0.0, 0.01]]), np.array([[0.12, 0.0, 0.015]])
    up = W.wrap_ellipsoid(p, s, (0.05, 0.08, 0.04), "+z")
    down = W.wrap_ellipsoid(p, s, (0.05, 0.08, 0.04), "-z")
    assert up.wrapped[0] and down.wrapped[0]
    assert up.t1[0, 2] > 0 and down.t1[0, 2] < 0


# ------------------------------------------------------------------------------------ envelope property
def test_envelope_sphere_cylinder_exact():
    p, s = _pairs("sphere", 0.0245, 100, 6)
    assert _envelope_error(lambda a, b: W.wrap_sphere(a, b, 0.0245), p, s).max() < 1e-6
    p, s = _pairs("cylinder", (0.0126, 0.0857), 100, 7)
    for q in ("all", "-y"):
        def fn(a, b, q=q):
            return W.wrap_cylinder(a, b, 0.0126, 0.0857, q, long_wrap_rule="geometric")

        assert _envelope_error(fn, p, s).max() < 1e-6


@pytest.mark.parametrize("radii", [THORAX, HHEAD_INFRA])
def test_envelope_ellipsoid_geodesic(radii):
    p, s = _pairs("ellipsoid", radii, 80, 8)
    err = _envelope_error(lambda a, b: W.wrap_ellipsoid(a, b, radii, method="geodesic"), p, s)
    assert np.median(err) < 1e-7 and np.percentile(err, 90) < 1e-6


def test_envelope_fails_for_opensim_hybrid():
    """Documents that OpenSim's planar ellipsoid path is not a geodesic (first-order error)."""
    p, s = _pairs("ellipsoid", THORAX, 80, 8)
    err = _envelope_error(lambda a, b: W.wrap_ellipsoid(a, b, THORAX), p, s)
    assert np.median(err) > 1e-4


# ----------------------------------------------------------------------------------- lift-off continuity
def _fine_scan(fn, s, path, lo, hi, step):
    """Bracket lift-off on a coarse grid of ``path(u)``, then return lengths and wrap flags on a fine
    grid of spacing ``step`` across +-30 steps around it."""
    coarse = np.linspace(lo, hi, 61)
    flags = np.array([fn(path(u), s).wrapped[0] for u in coarse])
    k = int(np.argmax(flags != flags[0]))
    assert k > 0, "no lift-off in the scanned range"
    fine = coarse[k] + step * np.arange(-30, 31)
    L = np.array([fn(path(u), s).total_length(path(u), s)[0] for u in fine])
    w = np.array([fn(path(u), s).wrapped[0] for u in fine])
    return L, w


@pytest.mark.parametrize("case", ["sphere", "cylinder", "hybrid", "midpoint", "geodesic"])
def test_lift_off_continuity(case):
    """No jump > 0.05 mm (second difference) as p moves through lift-off in 0.1 mm / 0.1 deg steps."""
    fns = {"sphere": lambda p, s: W.wrap_sphere(p, s, 0.025),
           "cylinder": lambda p, s: W.wrap_cylinder(p, s, 0.025, 0.3),
           "hybrid": lambda p, s: W.wrap_ellipsoid(p, s, (0.025, 0.04, 0.03)),
           "midpoint": lambda p, s: W.wrap_ellipsoid(p, s, (0.025, 0.04, 0.03), method="midpoint"),
           "geodesic": lambda p, s: W.wrap_ellipsoid(p, s, (0.025, 0.04, 0.03), method="geodesic")}
    fn = fns[case]
    s = np.array([[0.08, 0.02, 0.005]])
    p0 = np.array([-0.08, 0.0, -0.004])
    translate = lambda u: (p0 + [0.0, u, 0.0])[None]  # noqa: E731
    rotate = lambda t: np.array([[np.cos(t) * p0[0], -np.sin(t) * p0[0], p0[2]]])  # noqa: E731
    for path, lo, hi, step in ((translate, 0.0, 0.12, 1e-4), (rotate, 0.0, np.radians(80), np.radians(0.1))):
        L, w = _fine_scan(fn, s, path, lo, hi, step)
        assert w.any() and not w.all()
        assert np.abs(np.diff(L, 2)).max() < 5e-5
        dp = 1e-4 if path is translate else np.linalg.norm(p0[:2]) * np.radians(0.1)
        assert np.abs(np.diff(L)).max() < 1.05 * dp  # |dL/dp| <= 1 for a taut path


# -------------------------------------------------------------------------------- inside / degenerate
def test_inside_point_straight_or_raise():
    p, s = np.array([[0.01, 0.0, 0.0], [-0.05, 0.001, 0]]), np.array([[0.05, 0.0, 0.0], [0.05, 0.0, 0]])
    b = W.wrap_sphere(p, s, 0.02)
    assert not b.wrapped[0] and b.wrapped[1]
    assert b.total_length(p, s)[0] == pytest.approx(0.04)
    with pytest.raises(WrappingError, match=r"p\[0\] lies 10.000 mm inside the sphere"):
        W.wrap_sphere(p, s, 0.02, inside="raise")
    with pytest.raises(WrappingError, match=r"s\[0\] lies 5.000 mm inside the cylinder"):
        W.wrap_cylinder([[0.05, 0, 0]], [[0.0, 0.015, 0.3]], 0.02, 0.1, inside="raise")
    with pytest.raises(WrappingError, match=r"p\[0\].*inside the ellipsoid"):
        W.wrap_ellipsoid(p, s, (0.02, 0.03, 0.02), inside="raise")
    be = W.wrap_ellipsoid(p, s, (0.02, 0.03, 0.02))
    assert not be.wrapped[0] and np.isfinite(be.total_length(p, s)).all()


def test_bad_arguments():
    p = np.zeros((2, 3))
    with pytest.raises(WrappingError, match="not finite"):
        W.wrap_sphere(p + [np.nan, 0, 0], p + 1, 0.02)
    with pytest.raises(WrappingError, match="shape"):
        W.wrap_sphere(p, np.zeros((3, 3)), 0.02)
    with pytest.raises(WrappingError, match="radius"):
        W.wrap_sphere(p + 1, p - 1, -0.02)
    with pytest.raises(WrappingError, match="radii"):
        W.wrap_ellipsoid(p + 1, p - 1, (0.02, 0.0, 0.02))
    with pytest.raises(WrappingError, match="method"):
        W.wrap_ellipsoid(p + 1, p - 1, (0.02, 0.02, 0.02), method="frans")
    with pytest.raises(WrappingError, match="inside"):
        W.wrap_sphere(p + 1, p - 1, 0.02, inside="ignore")


def test_degenerate_geometry_never_nan():
    r = 0.02
    p = np.array([[-0.05, 0, 0], [-0.05, 0, 0], [0.05, 0, 0], [-0.05, r, 0], [0, 0.03, 0], [r, 0, 0]])
    s = np.array([[0.05, 0, 0], [-0.05, 0, 0], [0.06, 0, 0], [0.05, r, 0], [0, 0.03, 0.05], [-0.05, 0.001, 0]])
    for b in (W.wrap_sphere(p, s, r), W.wrap_cylinder(p, s, r, 0.1), W.wrap_cylinder(p, s, r, 0.1, "-y"),
              W.wrap_ellipsoid(p, s, (r, r, r)), W.wrap_ellipsoid(p, s, (r, 1.5 * r, r), "+y"),
              W.wrap_ellipsoid(p, s, (r, 1.5 * r, r), method="geodesic")):
        for x in (b.t1, b.t2, b.arc_length, b.total_length(p, s)):
            assert np.isfinite(x).all()
    # line through the centre: any plane gives the same length
    b = W.wrap_sphere(p[:1], s[:1], r)
    expected = 2 * np.sqrt(0.05 ** 2 - r * r) + r * (np.pi - 2 * np.arccos(r / 0.05))
    assert b.total_length(p[:1], s[:1])[0] == pytest.approx(expected)


def test_zero_coordinate_special_case():
    """A segment in the plane z = 0 triggers OpenSim's 2-D closest-point branches.

    OpenSim 4.6 gives 0.2680542 m (hybrid, axial) and 0.3835808 m (midpoint) for this segment: the
    axial ("Frans") point used by hybrid leaves the plane because Eberly's on-axis formula returns z > 0.
    """
    p, s = np.array([[-0.12, 0.01, 0.0]]), np.array([[0.1, 0.03, 0.0]])
    for m, ref in (("hybrid", 0.2680542), ("midpoint", 0.3835808)):
        b = W.wrap_ellipsoid(p, s, THORAX, method=m)
        assert b.wrapped[0] and b.total_length(p, s)[0] == pytest.approx(ref, abs=1e-5)


# --------------------------------------------------------------------------------- vectorisation / draw
def test_batch_equals_rows():
    p, s = _pairs("ellipsoid", DELTSCA, 30, 9)
    for fn in (lambda a, b: W.wrap_ellipsoid(a, b, DELTSCA), lambda a, b: W.wrap_sphere(a, b, 0.035),
               lambda a, b: W.wrap_cylinder(a, b, 0.02, 0.1, "-y")):
        full = fn(p, s)
        for i in range(0, 30, 7):
            one = fn(p[i], s[i])
            assert one.wrapped[0] == full.wrapped[i]
            assert np.allclose(one.t1[0], full.t1[i], atol=1e-13) and np.allclose(one.arc_length[0], full.arc_length[i])


@pytest.mark.parametrize("kind,params", [("sphere", {"radius": 0.0245}),
                                          ("cylinder", {"radius": 0.0126, "length": 0.0857, "quadrant": "-y"}),
                                          ("ellipsoid", {"radii": THORAX}),
                                          ("ellipsoid", {"radii": THORAX, "method": "geodesic"})])
def test_surface_path(kind, params):
    dims = params.get("radius") if kind == "sphere" else (
        (params["radius"], params["length"]) if kind == "cylinder" else params["radii"])
    p, s = _pairs(kind, dims, 40, 10)
    fn = {"sphere": W.wrap_sphere, "cylinder": W.wrap_cylinder, "ellipsoid": W.wrap_ellipsoid}[kind]
    b = fn(p, s, **params)
    i = int(np.flatnonzero(b.wrapped)[0])
    pts = W.surface_path(kind, params, p, s, i, n_points=200)
    assert pts.shape == (200, 3)
    assert np.allclose(pts[0], b.t1[i], atol=1e-9) and np.allclose(pts[-1], b.t2[i], atol=1e-9)
    poly = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert poly == pytest.approx(b.arc_length[i], rel=1e-3)
    j = int(np.flatnonzero(~b.wrapped)[0]) if (~b.wrapped).any() else None
    if j is not None:
        assert W.surface_path(kind, params, p, s, j).shape == (0, 3)


# --------------------------------------------------------------------------------------------- OpenSim
@pytest.fixture(scope="module")
def harness():
    pytest.importorskip("opensim")
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))
    import wrap_opensim_check as H

    return H


@pytest.mark.opensim
@pytest.mark.parametrize("quadrant", ["all", "+x", "-y", "+z"])
def test_opensim_sphere(harness, quadrant):
    rng = np.random.default_rng(11)
    p, s, Lo, Lm = harness.compare("sphere", 0.0245, quadrant, 150, rng)
    assert np.abs(Lo - Lm).max() < 1e-9


@pytest.mark.opensim
@pytest.mark.parametrize("quadrant", ["all", "-y", "+x"])
def test_opensim_cylinder_single_wrap(harness, quadrant):
    rng = np.random.default_rng(12)
    p, s, Lo, Lm = harness.compare("cylinder", (0.0126, 0.0857), quadrant, 150, rng, method="opensim")
    assert np.abs(Lo - Lm).max() < 1e-9


@pytest.mark.opensim
def test_opensim_cylinder_two_wraps_is_geodesic(harness):
    rng = np.random.default_rng(13)
    p, s, Lo, Lm = harness.compare("cylinder", (0.0197, 0.101), "all", 150, rng, method="geodesic", extra_wrap=True)
    assert np.abs(Lo - Lm).max() < 1e-5


@pytest.mark.opensim
@pytest.mark.parametrize("quadrant", ["all", "-y", "+x"])
def test_opensim_cylinder_two_wraps_iterated(harness, quadrant):
    rng = np.random.default_rng(15)
    p, s, Lo, Lm = harness.compare("cylinder", (0.0197, 0.101), quadrant, 150, rng, method="iterated", extra_wrap=True)
    assert np.abs(Lo - Lm).max() < 1e-9


@pytest.mark.opensim
@pytest.mark.parametrize("name,radii", [("Thorax", THORAX), ("deltsca", DELTSCA), ("hheadInfra", HHEAD_INFRA)])
@pytest.mark.parametrize("method", ["hybrid", "midpoint"])
def test_opensim_ellipsoid(harness, name, radii, method):
    rng = np.random.default_rng(14)
    p, s, Lo, Lm = harness.compare("ellipsoid", radii, "all", 150, rng, method=method,
                                   gap=(0.005, 0.05), angle=(20.0, 120.0))
    d = np.abs(Lo - Lm)
    assert np.percentile(d, 95) < 1e-4 and d.max() < 5e-4

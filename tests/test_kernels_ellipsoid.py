"""The compiled ellipsoid wrap (shoulder_pin.kernels.wrap_ellipsoid) against the numpy reference.

The kernel runs the reference's operations in the same order (including Eberly's Newton iterates of
the hybrid fan), so codes are equal and tangent points / arcs agree to round-off: the observed floor
is ~5e-16 m (the libm and numpy transcendental functions differ in the last bit); ``TOL`` leaves room.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from scipy.special import ellipe, ellipeinc

from shoulder_pin import paths
from shoulder_pin.bench import trajectory
from shoulder_pin.kernels import wrap_ellipsoid as K
from shoulder_pin.wrap_ellipsoid import ellipsoid_core
from shoulder_pin.wrapping import INSIDE, MANDATORY, NO_WRAP, _parse_quadrant

TOL = 1e-12  # [m], t1, t2 and arc
QUADRANTS = ("all", "+x", "-x", "+y", "-y", "+z", "-z")
_MU_MIN, _MU_MAX = 0.7073, 0.9  # the hybrid method's thresholds (shoulder_pin.wrap_ellipsoid)


def _reference(p, s, radii, axis, sign, method):
    res = ellipsoid_core(p[None], s[None], radii, axis, sign, method, "straight", geometry=True)
    mirrored = bool(res["mirrored"][0]) if "mirrored" in res else False
    return int(res["code"][0]), np.concatenate([res["t1"][0], res["t2"][0], res["arc"]]), mirrored


def _kernel(p, s, radii, axis, sign, method):
    out = np.full(7, np.nan)
    code = K.ellipsoid_wrap(p, s, radii, axis, sign, K.HYBRID if method == "hybrid" else K.MIDPOINT, out)
    return code, out


def _hybrid_class(p, s, radii):
    """``"fan"``, ``"blend"`` or ``"axial"``: which c1 the hybrid method uses for a wrapping segment."""
    fac = 3.0 / radii.sum()
    a, x1, x2 = radii * fac, p * fac, s * fac
    d = x1 - x2
    f1, f2 = d / a, x2 / a
    qa, qb, qc = f1 @ f1, 2.0 * f1 @ f2, f2 @ f2 - 1.0
    sq = np.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))
    r1, r2 = x2 + (-qb + sq) / (2 * qa) * d, x2 + (-qb - sq) / (2 * qa) * d
    mu = np.abs(d) / np.linalg.norm(d)
    k = int(np.argmax(mu))
    tb, mub = -r1[k] / (r2 - r1)[k], mu[k]
    fade = 0.0 if not 0 <= tb <= 1 else min(tb / 0.3, (1 - tb) / 0.3, 1.0)
    if mub > _MU_MIN and fade < 1.0:
        mub = _MU_MIN + fade * (mub - _MU_MIN)
    return "fan" if mub <= _MU_MIN else ("axial" if mub >= _MU_MAX else "blend")


def _compare(segments):
    """Run kernel and reference on ``(p, s, radii, axis, sign, method)`` rows; return the statistics."""
    stats = {"n": 0, "code_mismatch": [], "err": np.zeros(3), "worst": None, "codes": {}, "classes": {},
             "mirrored": 0, "on_surface": 0}
    for i, (p, s, radii, axis, sign, method) in enumerate(segments):
        code_r, ref, mirrored = _reference(p, s, radii, axis, sign, method)
        code_k, got = _kernel(p, s, radii, axis, sign, method)
        stats["n"] += 1
        if code_k != code_r:
            stats["code_mismatch"].append((i, code_k, code_r))
        assert np.isfinite(got).all(), f"segment {i}: kernel output not finite: {got}"
        err = np.abs(got - ref)
        e = np.array([err[0:3].max(), err[3:6].max(), err[6]])
        if e.max() > stats["err"].max():
            stats["worst"] = (i, e.max())
        stats["err"] = np.maximum(stats["err"], e)
        stats["codes"][code_r] = stats["codes"].get(code_r, 0) + 1
        if code_r == MANDATORY:
            cls = "midpoint" if method == "midpoint" else _hybrid_class(p, s, radii)
            stats["classes"][cls] = stats["classes"].get(cls, 0) + 1
            stats["mirrored"] += mirrored
            fac = 3.0 / radii.sum()
            q = [float(((x * fac / (radii * fac)) ** 2).sum()) for x in (p, s)]
            stats["on_surface"] += any(abs(v - 1.0) < 1e-4 for v in q)
    return stats


def _assert_equal(stats, what):
    assert not stats["code_mismatch"], f"{what}: codes differ (row, kernel, reference): {stats['code_mismatch'][:5]}"
    t1, t2, arc = stats["err"]
    assert max(t1, t2, arc) <= TOL, (f"{what}: max |kernel - reference| t1 {t1:.2e}, t2 {t2:.2e}, arc {arc:.2e} m "
                                     f"(worst row {stats['worst']}) > {TOL:.0e} m")


# ------------------------------------------------------------------------------------------ E(phi|m)
def test_ellipeinc_matches_scipy():
    rng = np.random.default_rng(11)
    phi = np.concatenate([rng.uniform(-10.0, 10.0, 3000), rng.uniform(-1e-3, 1e-3, 300),
                          np.pi / 2 * np.arange(-6, 7), [1e-300, -1e-12]])
    m = np.concatenate([rng.uniform(0.0, 0.999, 3300), np.full(13, 0.7), [0.3, 0.999]])
    m[:10] = 0.0
    got = np.array([K.ellipeinc(float(x), float(y)) for x, y in zip(phi, m)])
    ref = ellipeinc(phi, m)
    ok = ref != 0
    rel = np.abs(got[ok] - ref[ok]) / np.abs(ref[ok])
    assert rel.max() <= 1e-14, f"max relative error {rel.max():.2e} at phi={phi[ok][np.argmax(rel)]}"
    assert np.all(got[~ok] == 0.0)
    mm = rng.uniform(0.0, 0.999, 200)
    rel = np.abs(np.array([K.ellipe(float(x)) for x in mm]) - ellipe(mm)) / ellipe(mm)
    assert rel.max() <= 1e-14


# ------------------------------------------------------------------------------------ random segments
def _points(radii, n, rng):
    """Shoulder-like end points: 70 % outside (up to 80 % beyond the surface along a ray from the
    centre), 20 % on the surface (within the 1e-4 band: their own tangent points), 10 % inside."""
    d = rng.normal(size=(n, 3))
    x = d / np.sqrt(((d / radii) ** 2).sum(axis=1, keepdims=True))
    kind = rng.uniform(size=n)
    scale = np.where(kind < 0.7, rng.uniform(1.0, 1.8, n),
                     np.where(kind < 0.9, 1.0 + rng.uniform(-4e-5, 4e-5, n), rng.uniform(0.6, 1.0, n)))
    return x * scale[:, None]


@pytest.fixture(scope="module")
def obstacle_radii(model):
    """The model's ellipsoids (Thorax, the scapular deltsca and the humeral-head hheadInfra)."""
    radii = {name: np.array(ob.radii, float) for name, ob in model.obstacles.items() if ob.kind == "ellipsoid"}
    assert {"Thorax", "hheadInfra"} <= set(radii)
    return radii


def test_random_segments_match_reference(obstacle_radii):
    rng = np.random.default_rng(2024)
    rows = []
    for radii in obstacle_radii.values():
        for quadrant in QUADRANTS:
            axis, sign = _parse_quadrant(quadrant)
            for method, n in (("hybrid", 150), ("midpoint", 40)):
                p, s = _points(radii, n, rng), _points(radii, n, rng)
                rows += [(p[i], s[i], radii, axis, sign, method) for i in range(n)]
    stats = _compare(rows)
    _assert_equal(stats, "random segments")
    # every branch is exercised
    assert set(stats["codes"]) == {NO_WRAP, INSIDE, MANDATORY}
    assert stats["codes"][MANDATORY] > 800
    assert all(stats["classes"].get(c, 0) >= 40 for c in ("fan", "blend", "axial", "midpoint")), stats["classes"]
    assert stats["mirrored"] >= 50 and stats["on_surface"] >= 50, (stats["mirrored"], stats["on_surface"])


def test_degenerate_segments_match_reference(obstacle_radii):
    """Zero coordinates (OpenSim's 2-D reductions, all fan samples in a principal plane), lines through
    the centre, a degenerate wrapping plane (midpoint along the shortest axis: ``good`` is False in
    the reference, NO_WRAP), coincident and far points: same codes, finite, equal results."""
    a = obstacle_radii["Thorax"]
    X, Y, Z = a
    cases = [((0.2, 0.1, 0.0), (0.2, 0.1, 0.0)),  # p = s
             ((0.0, 0.0, 0.0), (0.2, 0.0, 0.0)),  # the centre
             ((2 * X, 0, 0), (-2 * X, 0, 0)), ((0, 2 * Y, 0), (0, -2 * Y, 0)),  # through the centre
             ((0, 0, 2 * Z), (0, 0, -2 * Z)), ((X, Y, Z), (-X, -Y, -Z)),
             ((1.5 * X, 0.0, 0.5 * Z), (-1.5 * X, 0.0, 0.5 * Z)),  # every fan sample has y = 0
             ((1.5 * X, 0.3 * Y, 0.0), (-1.5 * X, 0.2 * Y, 0.0)),
             ((1.5 * X, 1e-14, 0.5 * Z), (-1.5 * X, -1e-14, 0.5 * Z)),  # some samples within 2e-13 of y = 0
             ((0.5 * X, 1.5 * Y, 0.3 * Z), (0.5 * X, -1.5 * Y, 0.3 * Z)),  # parallel to an axis
             ((X, 0, 0), (0, Y, 0)), ((X, 0, 0), (-X, 0, 0)),  # on the surface
             ((X * (1 - 4e-5), 0, 0), (0, 2 * Y, 0)),  # just inside, within the surface band
             ((X, 2 * Y, 1.0001 * Z), (X, -2 * Y, 1.0001 * Z)),  # grazing
             ((1e3, 1.0, 2.0), (-1e3, 3.0, 1.0))]  # far
    rows = [(np.array(p, float), np.array(s, float), a, *_parse_quadrant(q), m)
            for p, s in cases for q in ("all", "+x", "-y", "+z") for m in ("hybrid", "midpoint")]
    with np.errstate(all="ignore"):  # the reference's degenerate plane divides by zero (unused rows)
        stats = _compare(rows)
    _assert_equal(stats, "degenerate segments")
    code, out = _kernel(np.array([0, 0, 2 * Z]), np.array([0, 0, -2 * Z]), a, 0, 0, "midpoint")
    assert code == NO_WRAP and out[6] == 0.0 and np.array_equal(out[:3], [0, 0, 2 * Z])


# ------------------------------------------------------------------------------ the library's segments
@pytest.fixture(scope="module")
def library_segments(model):
    """Every ellipsoid segment ``compute_paths`` wraps (numpy engine) over the benchmark trajectory
    and a few rhythm postures, recorded from ``paths._wrap_rows``."""
    rows = []
    original = paths._wrap_rows

    def record(key, P, S, dims):
        kind, axis, sign, method = key
        if kind == "ellipsoid":
            rows.extend((P[i].copy(), S[i].copy(), np.array(dims[i], float), axis, sign, method)
                        for i in range(len(P)))
        return original(key, P, S, dims)

    numpy_engine = {"engine": "numpy"} if "engine" in inspect.signature(paths.compute_paths).parameters else {}
    postures = trajectory(model, 30) + [model.rhythm_posture(e, plane) for e in (0.0, 60.0, 150.0)
                                        for plane in (-20.0, 30.0, 80.0)]
    paths._wrap_rows = record
    try:
        for posture in postures:
            paths.compute_paths(model, posture, **numpy_engine)
    finally:
        paths._wrap_rows = original
    assert rows, "no ellipsoid segment recorded (paths._wrap_rows not used?)"
    return rows


def test_library_segments_match_reference(library_segments):
    stats = _compare(library_segments)
    _assert_equal(stats, "library segments")
    assert stats["codes"].get(MANDATORY, 0) > 300
    assert {"fan", "blend", "axial", "midpoint"} <= set(stats["classes"]), stats["classes"]

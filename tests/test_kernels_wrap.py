"""The compiled sphere / cylinder wrap kernels against the numpy reference (shoulder_pin.paths.reference.wrapping).

Each kernel call (one segment) is compared with the reference's result for the same row: OpenSim's
return code exactly; t1, t2, the arc length and the cylinder's signed sweep (the sphere's far-side flag)
to 1e-12 m (rad). Reference rows are computed in batches, as :func:`shoulder_pin.paths.assemble._wrap_rows`
calls them (every operation of the reference is row by row, so a row does not depend on its batch).

Round-off floor. The kernels form every sum in numpy's order, and their sqrt / sin / cos / hypot are
numpy's bit for bit; numpy's vectorised ``arcsin``, ``arccos`` and ``arctan2`` differ from the C
library's (which numba calls) in the last bit for ~8 % of arguments. Against a reference whose three
functions are the C library's, the kernels agree to the last bit on every segment here (asserted to
1e-12). Against the plain reference, that last bit matters only where the reference itself is
ill-posed, and there the tolerance is stated, not 1e-12:

* exact ties (a line through the sphere's centre, through the cylinder's axis): which of two mirror
  solutions the reference picks is decided by that bit (another CPU gives numpy another choice);
* nearly tangent sphere segments: the arc is ``r acos(c)``; a change of a few ulp in ``c`` moves it by
  ``r * (a few ulp) / sin(theta)`` (up to ~5e-10 m for theta ~ 1e-5);
* "iterated" long wraps beyond a full turn (OpenSim 4.6's ``2 pi - theta`` for a negative signed angle):
  OpenSim's iteration then walks metres along the infinite cylinder and the 1-ulp difference in the
  sweep grows to ~4e-12 of the distance walked: tolerance ``max(1e-12 m, 1e-11 |value|)``, which is
  1e-12 m for every shoulder-sized value (|value| <= 0.1 m).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoulder_pin.bench import trajectory
from shoulder_pin.kernels import wrap_sphere_cylinder as K
from shoulder_pin.paths import assemble as PATHS
from shoulder_pin.paths.reference import compute_paths_reference
from shoulder_pin.paths.reference import wrapping as W

QUADRANTS = ("all", "+x", "-x", "+y", "-y", "+z", "-z", "x", "Y")
METHODS = {"opensim": K.OPENSIM, "iterated": K.ITERATED, "geodesic": K.GEODESIC}
TOL = 1e-12
EPS = np.finfo(float).eps


# --------------------------------------------------------------------------------------- segments
def _dirs(rng, n):
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _with_zeros(rng, x):
    """``x`` with one coordinate per row set to exactly +0.0 or -0.0 (OpenSim's DSIGN of 0 is +1)."""
    i = rng.integers(0, 3, len(x))
    x[np.arange(len(x)), i] = np.where(rng.uniform(size=len(x)) < 0.5, 0.0, -0.0)
    return x


def sphere_segments(rng, r, k):
    """Named sets of ``k`` segments ``(p, s)`` around a sphere of radius ``r``."""
    sets = {}
    sets["outside"] = tuple(_dirs(rng, k) * r * rng.uniform(1.0, 4.0, (k, 1)) for _ in range(2))
    p = _dirs(rng, k) * r * rng.uniform(1.01, 3.0, (k, 1))
    sets["crossing"] = (p, -p * rng.uniform(0.5, 2.0, (k, 1)) + rng.normal(0, 0.3 * r, (k, 3)))
    p, s = _dirs(rng, k) * r * rng.uniform(0.0, 1.0, (k, 1)), _dirs(rng, k) * r * rng.uniform(0.3, 3.0, (k, 1))
    h = k // 2
    sets["inside"] = (np.concatenate([p[:h], s[h:]]), np.concatenate([s[:h], p[h:]]))
    c, u = rng.normal(0, 0.7 * r, (k, 3)), _dirs(rng, k)
    sets["long"] = (c - u * rng.uniform(0.2, 3.0, (k, 1)), c + u * rng.uniform(0.2, 3.0, (k, 1)))  # metres
    sets["zeros"] = (_with_zeros(rng, _dirs(rng, k) * r * rng.uniform(1.05, 3.0, (k, 1))),
                     _with_zeros(rng, -_dirs(rng, k) * r * rng.uniform(1.05, 3.0, (k, 1))))
    sets["rounded"] = (np.round(_dirs(rng, k) * 3 * r, 2), np.round(-_dirs(rng, k) * 3 * r, 2))
    p = _dirs(rng, k) * r * rng.uniform(1.0, 3.0, (k, 1))
    sets["coincident"] = (p, p.copy())
    # --- ill-posed for the plain reference (see the module docstring)
    p = _dirs(rng, k) * r * rng.uniform(1.1, 3.0, (k, 1))
    m = k // 3  # a third along a coordinate axis
    p[:m] = 0.0
    p[np.arange(m), rng.integers(0, 3, m)] = rng.choice([-1.0, 1.0], m) * r * rng.uniform(1.1, 3.0, m)
    sets["centre"] = (p, -p * rng.uniform(0.4, 2.5, (k, 1)))  # |hp| ~ 1e-17: the fallback plane
    u, w = _dirs(rng, k), _dirs(rng, k)
    w -= (w * u).sum(1, keepdims=True) * u
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    c = w * r * (1.0 + rng.normal(0, 1e-6, (k, 1)))
    sets["tangent"] = (c - u * rng.uniform(0.02, 0.1, (k, 1)), c + u * rng.uniform(0.02, 0.1, (k, 1)))
    return sets


def cylinder_segments(rng, r, length, k):
    """Named sets of ``k`` segments ``(p, s)`` around a cylinder (axis z, ``length`` along z)."""

    def around(lo, hi, zs):
        phi, rho = rng.uniform(0, 2 * np.pi, k), r * rng.uniform(lo, hi, k)
        return np.stack([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(-zs, zs, k)], 1)

    flip = np.array([-1.0, -1.0, 1.0])
    sets = {"outside": (around(1.0, 4.0, length), around(1.0, 4.0, length))}
    p = around(1.01, 3.0, length)
    sets["crossing"] = (p, p * flip * rng.uniform(0.5, 2.0, (k, 1)) + rng.normal(0, 0.3 * r, (k, 3)))
    p, s = around(0.0, 1.0, length), around(0.5, 3.0, length)
    h = k // 2
    sets["inside"] = (np.concatenate([p[:h], s[h:]]), np.concatenate([s[:h], p[h:]]))
    p = around(1.01, 3.0, length)
    s = p.copy()
    s[:, 2] = rng.uniform(-length, length, k)
    h = k // 2  # half nearly parallel, across OpenSim's 2e-13 threshold
    s[:h, :2] += rng.normal(0, 1e-8, (h, 2)) * rng.choice([1e-3, 1.0, 30.0], (h, 1))
    sets["parallel"] = (p, s)
    sets["off the ends"] = (around(1.05, 3.0, 4 * length), around(1.05, 3.0, 4 * length))
    c, u = rng.normal(0, 0.7 * r, (k, 3)), _dirs(rng, k)
    sets["long"] = (c - u * rng.uniform(0.2, 3.0, (k, 1)), c + u * rng.uniform(0.2, 3.0, (k, 1)))
    sets["zeros"] = (_with_zeros(rng, around(1.05, 3.0, length)), _with_zeros(rng, around(1.05, 3.0, length)))
    p = np.round(around(1.5, 3.0, length), 3)
    sets["rounded"] = (p, np.round(p * np.array([-1.0, 1.0, 1.0]) + rng.normal(0, r, (k, 3)), 3))
    p = around(1.0, 3.0, length)
    sets["coincident"] = (p, p.copy())
    # --- ill-posed for the plain reference: mirror-symmetric tangent candidates
    p = around(1.1, 3.0, length)
    s = p * flip * rng.uniform(0.4, 2.5, (k, 1))
    s[:, 2] = rng.uniform(-length, length, k)
    sets["axis"] = (p, s)
    return sets


ILL_POSED = {"sphere": ("centre", "tangent"), "cylinder": ("axis",)}


# ------------------------------------------------------------------------------- kernel / reference
def kernel(kind, P, S, r, length, axis, sign, method=None):
    """Codes ``(n,)`` and ``out`` rows ``(n, 8)`` of the kernel, one call per segment."""
    n = len(P)
    codes, out = np.empty(n, np.int64), np.full((n, 8), np.nan)
    r, length = np.broadcast_to(r, (n,)), np.broadcast_to(length, (n,))
    for i in range(n):
        if kind == "sphere":
            codes[i] = K.sphere_wrap(P[i], S[i], r[i], axis, sign, out[i])
        else:
            codes[i] = K.cylinder_wrap(P[i], S[i], r[i], length[i], axis, sign, METHODS[method], out[i])
    assert np.isfinite(out).all(), "the kernel wrote a non-finite value"
    return codes, out


def reference(kind, P, S, r, length, axis, sign, method=None):
    """The reference's codes and its results laid out as the kernel's ``out``."""
    if kind == "sphere":
        res = W._sphere_core(P, S, r, axis, sign, "straight")
        last = res.get("far", np.zeros(len(P), bool)).astype(float)
    else:
        res = W._cylinder_core(P, S, r, length, axis, sign, "straight", method)
        last = res["sweep"]
    return res["code"].astype(np.int64), np.column_stack([res["t1"], res["t2"], res["arc"], last])


def assert_match(what, P, S, ref, ker, atol=TOL, rtol=0.0, columns=slice(None)):
    """Codes equal; ``out`` columns within ``max(atol, rtol |value|)``. Returns the max differences."""
    (rc, ro), (kc, ko) = ref, ker
    bad = np.flatnonzero(rc != kc)
    assert bad.size == 0, (f"{what}: code {kc[bad[0]]} != reference {rc[bad[0]]} for p={P[bad[0]].tolist()}, "
                           f"s={S[bad[0]].tolist()} ({bad.size} rows)")
    err = np.abs(ko - ro)[:, columns]
    tol = np.maximum(atol, rtol * np.maximum(np.abs(ko), np.abs(ro))[:, columns])
    i, j = np.unravel_index(np.argmax(err / tol), err.shape)
    assert err[i, j] <= tol[i, j], (f"{what}: out column {j} differs by {err[i, j]:.3e} > {tol[i, j]:.1e} "
                                    f"for p={P[i].tolist()}, s={S[i].tolist()}")
    return {"t": float(err[:, :6].max(initial=0.0)), "arc": float(err[:, 6:7].max(initial=0.0)),
            "last": float(err[:, 7:].max(initial=0.0))}


def _obstacles(model, kind):
    obs = [o for o in model.obstacles.values() if o.kind == kind]
    assert obs, f"the model has no {kind} obstacle"
    return obs


def _segments(kind, obstacle, rng, k):
    if kind == "sphere":
        return sphere_segments(rng, obstacle.radius, k)
    return cylinder_segments(rng, obstacle.radius, obstacle.length, k)


CASES = [("sphere", None)] + [("cylinder", m) for m in METHODS]
CASE_IDS = ["sphere"] + [f"cylinder-{m}" for m in METHODS]


def _numpy_sums_like_kernels() -> bool:
    """True when numpy forms row sums in the kernels' order (then ties break alike, bit for bit)."""
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 1000, 3))
    p = a * b
    return (np.array_equal(np.einsum("ij,ij->i", a, b), (p[:, 0] + p[:, 2]) + p[:, 1])
            and np.array_equal(np.linalg.norm(a, axis=1), np.sqrt((a[:, 0] ** 2 + a[:, 1] ** 2) + a[:, 2] ** 2)))


class _LibmNumpy:
    """numpy, except ``arcsin``, ``arccos`` and ``arctan2``, which are the C library's (as numba's)."""

    @staticmethod
    def _each(f, *xs):
        xs = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in xs))
        flat = [x.ravel().tolist() for x in xs]
        return np.array([f(*v) for v in zip(*flat)], dtype=float).reshape(xs[0].shape)

    def arcsin(self, x):
        return self._each(math.asin, x)

    def arccos(self, x):
        return self._each(math.acos, x)

    def arctan2(self, y, x):
        return self._each(math.atan2, y, x)

    def __getattr__(self, name):
        return getattr(np, name)


# ------------------------------------------------------------------------------------------ tests
def test_constants():
    assert (K.OPENSIM, K.ITERATED, K.GEODESIC) == (0, 1, 2)
    assert (W.NO_WRAP, W.INSIDE, W.WRAPPED, W.MANDATORY) == (0, 1, 2, 3)


@pytest.mark.parametrize(("kind", "method"), CASES, ids=CASE_IDS)
def test_random_segments_match_reference(model, kind, method):
    rng = np.random.default_rng(20240611)
    worst = {}
    for ob in _obstacles(model, kind):
        for quadrant in QUADRANTS:
            axis, sign = W._parse_quadrant(quadrant)
            for name, (P, S) in _segments(kind, ob, rng, 120).items():
                if name in ILL_POSED[kind]:
                    continue
                args = (kind, P, S, ob.radius, getattr(ob, "length", 0.0), axis, sign, method)
                rtol = 1e-11 if method == "iterated" else 0.0  # runaway iterates: see the module docstring
                d = assert_match(f"{ob.name} {quadrant} {name}", P, S, reference(*args), kernel(*args), rtol=rtol)
                for q, v in d.items():
                    worst[q] = max(worst.get(q, 0.0), v)
    print(f"{kind} {method or ''}: max |kernel - reference| {worst}")


def test_ill_posed_segments_match_reference_where_defined(model):
    """Ties and nearly tangent segments against the plain reference: what it defines, to its floor."""
    rng = np.random.default_rng(7)
    for ob in _obstacles(model, "sphere"):
        r = ob.radius
        for quadrant in QUADRANTS:
            axis, sign = W._parse_quadrant(quadrant)
            sets = sphere_segments(rng, r, 200)
            # nearly tangent: t1, t2 to 1e-12; the arc to what 64 ulp of its cosine move it by
            P, S = sets["tangent"]
            ref = reference("sphere", P, S, r, 0.0, axis, sign)
            ker = kernel("sphere", P, S, r, 0.0, axis, sign)
            assert_match(f"{ob.name} {quadrant} tangent", P, S, ref, ker, columns=[0, 1, 2, 3, 4, 5, 7])
            th = np.abs(ref[1][:, 6]) / r
            dc = 64 * EPS
            move = np.maximum(np.abs(np.arccos(np.clip(np.cos(th) - dc, -1, 1)) - th),
                              np.abs(np.arccos(np.clip(np.cos(th) + dc, -1, 1)) - th))
            assert np.all(np.abs(ker[1][:, 6] - ref[1][:, 6]) <= TOL + r * move)
            # through the centre: codes always; without a quadrant the arc, and t1, t2 up to the mirror
            # image in the fallback plane (the tie the reference breaks by its last bit)
            P, S = sets["centre"]
            ref = reference("sphere", P, S, r, 0.0, axis, sign)
            ker = kernel("sphere", P, S, r, 0.0, axis, sign)
            assert np.array_equal(ref[0], ker[0])
            if sign == 0:
                assert np.all(np.abs(ker[1][:, 6:] - ref[1][:, 6:]) <= TOL)
                u = (P - S) / np.linalg.norm(P - S, axis=1, keepdims=True)
                for c in (slice(0, 3), slice(3, 6)):
                    t, kt = ref[1][:, c], ker[1][:, c]
                    mirror = 2.0 * (t * u).sum(1, keepdims=True) * u - t
                    ok = (np.abs(kt - t).max(1) <= TOL) | (np.abs(kt - mirror).max(1) <= TOL)
                    assert ok.all()
    for ob in _obstacles(model, "cylinder"):
        P, S = cylinder_segments(rng, ob.radius, ob.length, 300)["axis"]
        for method in METHODS:  # without a quadrant the tie is decided before any arc-function: exact
            args = ("cylinder", P, S, ob.radius, ob.length, 0, 0, method)
            assert_match(f"{ob.name} all axis {method}", P, S, reference(*args), kernel(*args))


@pytest.mark.skipif(not _numpy_sums_like_kernels(), reason="numpy's row sums are not formed in the kernels' "
                    "order on this machine, so exact ties need not break alike")
@pytest.mark.parametrize(("kind", "method"), CASES, ids=CASE_IDS)
def test_every_segment_matches_reference_with_c_library_functions(model, kind, method, monkeypatch):
    """With the C library's arcsin/arccos/arctan2 in the reference, every segment agrees (ties included)."""
    monkeypatch.setattr(W, "np", _LibmNumpy())
    rng = np.random.default_rng(99)
    for ob in _obstacles(model, kind):
        for quadrant in QUADRANTS[:7]:
            axis, sign = W._parse_quadrant(quadrant)
            for name, (P, S) in _segments(kind, ob, rng, 40).items():
                args = (kind, P, S, ob.radius, getattr(ob, "length", 0.0), axis, sign, method)
                assert_match(f"{ob.name} {quadrant} {name} (C library functions)", P, S, reference(*args),
                             kernel(*args))


@pytest.fixture(scope="module")
def library_segments(model):
    """The (key, P, S, dims) of every sphere / cylinder wrap the numpy path stage computes."""
    calls = []
    original = PATHS._wrap_rows

    def record(key, P, S, dims):
        if key[0] in ("sphere", "cylinder"):
            calls.append((key, P.copy(), S.copy(), dims.copy()))
        return original(key, P, S, dims)

    postures = trajectory(model, 30) + [model.rhythm_posture(e, p) for e in (0.0, 45.0, 90.0, 150.0)
                                        for p in (-20.0, 40.0, 100.0)]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(PATHS, "_wrap_rows", record)
        for posture in postures:
            compute_paths_reference(model, posture)  # the numpy reference calls _wrap_rows
    kinds = {key[0] for key, *_ in calls}
    assert kinds == {"sphere", "cylinder"}, f"recorded wraps over {kinds} only"
    return calls


def test_library_segments_match_reference(library_segments):
    worst, counts = {}, {}
    for (kind, axis, sign, used), P, S, dims in library_segments:
        for method in ((None,) if kind == "sphere" else tuple(METHODS)):
            args = (kind, P, S, dims[:, 0], dims[:, 1], axis, sign, method)
            ref = reference(*args)
            d = assert_match(f"{kind} {axis} {sign} {method} (used: {used})", P, S, ref, kernel(*args))
            label = kind if method is None else f"cylinder-{method}"
            for q, v in d.items():
                worst[(label, q)] = max(worst.get((label, q), 0.0), v)
            for c in ref[0].tolist():
                counts[(label, c)] = counts.get((label, c), 0) + 1
    print("library segments, codes:", counts)
    print("library segments, max |kernel - reference|:", worst)


def test_no_wrap_leaves_the_segment():
    out = np.full(8, 7.0)
    p, s = np.array([0.05, 0.0, 0.01]), np.array([0.06, 0.01, -0.02])
    assert K.sphere_wrap(p, s, 0.02, 0, 0, out) == W.NO_WRAP
    assert np.array_equal(out, np.r_[p, s, 0.0, 0.0])
    out[:] = 7.0
    assert K.cylinder_wrap(p, s, 0.02, 0.1, 1, 1, K.ITERATED, out) == W.NO_WRAP  # both on "+y", no cut
    assert np.array_equal(out, np.r_[p, s, 0.0, 0.0])
    out[:] = 7.0
    assert K.cylinder_wrap(np.array([0.01, 0.0, 0.0]), s, 0.02, 0.1, 0, 0, K.OPENSIM, out) == W.INSIDE
    assert np.array_equal(out, np.r_[[0.01, 0.0, 0.0], s, 0.0, 0.0])
    # with both points off the active side ("-y") OpenSim always wraps
    assert K.cylinder_wrap(p, s, 0.02, 0.1, 1, -1, K.ITERATED, out) == W.MANDATORY - 1 == W.WRAPPED

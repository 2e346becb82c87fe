"""Vector–Jacobian products of the compiled wraps (shoulder_pin.kernels.wrap_jacobian and
``ellipsoid_wrap_vjp``), the building blocks of the two-wrap paths' reverse pass.

For random segments over each obstacle and random cotangents ``(t1b, t2b, arcb)`` the product
``d(t1b . t1 + t2b . t2 + arcb arc)/d(p, s)`` is compared with central differences of the wrap itself.
The wraps have branch switches and, for OpenSim's iterated cylinder, jumps (its 0.1 deg test flipping,
its floor-counted step number changing), so a row counts as smooth only where the differences with
both ``STEPS`` agree to ``SMOOTH``; the products must then match to ``TOL`` (relative to 1 + the
gradient's size). Round-off of a 1e-7 m step on unit-size gradients is ~1e-9, truncation ~1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

from shoulder_pin.kernels import wrap_sphere_cylinder as SC
from shoulder_pin.kernels.wrap_ellipsoid import HYBRID, MIDPOINT, ellipsoid_wrap
from shoulder_pin.kernels.wrap_ellipsoid_gradient import ellipsoid_wrap_vjp
from shoulder_pin.kernels.wrap_jacobian import (
    cylinder_wrap_jacobian,
    jacobian_vjp,
    sphere_wrap_vjp,
)
from shoulder_pin.paths.reference.wrapping import MANDATORY, WRAPPED

STEPS = (1e-6, 1e-7)  # [m]
SMOOTH = 1e-6  # the two differences agree: no jump or kink within the step
TOL = 2e-6  # [m/m] product vs differences, relative to 1 + |gradient|
N_SEGMENTS = 250


def _sphere(x, args):
    out = np.zeros(8)
    return SC.sphere_wrap(x[:3], x[3:], *args, out), out[:7]


def _cylinder(x, args):
    out = np.zeros(8)
    return SC.cylinder_wrap(x[:3], x[3:], *args, out), out[:7]


def _ellipsoid(x, args):
    out = np.zeros(7)
    return ellipsoid_wrap(x[:3], x[3:], *args, out), out


def _vjp(kind, x, args, t1b, t2b, arcb):
    grad = np.zeros(7)
    if kind == "sphere":
        sphere_wrap_vjp(x[:3], x[3:], *args, t1b, t2b, arcb, grad)
    elif kind == "cylinder":  # the Jacobian the path kernel records with the wrap, then its product
        jac = np.zeros(43)
        cylinder_wrap_jacobian(x[:3], x[3:], *args, np.zeros(8), jac)
        jacobian_vjp(jac, t1b, t2b, arcb, grad)
    else:
        ellipsoid_wrap_vjp(x[:3], x[3:], *args, np.zeros(7), grad, t1b, t2b, arcb)
    return grad


FORWARD = {"sphere": _sphere, "cylinder": _cylinder, "ellipsoid": _ellipsoid}
CASES = [  # kind, wrap arguments after (p, s), scale of the random end points [m]
    ("sphere", (0.0245, 0, 0), 0.05),
    ("sphere", (0.0245, 1, -1), 0.05),
    ("cylinder", (0.0126, 0.086, 0, 0, SC.ITERATED), 0.04),
    ("cylinder", (0.0197, 0.101, 1, -1, SC.ITERATED), 0.05),
    ("cylinder", (0.0076, 0.050, 1, -1, SC.OPENSIM), 0.03),
    ("cylinder", (0.0197, 0.101, 1, -1, SC.GEODESIC), 0.05),
    ("ellipsoid", (np.array([0.0298, 0.0234, 0.0302]), 0, 0, HYBRID), 0.06),
    ("ellipsoid", (np.array([0.0741, 0.1700, 0.0705]), 0, 0, HYBRID), 0.3),
    ("ellipsoid", (np.array([0.03, 0.02, 0.04]), 1, -1, MIDPOINT), 0.07),
]


@pytest.mark.parametrize(("kind", "args", "scale"), CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_product_equals_finite_differences(kind, args, scale):
    rng = np.random.default_rng(20261213)
    forward = FORWARD[kind]
    errors, n_kinks = [], 0
    for _ in range(N_SEGMENTS):
        p = rng.normal(size=3) * scale
        x = np.concatenate([p, -p + rng.normal(size=3) * 0.7 * scale])  # mostly across the obstacle
        code, _out = forward(x, args)
        if code not in (MANDATORY, WRAPPED):
            continue
        t1b, t2b, arcb = rng.normal(size=3), rng.normal(size=3), float(rng.normal())
        grad = _vjp(kind, x, args, t1b, t2b, arcb)
        if grad[6] != 1.0:
            assert not np.any(grad[:6])
            continue

        def objective(y, t1b=t1b, t2b=t2b, arcb=arcb):
            c, o = forward(y, args)
            return t1b @ o[:3] + t2b @ o[3:6] + arcb * o[6], c

        fds = []
        for h in STEPS:
            fd = np.zeros(6)
            for k in range(6):
                e = np.zeros(6)
                e[k] = h
                (jp, cp), (jm, cm) = objective(x + e), objective(x - e)
                fd[k] = (jp - jm) / (2 * h) if cp == cm == code else np.nan
            fds.append(fd)
        scale_g = 1.0 + np.abs(fds[-1]).max()
        if not np.all(np.isfinite(fds)) or np.abs(fds[0] - fds[1]).max() > SMOOTH * scale_g:
            n_kinks += 1
            continue
        errors.append(np.abs(fds[-1] - grad[:6]).max() / scale_g)
    errors = np.array(errors)
    assert len(errors) >= 25, (len(errors), n_kinks)
    assert errors.max() <= TOL, (errors.max(), np.median(errors))
    assert np.median(errors) <= 1e-8


def test_sphere_product_against_the_closed_form_arc():
    """p and s symmetric in the sphere's xy plane, the segment below the centre: each tangent point lies
    at beta = acos(r / |p|) from its end point's direction, so the arc is r (gamma - 2 beta) with gamma
    the angle between p and s. Moving both ends along y together: d(arc)/dy of that closed form."""
    r, x0 = 0.02, 0.05

    def arc(y):
        p, s = np.array([-x0, y, 0.0]), np.array([x0, y, 0.0])
        beta = np.arccos(r / np.linalg.norm(p))
        gamma = np.arccos(p @ s / (p @ p))
        return r * (gamma - 2 * beta)

    y = -0.01
    grad = np.zeros(7)
    sphere_wrap_vjp(np.array([-x0, y, 0.0]), np.array([x0, y, 0.0]), r, 0, 0, np.zeros(3), np.zeros(3), 1.0, grad)
    assert grad[6] == 1.0
    _code, out = _sphere(np.array([-x0, y, 0.0, x0, y, 0.0]), (r, 0, 0))
    assert out[6] == pytest.approx(arc(y), rel=1e-12)
    h = 1e-6
    slope = (arc(y + h) - arc(y - h)) / (2 * h)
    assert grad[1] + grad[4] == pytest.approx(slope, rel=1e-7)
    assert grad[0] == pytest.approx(-grad[3], abs=1e-12)  # mirror symmetry: x components opposite


def test_fused_forms_equal_the_wraps_and_their_products():
    """The forms the path kernel uses (the wrap and its derivative data in one pass): the cylinder's
    Jacobian (cylinder_wrap_jacobian) and the ellipsoid's record (ellipsoid_wrap_record) give the wraps'
    outputs to the bit; the ellipsoid's recorded product equals its stand-alone product to the bit (the
    cylinder's product is the one test_product_equals_finite_differences checks)."""
    from shoulder_pin.kernels.wrap_ellipsoid import _FAN
    from shoulder_pin.kernels.wrap_ellipsoid_gradient import (
        RECORD,
        ellipsoid_wrap_record,
        ellipsoid_wrap_vjp_recorded,
    )
    rng = np.random.default_rng(5)
    n_cyl = n_ell = 0
    for kind, args, scale in CASES:
        if kind == "sphere":
            continue
        for _ in range(60):
            p = rng.normal(size=3) * scale
            x = np.concatenate([p, -p + rng.normal(size=3) * 0.7 * scale])
            code, ref = FORWARD[kind](x, args)
            t1b, t2b, arcb = rng.normal(size=3), rng.normal(size=3), float(rng.normal())
            g = np.zeros(7)
            if kind == "cylinder":
                out, jac = np.zeros(8), np.zeros(43)
                assert cylinder_wrap_jacobian(x[:3], x[3:], *args, out, jac) == code
                np.testing.assert_array_equal(out[:7], ref)
                n_cyl += jac[42] == 1.0
            else:
                out, record, fan = np.zeros(7), np.zeros(RECORD), np.zeros((4, _FAN - 2))
                assert ellipsoid_wrap_record(x[:3], x[3:], *args, out, record, fan) == code
                np.testing.assert_array_equal(out, ref)
                ellipsoid_wrap_vjp_recorded(x[:3], x[3:], *args, record, fan, np.zeros(7), g, t1b, t2b, arcb)
                np.testing.assert_array_equal(g, _vjp(kind, x, args, t1b, t2b, arcb))
                n_ell += record[RECORD - 1] == 1.0
    assert n_cyl >= 50 and n_ell >= 50, (n_cyl, n_ell)

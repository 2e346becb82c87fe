"""Compare shoulder_pin.paths.reference.wrapping with OpenSim 4.6's GeometryPath lengths.

Builds tiny OpenSim models: two bodies on free joints carry the path points ``p`` and ``s`` (so
points move by setting coordinates, without rebuilding), a one-wrap-object path (a ``PathSpring``'s
``GeometryPath``) and the obstacle fixed to ground at the origin, so ground = obstacle frame.
For random obstacle sizes and quadrants, and for the 10 obstacles of the Seth 2019 thoracoscapular
model, it prints median / 95th percentile / max of ``|L_ours - L_opensim|`` per obstacle type.

Run:  PYTHONPATH=/work/main /work/venv/bin/python tools/wrap_opensim_check.py [--n 400] [--seed 1]
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from shoulder_pin.paths.reference import wrapping as W  # noqa: E402

REFERENCE = pathlib.Path("/work/shared/reference/seth2019-thoracoscapular/tables/wrap_objects.csv")


class OpenSimPath:
    """One obstacle at the ground origin and a two-point path whose points ride on free bodies."""

    def __init__(self, kind: str, dims, quadrant: str = "all", method: str = "hybrid",
                 visualization: bool = True, extra_wrap: bool = False):
        import opensim as osim

        osim.Logger.removeFileSink()  # do not leave opensim.log in the working directory
        self.osim = osim
        m = osim.Model()
        ground = m.getGround()
        bodies = []
        for name in ("A", "B"):
            b = osim.Body(name, 1.0, osim.Vec3(0), osim.Inertia(1e-3))
            m.addBody(b)
            m.addJoint(osim.FreeJoint("j" + name, ground, b))
            bodies.append(b)
        if kind == "sphere":
            w = osim.WrapSphere()
            w.set_radius(float(dims))
        elif kind == "cylinder":
            w = osim.WrapCylinder()
            w.set_radius(float(dims[0]))
            w.set_length(float(dims[1]))
        elif kind == "ellipsoid":
            w = osim.WrapEllipsoid()
            w.set_dimensions(osim.Vec3(*map(float, dims)))
        else:
            raise ValueError(kind)
        w.setName("W")
        w.set_quadrant(quadrant)
        m.updGround().addWrapObject(w)
        spring = osim.PathSpring("path", 1.0, 1.0, 0.0)
        gp = spring.updGeometryPath()
        gp.appendNewPathPoint("p", bodies[0], osim.Vec3(0))
        gp.appendNewPathPoint("s", bodies[1], osim.Vec3(0))
        m.addForce(spring)
        gp.addPathWrap(w)
        gp.updWrapSet().get(0).setMethod(getattr(osim.PathWrap, method))
        if extra_wrap:
            # A second, never-touched wrap object: OpenSim then treats the path as multi-wrap
            # (WrapResult::singleWrap false) and iterates cylinder tangent points.
            far = osim.WrapSphere()
            far.setName("far_away")
            far.set_radius(1e-3)
            far.set_translation(osim.Vec3(10.0, 10.0, 10.0))
            m.updGround().addWrapObject(far)
            gp.addPathWrap(far)
            gp.updWrapSet().get(1).setName("pathwrap_far")
        if not visualization:
            m.updDisplayHints().disableVisualization()
        self.state = m.initSystem()
        self.model, self.spring = m, spring
        cs = m.getCoordinateSet()
        self.coords = [cs.get(f"jA_coord_{i}") for i in (3, 4, 5)] + [cs.get(f"jB_coord_{i}") for i in (3, 4, 5)]

    def lengths(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        """OpenSim path length for each row of ``p``, ``s`` ((n, 3), metres)."""
        out = np.empty(len(p))
        gp = self.spring.getGeometryPath()
        for k in range(len(p)):
            for c, v in zip(self.coords, np.concatenate([p[k], s[k]])):
                c.setValue(self.state, float(v), False)
            self.model.realizePosition(self.state)
            out[k] = gp.getLength(self.state)
        return out


def ours(kind, dims, quadrant, p, s, method="hybrid"):
    if kind == "sphere":
        b = W.wrap_sphere(p, s, dims, quadrant)
    elif kind == "cylinder":
        b = W.wrap_cylinder(p, s, dims[0], dims[1], quadrant, method=method)
    else:
        b = W.wrap_ellipsoid(p, s, dims, quadrant, method)
    return b.total_length(p, s), b.wrapped


def _surface_point(kind, dims, d):
    """Point on the obstacle surface roughly in unit direction(s) ``d`` ((m, 3))."""
    if kind == "sphere":
        return d * float(dims)
    if kind == "cylinder":
        r, L = dims
        rho = np.hypot(d[:, 0], d[:, 1])[:, None]
        out = d[:, :2] / rho * r
        return np.concatenate([out, (d[:, 2:] * 0.5 * L)], axis=1)
    a = np.asarray(dims, float)
    return d / np.sqrt(((d / a) ** 2).sum(axis=1, keepdims=True))


def _outward(kind, dims, x):
    if kind == "sphere":
        return x / np.linalg.norm(x, axis=1, keepdims=True)
    if kind == "cylinder":
        n = x.copy()
        n[:, 2] = 0
        return n / np.linalg.norm(n, axis=1, keepdims=True)
    g = x / np.asarray(dims, float) ** 2
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def sample_pairs(kind, dims, n, rng, gap=(0.005, 0.06), spread=1.0, angle=None):
    """Random p, s a few cm (``gap``) off the surface.

    By default ``s`` lies roughly across the obstacle from ``p`` (large wraps); with
    ``angle=(lo, hi)`` [deg] the direction of ``s`` is that of ``p`` turned by a random angle in
    that range (moderate, shoulder-like wraps).
    """
    d1 = rng.normal(size=(n, 3))
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    if angle is None:
        d2 = -d1 + spread * rng.normal(size=(n, 3))
    else:
        perp = np.cross(d1, rng.normal(size=(n, 3)))
        perp /= np.linalg.norm(perp, axis=1, keepdims=True)
        ang = np.radians(rng.uniform(*angle, size=(n, 1)))
        d2 = np.cos(ang) * d1 + np.sin(ang) * perp
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    if kind == "cylinder":
        d1[:, 2] = rng.uniform(-0.9, 0.9, n)
        d2[:, 2] = rng.uniform(-0.9, 0.9, n)
    x1, x2 = _surface_point(kind, dims, d1), _surface_point(kind, dims, d2)
    p = x1 + rng.uniform(*gap, size=(n, 1)) * _outward(kind, dims, x1)
    s = x2 + rng.uniform(*gap, size=(n, 1)) * _outward(kind, dims, x2)
    return p, s


def summarize(label, diff, wrapped_ours, wrapped_osim):
    """Print |L_ours - L_osim| statistics over the segments that either side wraps."""
    both = wrapped_ours | wrapped_osim
    d = np.abs(diff[both])
    nan = int(np.isnan(d).sum())
    d = d[~np.isnan(d)]
    mism = int(np.sum(wrapped_ours != wrapped_osim))
    if len(d) == 0:
        print(f"{label:<50s} wrapped=0")
        return
    print(f"{label:<50s} wrapped={len(d) + nan:4d}/{len(diff):4d} "
          f"median={np.median(d):8.1e} p95={np.percentile(d, 95):8.1e} max={d.max():8.1e} m "
          f">0.1mm={int((d > 1e-4).sum()):3d} >0.5mm={int((d > 5e-4).sum()):3d} "
          f"osim-NaN={nan} decision-mismatch={mism}")


def compare(kind, dims, quadrant, n, rng, method="hybrid", label=None, gap=(0.005, 0.06),
            angle=None, extra_wrap=False, split_mirrored=False):
    """Sample, evaluate OpenSim and ours, print a summary line; return (p, s, L_osim, L_ours)."""
    p, s = sample_pairs(kind, dims, n, rng, gap=gap, angle=angle)
    osim_method = method if kind == "ellipsoid" and method in ("hybrid", "midpoint") else "hybrid"
    osp = OpenSimPath(kind, dims, quadrant, osim_method, True, extra_wrap)
    Lo = osp.lengths(p, s)
    Lm, wr = ours(kind, dims, quadrant, p, s, method)
    straight = np.linalg.norm(p - s, axis=1)
    wo = ~(np.abs(Lo - straight) <= 1e-12)  # NaN counts as wrapped (OpenSim failed inside a wrap)
    wm = wr & (np.abs(Lm - straight) > 1e-12)
    label = label or f"{kind} {dims} q={quadrant} {method}"
    if split_mirrored and quadrant != "all":
        from shoulder_pin.paths.reference.wrap_ellipsoid import ellipsoid_core

        ax, sg = W._parse_quadrant(quadrant)
        mir = ellipsoid_core(p, s, np.asarray(dims, float), ax, sg, method, "straight", True)["mirrored"]
        summarize(label + " c1 kept", (Lm - Lo)[~mir], wm[~mir], wo[~mir])
        if mir.any():
            summarize(label + " c1 mirrored", (Lm - Lo)[mir], wm[mir], wo[mir])
    else:
        summarize(label, Lm - Lo, wm, wo)
    return p, s, Lo, Lm


def reference_obstacles():
    rows = list(csv.DictReader(open(REFERENCE)))
    out = []
    for r in rows:
        kind = r["type"].replace("Wrap", "").lower()
        if kind == "sphere":
            dims = float(r["radius_m"])
        elif kind == "cylinder":
            dims = (float(r["radius_m"]), float(r["length_m"]))
        else:
            dims = tuple(float(x) for x in r["dimensions_m"].split())
        out.append((r["name"], kind, dims, r["quadrant"]))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="segments per line")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    n = args.n
    quads = ["all", "+x", "-x", "+y", "-y", "+z", "-z"]
    print("== A. random sizes and quadrants; s roughly across the obstacle from p (large wraps) ==")
    for q in quads:
        compare("sphere", float(rng.uniform(0.01, 0.05)), q, n, rng)
    for q in quads:
        dims = (float(rng.uniform(0.005, 0.03)), float(rng.uniform(0.05, 0.2)))
        lab = f"cylinder {dims[0]:.3f},{dims[1]:.3f} q={q:>3s}"
        compare("cylinder", dims, q, n, rng, method="opensim", label=lab + " opensim vs 1-wrap path")
        compare("cylinder", dims, q, n, rng, method="geodesic", extra_wrap=True,
                label=lab + " geodesic vs 2-wrap path")
    for q in quads:
        for method in ("hybrid", "midpoint"):
            dims = tuple(float(x) for x in rng.uniform(0.02, 0.17, 3))
            compare("ellipsoid", dims, q, n, rng, method=method, split_mirrored=True,
                    label=f"ellipsoid ({dims[0]:.3f},{dims[1]:.3f},{dims[2]:.3f}) q={q:>3s} {method}")
    print("== B. Seth 2019 thoracoscapular obstacles; shoulder-like geometry (p, s 0.5-5 cm off the")
    print("   surface, 20-120 deg apart seen from the centre) ==")
    geo = dict(gap=(0.005, 0.05), angle=(20.0, 120.0))
    for name, kind, dims, q in reference_obstacles():
        lab = f"{name} ({kind}, q={q})"
        if kind == "sphere":
            compare(kind, dims, q, n, rng, label=lab, **geo)
        elif kind == "cylinder":
            compare(kind, dims, q, n, rng, method="opensim", label=lab + " opensim vs 1-wrap", **geo)
            compare(kind, dims, q, n, rng, method="geodesic", extra_wrap=True, label=lab + " geodesic vs 2-wrap",
                    **geo)
        else:
            for method in ("hybrid", "midpoint", "geodesic"):
                tag = "geodesic vs osim hybrid" if method == "geodesic" else method
                compare(kind, dims, q, n, rng, method=method, label=f"{lab} {tag}", **geo)


if __name__ == "__main__":
    main()

"""Primitive triangle meshes, pure numpy: cylinders, capsules, ellipsoids, cones, arrows, tubes, plates.

Every function takes positions [m] in one frame and returns a :class:`~shoulder_pin.viz.meshes.TriMesh`
in that same frame, so shapes can be built in a body frame and posed by the body's transform.
"""

from __future__ import annotations

import numpy as np

from shoulder_pin.viz.meshes import TriMesh, merge_meshes

__all__ = [
    "arrow_mesh",
    "box_frame",
    "capsule_mesh",
    "cone_mesh",
    "cylinder_mesh",
    "ellipsoid_mesh",
    "orthonormal_frame",
    "plate_mesh",
    "ring_mesh",
    "sphere_mesh",
    "tube_mesh",
]


def orthonormal_frame(axis: np.ndarray, hint: np.ndarray | None = None) -> np.ndarray:
    """3×3 rotation whose third column is ``axis`` (normalized); the first column lies near ``hint``."""
    z = np.asarray(axis, dtype=float)
    n = np.linalg.norm(z)
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"axis must be a non-zero finite vector, got {axis}")
    z = z / n
    h = np.array([1.0, 0.0, 0.0]) if hint is None else np.asarray(hint, dtype=float)
    x = h - (h @ z) * z
    if np.linalg.norm(x) < 1e-9:
        h = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
        x = h - (h @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _grid_faces(rows: int, cols: int, closed: bool = True) -> np.ndarray:
    """Quads of a rows × cols vertex grid (columns wrap around when ``closed``), as triangles.

    Outward (counter-clockwise seen from outside) when the columns run counter-clockwise about an axis
    and the rows run *against* it (as the rings of :func:`ellipsoid_mesh`, from +z down); reverse the
    faces for rows that run along the axis.
    """
    faces = []
    last = cols if closed else cols - 1
    for i in range(rows - 1):
        for j in range(last):
            a, b = i * cols + j, i * cols + (j + 1) % cols
            c, d = a + cols, b + cols
            faces += [(a, c, b), (b, c, d)]
    return np.array(faces, dtype=np.int64).reshape(-1, 3)


def _fan_cap(centre_index: int, ring: np.ndarray, flip: bool) -> np.ndarray:
    nxt, centre = np.roll(ring, -1), np.full(len(ring), centre_index)
    return np.column_stack([centre, nxt, ring] if flip else [centre, ring, nxt])


def cylinder_mesh(a: np.ndarray, b: np.ndarray, radius: float, segments: int = 24, caps: bool = True) -> TriMesh:
    """Cylinder of ``radius`` [m] from point ``a`` to point ``b`` (closed by flat caps)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    R = orthonormal_frame(b - a)
    t = 2 * np.pi * np.arange(segments) / segments
    circle = radius * (np.cos(t)[:, None] * R[:, 0] + np.sin(t)[:, None] * R[:, 1])
    verts = np.concatenate([a + circle, b + circle])
    faces = [_grid_faces(2, segments)[:, ::-1]]
    if caps:
        verts = np.concatenate([verts, [a, b]])
        ring = np.arange(segments)
        faces += [_fan_cap(2 * segments, ring, True), _fan_cap(2 * segments + 1, ring + segments, False)]
    return TriMesh(verts, np.concatenate(faces))


def ellipsoid_mesh(centre: np.ndarray, radii: np.ndarray, rotation: np.ndarray | None = None,
                   segments: int = 24, rings: int = 12) -> TriMesh:
    """Ellipsoid with semi-axes ``radii`` [m] along the columns of ``rotation`` (identity: x, y, z)."""
    radii = np.asarray(radii, float)
    R = np.eye(3) if rotation is None else np.asarray(rotation, float)
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]  # poles added apart
    phi = 2 * np.pi * np.arange(segments) / segments
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    unit = np.stack([st * np.cos(phi), st * np.sin(phi), np.repeat(ct, segments, axis=1)], axis=-1).reshape(-1, 3)
    unit = np.concatenate([unit, [[0, 0, 1], [0, 0, -1]]])
    verts = np.asarray(centre, float) + (unit * radii) @ R.T
    n_ring = len(theta)
    faces = [_grid_faces(n_ring, segments)]
    top, bottom = n_ring * segments, n_ring * segments + 1
    faces.append(_fan_cap(top, np.arange(segments), False))
    faces.append(_fan_cap(bottom, np.arange(segments) + (n_ring - 1) * segments, True))
    return TriMesh(verts, np.concatenate(faces))


def sphere_mesh(centre: np.ndarray, radius: float, segments: int = 16, rings: int = 8) -> TriMesh:
    """Sphere of ``radius`` [m] at ``centre``."""
    return ellipsoid_mesh(centre, np.full(3, radius), None, segments, rings)


def capsule_mesh(a: np.ndarray, b: np.ndarray, radius: float, segments: int = 20) -> TriMesh:
    """Capsule (cylinder with hemispherical ends) of ``radius`` [m] whose axis runs from ``a`` to ``b``."""
    R = orthonormal_frame(np.asarray(b, float) - np.asarray(a, float))  # sphere poles on the axis
    ends = [ellipsoid_mesh(p, np.full(3, radius), R, segments, 8) for p in (a, b)]
    return merge_meshes([cylinder_mesh(a, b, radius, segments, caps=False)] + ends)


def cone_mesh(apex: np.ndarray, axis: np.ndarray, length: float, radii: tuple[float, float],
              hint: np.ndarray | None = None, segments: int = 32) -> TriMesh:
    """Elliptic cone from ``apex`` along unit ``axis`` over ``length`` [m]; its base has semi-axes ``radii``
    along the frame's first column (near ``hint``) and second column."""
    R = orthonormal_frame(axis, hint)
    apex = np.asarray(apex, float)
    t = 2 * np.pi * np.arange(segments) / segments
    base = apex + length * R[:, 2] + radii[0] * np.cos(t)[:, None] * R[:, 0] + radii[1] * np.sin(t)[:, None] * R[:, 1]
    verts = np.concatenate([base, [apex, apex + length * R[:, 2]]])
    ring = np.arange(segments)
    faces = np.concatenate([_fan_cap(segments, ring, True), _fan_cap(segments + 1, ring, False)])
    return TriMesh(verts, faces)


def arrow_mesh(origin: np.ndarray, vector: np.ndarray, shaft_radius: float = 0.003,
               head_radius: float | None = None, head_length: float | None = None) -> TriMesh:
    """Arrow from ``origin`` [m] to ``origin + vector``: a cylinder shaft and a conical head."""
    origin, vector = np.asarray(origin, float), np.asarray(vector, float)
    length = float(np.linalg.norm(vector))
    if length == 0 or not np.isfinite(length):
        raise ValueError(f"arrow vector must be non-zero and finite, got {vector}")
    u = vector / length
    head_radius = 2.5 * shaft_radius if head_radius is None else head_radius
    head_length = min(0.35 * length, 4.0 * head_radius) if head_length is None else min(head_length, length)
    neck = origin + (length - head_length) * u
    head = cone_mesh(origin + vector, -u, head_length, (head_radius, head_radius), segments=20)
    return merge_meshes([cylinder_mesh(origin, neck, shaft_radius, 16), head])


def plate_mesh(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, thickness: float) -> TriMesh:
    """Triangular plate (a prism) with corners ``p0, p1, p2`` [m] in its mid-plane."""
    p = np.array([p0, p1, p2], dtype=float)
    n = np.cross(p[1] - p[0], p[2] - p[0])
    n /= np.linalg.norm(n)
    h = 0.5 * thickness * n
    verts = np.concatenate([p + h, p - h])
    faces = [(0, 1, 2), (3, 5, 4), (0, 3, 1), (1, 3, 4), (1, 4, 2), (2, 4, 5), (2, 5, 0), (0, 5, 3)]
    return TriMesh(verts, np.array(faces))


def tube_mesh(polyline: np.ndarray, radius: float, sides: int = 8) -> TriMesh:
    """Tube of ``radius`` [m] around a polyline (k, 3), with frames carried along the curve without twist."""
    pts = np.asarray(polyline, dtype=float)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    pts = pts[keep]
    if len(pts) < 2:
        raise ValueError("a tube needs at least two distinct points")
    seg = np.diff(pts, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    tangents = np.concatenate([seg[:1], seg[:-1] + seg[1:], seg[-1:]])
    bad = np.linalg.norm(tangents, axis=1) < 1e-9  # a path that doubles back on itself
    tangents[bad] = np.concatenate([seg, seg[-1:]])[bad]
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    normal = orthonormal_frame(tangents[0])[:, 0]
    t = 2 * np.pi * np.arange(sides) / sides
    rings = []
    for k, tk in enumerate(tangents):
        normal = normal - (normal @ tk) * tk  # parallel transport: project the previous normal
        if np.linalg.norm(normal) < 1e-9:
            normal = orthonormal_frame(tk)[:, 0]
        normal /= np.linalg.norm(normal)
        binormal = np.cross(tk, normal)
        rings.append(pts[k] + radius * (np.cos(t)[:, None] * normal + np.sin(t)[:, None] * binormal))
    verts = np.concatenate(rings)
    ring0, ringN = np.arange(sides), np.arange(sides) + (len(pts) - 1) * sides
    verts = np.concatenate([verts, [pts[0], pts[-1]]])
    faces = np.concatenate([_grid_faces(len(pts), sides)[:, ::-1], _fan_cap(len(verts) - 2, ring0, True),
                            _fan_cap(len(verts) - 1, ringN, False)])
    return TriMesh(verts, faces)


def ring_mesh(centre: np.ndarray, normal: np.ndarray, radius: float, tube_radius: float,
              segments: int = 48) -> TriMesh:
    """Torus of ``radius`` [m] around ``centre`` in the plane normal to ``normal``."""
    R = orthonormal_frame(normal)
    t = 2 * np.pi * np.arange(segments + 1) / segments
    circle = np.asarray(centre, float) + radius * (np.cos(t)[:, None] * R[:, 0] + np.sin(t)[:, None] * R[:, 1])
    return tube_mesh(circle, tube_radius, 8)


def box_frame(right: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation with columns (right, up, right × up) after orthonormalizing ``up`` against ``right``."""
    r = np.asarray(right, float) / np.linalg.norm(right)
    u = np.asarray(up, float) - (np.asarray(up, float) @ r) * r
    u /= np.linalg.norm(u)
    return np.column_stack([r, u, np.cross(r, u)])

"""Muscle paths: points on bodies, moving points, and wrapping over obstacles, in the thorax frame.

For a posture, every muscle's path is its ordered points (fixed points, the latissimus dorsi's moving
points) with, for each of its wrap obstacles, two tangent points inserted where the path wraps. The
choice of where a wrap goes follows OpenSim 4.6's ``GeometryPath::applyWrapObjects`` (re-derived):

* wraps are applied in the order the muscle lists them; before applying one, its previous tangent
  points are removed; the candidate segments are the consecutive pairs of the current path, except the
  arc between two tangent points of one obstacle;
* the first candidate that the obstacle *intersects* (a mandatory wrap) is taken; otherwise, among the
  candidates that wrap, the one that lengthens the path least;
* with two or more wraps the passes repeat (at most 8) until the length changes by less than 0.5 mm,
  and if in the first pass wrap 0 did not wrap while wrap 1 had a point inside its obstacle, the order
  of the two is swapped.

Tangent points belong to their obstacle's body (for moment arms). All wrap calls of one lock-step
stage are batched per obstacle across muscles; the Python loop is over muscles' path bookkeeping only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shoulder_pin.errors import WrappingError
from shoulder_pin.model import BODIES, FixedPoint, Model, MovingPoint, Obstacle
from shoulder_pin.posture import Posture, forward_kinematics, opensim_gh_coordinates
from shoulder_pin.wrapping import WrapBatch, wrap_cylinder, wrap_ellipsoid, wrap_sphere

__all__ = ["MusclePaths", "PathPlan", "compute_paths", "muscle_lengths", "path_plan"]

_MAX_PASSES = 8
_PASS_TOL = 0.0005  # OpenSim's convergence tolerance on the path length between passes [m]
_NO_WRAP, _WRAPPED, _MANDATORY, _INSIDE = 0, 1, 2, 3


@dataclass(frozen=True)
class PathPlan:
    """Per-model arrays that do not change with posture (built once, cached on the model)."""

    point_body: np.ndarray  # (P,) body index (into BODIES) of every path point, all muscles
    point_local: np.ndarray  # (P, 3) location in its body [m] (moving points: 0, filled per posture)
    moving: tuple[tuple[int, MovingPoint], ...]  # (global point index, definition)
    muscle_points: tuple[tuple[int, ...], ...]  # global point indices of each muscle, in order
    muscle_wraps: tuple[tuple[str, ...], ...]  # obstacle names of each muscle, in order
    wrap_methods: tuple[tuple[str, ...], ...]
    obstacle_body: dict[str, int]


def path_plan(model: Model) -> PathPlan:
    """The model's :class:`PathPlan` (cached)."""
    cached = getattr(model, "_path_plan", None)
    if cached is not None:
        return cached
    body_idx = {b: i for i, b in enumerate(BODIES)}
    bodies, local, moving, per_muscle = [], [], [], []
    for m in model.muscles:
        idx = []
        for p in m.points:
            idx.append(len(bodies))
            bodies.append(body_idx[p.body])
            if isinstance(p, FixedPoint):
                local.append(p.location)
            else:
                moving.append((len(bodies) - 1, p))
                local.append(np.zeros(3))
        per_muscle.append(tuple(idx))
    for m in model.muscles:
        for w in m.wraps:
            if w.obstacle not in model.obstacles:
                raise WrappingError(f"muscle {m.name}: unknown obstacle {w.obstacle}")
    plan = PathPlan(
        point_body=np.array(bodies), point_local=np.array(local), moving=tuple(moving),
        muscle_points=tuple(per_muscle),
        muscle_wraps=tuple(tuple(w.obstacle for w in m.wraps) for m in model.muscles),
        wrap_methods=tuple(tuple(w.method for w in m.wraps) for m in model.muscles),
        obstacle_body={n: body_idx[o.body] for n, o in model.obstacles.items()},
    )
    object.__setattr__(model, "_path_plan", plan)
    return plan


@dataclass(frozen=True)
class MusclePaths:
    """Paths of all muscles at one posture (thorax frame, metres).

    Attributes:
        lengths: (m,) muscle–tendon path lengths [m].
        points: per muscle, (k, 3) ordered path points incl. tangent points.
        bodies: per muscle, (k,) body index (into ``BODIES``) each point moves with.
        arcs: per muscle, (k−1,) arc length [m] of segment i→i+1 where it runs on an obstacle, else 0.
        is_arc: per muscle, (k−1,) bool.
        moving_rate: per muscle, (k, 3) ∂point/∂shoulder_elv [m/rad] (non-zero for moving points).
        wrapped: per muscle, the obstacle names it touches at this posture.
        dq_domega_gh: (3, 3) rates of the source's GH coordinates per GH angular velocity (humerus frame).
    """

    lengths: np.ndarray
    points: tuple[np.ndarray, ...]
    bodies: tuple[np.ndarray, ...]
    arcs: tuple[np.ndarray, ...]
    is_arc: tuple[np.ndarray, ...]
    moving_rate: tuple[np.ndarray, ...]
    wrapped: tuple[tuple[str, ...], ...]
    gh_coordinates: np.ndarray
    dq_domega_gh: np.ndarray
    body_rotations: np.ndarray = field(repr=False)  # (7, 3, 3)
    body_origins: np.ndarray = field(repr=False)  # (7, 3)


def _body_frames(model: Model, posture: Posture) -> tuple[np.ndarray, np.ndarray]:
    data = forward_kinematics(model, posture)
    R = np.empty((len(BODIES), 3, 3))
    t = np.empty((len(BODIES), 3))
    for i, b in enumerate(BODIES):
        M = data.oMf[model.frame_ids[b]]
        R[i], t[i] = M.rotation, M.translation
    return R, t


def _obstacle_frame(ob: Obstacle, R: np.ndarray, t: np.ndarray, body: int) -> tuple[np.ndarray, np.ndarray]:
    return R[body] @ ob.rotation, t[body] + R[body] @ ob.translation


def _classify(ob: Obstacle, p: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(inside, intersects): an end point inside the obstacle; the straight segment cuts it (local frame)."""
    if ob.kind == "sphere":
        scale = np.full(3, ob.radius)
    elif ob.kind == "ellipsoid":
        scale = ob.radii
    else:
        scale = np.array([ob.radius, ob.radius, np.inf])
    u, v = p / scale, s / scale
    if ob.kind == "cylinder":
        u[:, 2] = v[:, 2] = 0.0
        half = 0.5 * ob.length
        inside = ((np.sum(u * u, 1) < 1) & (np.abs(p[:, 2]) <= half)) | ((np.sum(v * v, 1) < 1) & (np.abs(s[:, 2]) <= half))
    else:
        inside = (np.sum(u * u, 1) < 1) | (np.sum(v * v, 1) < 1)
    d = v - u
    dd = np.maximum(np.sum(d * d, 1), 1e-300)
    tau = np.clip(-np.sum(u * d, 1) / dd, 0.0, 1.0)
    closest = u + tau[:, None] * d
    hit = np.sum(closest * closest, 1) < 1.0
    if ob.kind == "cylinder":
        zc = p[:, 2] + tau * (s[:, 2] - p[:, 2])
        hit &= np.abs(zc) <= 0.5 * ob.length
    return inside, hit & ~inside


def _wrap(ob: Obstacle, p: np.ndarray, s: np.ndarray, methods: list[str]) -> WrapBatch:
    if ob.kind == "sphere":
        return wrap_sphere(p, s, ob.radius, ob.quadrant)
    if ob.kind == "cylinder":
        return wrap_cylinder(p, s, ob.radius, ob.length, ob.quadrant)
    if len(set(methods)) <= 1:
        return wrap_ellipsoid(p, s, ob.radii, ob.quadrant, methods[0] if methods else "hybrid")
    parts = {m: np.array([i for i, x in enumerate(methods) if x == m]) for m in set(methods)}
    wrapped, t1, t2, arc = np.zeros(len(p), bool), p.copy(), s.copy(), np.zeros(len(p))
    for m, idx in parts.items():
        b = wrap_ellipsoid(p[idx], s[idx], ob.radii, ob.quadrant, m)
        wrapped[idx], t1[idx], t2[idx], arc[idx] = b.wrapped, b.t1, b.t2, b.arc_length
    return WrapBatch(wrapped, t1, t2, arc)


def compute_paths(model: Model, posture: Posture) -> MusclePaths:
    """All muscle paths at ``posture`` (see the module docstring for the wrapping rules)."""
    plan = path_plan(model)
    R, t = _body_frames(model, posture)
    q_gh, dq_dw = opensim_gh_coordinates(model, posture)
    local = plan.point_local.copy()
    rate_local = np.zeros_like(local)
    for k, mp in plan.moving:
        q = q_gh[1]  # every moving point of the source depends on shoulder_elv
        if mp.coordinate != "shoulder_elv":
            raise WrappingError(f"moving point {mp.name} depends on {mp.coordinate}; only shoulder_elv is supported")
        for ax in range(3):
            x, y = mp.knots_x[ax], mp.knots_y[ax]
            i = int(np.clip(np.searchsorted(x, q) - 1, 0, len(x) - 2))  # linear between knots, extrapolated
            slope = (y[i + 1] - y[i]) / (x[i + 1] - x[i])
            local[k, ax] = mp.scale[ax] * (y[i] + slope * (q - x[i]))
            rate_local[k, ax] = mp.scale[ax] * slope
        if any(len(x) > 2 for x in mp.knots_x):
            raise WrappingError(f"moving point {mp.name}: splines with more than 2 knots are not supported yet")
    pb = plan.point_body
    world = t[pb] + np.einsum("nij,nj->ni", R[pb], local)
    world_rate = np.einsum("nij,nj->ni", R[pb], rate_local)

    n_mus = len(plan.muscle_points)
    # each muscle's current path: list of nodes; a node is ("p", point index) or ("w", wrap slot, 0|1)
    paths: list[list[tuple]] = [[("p", k) for k in pts] for pts in plan.muscle_points]
    tangent: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, float]] = {}
    order = [list(range(len(w))) for w in plan.muscle_wraps]
    active = [i for i in range(n_mus) if plan.muscle_wraps[i]]
    last_len = np.full(n_mus, np.inf)

    def node_pos(m: int, node: tuple) -> np.ndarray:
        if node[0] == "p":
            return world[node[1]]
        w = tangent[(m, node[1])]
        return w[node[2]]

    def path_len(m: int) -> float:
        nodes, total = paths[m], 0.0
        for a, b in zip(nodes[:-1], nodes[1:]):
            if a[0] == "w" and b[0] == "w" and a[1] == b[1]:
                total += tangent[(m, a[1])][2]
            else:
                total += float(np.linalg.norm(node_pos(m, b) - node_pos(m, a)))
        return total

    max_slots = max((len(w) for w in plan.muscle_wraps), default=0)
    for kk in range(_MAX_PASSES):
        if not active:
            break
        results = {m: [_NO_WRAP] * len(plan.muscle_wraps[m]) for m in active}
        for i in range(max_slots):
            requests: dict[str, list[tuple[int, int, int, np.ndarray, np.ndarray, str]]] = {}
            for m in active:
                if i >= len(order[m]):
                    continue
                slot = order[m][i]
                paths[m] = [n for n in paths[m] if not (n[0] == "w" and n[1] == slot)]
                tangent.pop((m, slot), None)
                name = plan.muscle_wraps[m][slot]
                if not model.obstacles[name].active:
                    continue
                nodes = paths[m]
                for j in range(len(nodes) - 1):
                    a, b = nodes[j], nodes[j + 1]
                    if a[0] == "w" and b[0] == "w" and a[1] == b[1]:
                        continue
                    requests.setdefault(name, []).append((m, slot, j, node_pos(m, a), node_pos(m, b),
                                                          plan.wrap_methods[m][slot]))
            chosen: dict[int, tuple[int, int, tuple]] = {}
            for name, reqs in requests.items():
                ob = model.obstacles[name]
                Ro, to = _obstacle_frame(ob, R, t, plan.obstacle_body[name])
                P = (np.array([r[3] for r in reqs]) - to) @ Ro
                S = (np.array([r[4] for r in reqs]) - to) @ Ro
                batch = _wrap(ob, P, S, [r[5] for r in reqs])
                inside, hit = _classify(ob, P, S)
                t1w, t2w = to + batch.t1 @ Ro.T, to + batch.t2 @ Ro.T
                straight = np.linalg.norm(S - P, axis=1)
                change = batch.total_length(P, S) - straight
                best: dict[int, tuple[float, int]] = {}
                for r_i, (m, slot, j, *_rest) in enumerate(reqs):
                    if m in chosen and chosen[m][0] == _MANDATORY:
                        continue
                    if inside[r_i]:
                        code = _INSIDE
                    elif batch.wrapped[r_i]:
                        code = _MANDATORY if hit[r_i] else _WRAPPED
                    else:
                        code = _NO_WRAP
                    results[m][i] = code
                    payload = (slot, j, (t1w[r_i], t2w[r_i], float(batch.arc_length[r_i])))
                    if code == _MANDATORY:
                        chosen[m] = (_MANDATORY, 0, payload)
                    elif code == _WRAPPED and change[r_i] < best.get(m, (np.inf, -1))[0]:
                        best[m] = (change[r_i], r_i)
                        chosen[m] = (_WRAPPED, 0, payload)
            for m, (_code, _z, (slot, j, tp)) in chosen.items():
                tangent[(m, slot)] = tp
                paths[m][j + 1:j + 1] = [("w", slot, 0), ("w", slot, 1)]
        still = []
        for m in active:
            length = path_len(m)
            converged = len(plan.muscle_wraps[m]) < 2 or abs(length - last_len[m]) < _PASS_TOL
            last_len[m] = length
            if kk == 0 and len(order[m]) > 1 and results[m][0] == _NO_WRAP and results[m][1] == _INSIDE:
                order[m][0], order[m][1] = order[m][1], order[m][0]
                slot0 = 0
                paths[m] = [n for n in paths[m] if not (n[0] == "w" and n[1] == slot0)]
                tangent.pop((m, slot0), None)
                converged = False
            if not converged:
                still.append(m)
        active = still

    lengths = np.empty(n_mus)
    pts_out, bodies_out, arcs_out, isarc_out, rate_out, wrapped_out = [], [], [], [], [], []
    for m in range(n_mus):
        nodes = paths[m]
        pos = np.array([node_pos(m, n) for n in nodes])
        bod = np.array([plan.point_body[n[1]] if n[0] == "p" else plan.obstacle_body[plan.muscle_wraps[m][n[1]]]
                        for n in nodes])
        rate = np.array([world_rate[n[1]] if n[0] == "p" else np.zeros(3) for n in nodes])
        is_arc = np.array([a[0] == "w" and b[0] == "w" and a[1] == b[1] for a, b in zip(nodes[:-1], nodes[1:])])
        arcs = np.array([tangent[(m, a[1])][2] if ia else 0.0 for a, ia in zip(nodes[:-1], is_arc)])
        seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
        lengths[m] = float(np.sum(np.where(is_arc, arcs, seg)))
        pts_out.append(pos)
        bodies_out.append(bod)
        arcs_out.append(arcs)
        isarc_out.append(is_arc)
        rate_out.append(rate)
        wrapped_out.append(tuple(sorted({plan.muscle_wraps[m][n[1]] for n in nodes if n[0] == "w"})))
    if not np.all(np.isfinite(lengths)):
        bad = [model.muscle_names[i] for i in np.flatnonzero(~np.isfinite(lengths))]
        raise WrappingError(f"path length is not finite for {bad} at this posture")
    return MusclePaths(lengths, tuple(pts_out), tuple(bodies_out), tuple(arcs_out), tuple(isarc_out),
                       tuple(rate_out), tuple(wrapped_out), q_gh, dq_dw, R, t)


def muscle_lengths(model: Model, posture: Posture) -> np.ndarray:
    """Muscle–tendon path lengths (m,) [m] at ``posture``, in ``model.muscle_names`` order."""
    return compute_paths(model, posture).lengths

"""Muscle paths: points on bodies, moving points, and wrapping over obstacles, in the thorax frame.

For a posture, every muscle's path is its ordered points (fixed points, the latissimus dorsi's moving
points) with, for each of its wrap obstacles, two tangent points inserted where the path wraps. The
choice of where a wrap goes follows OpenSim 4.6's ``GeometryPath::applyWrapObjects`` (re-derived):

* wraps are applied in the order the muscle lists them; before applying one, its previous tangent
  points are removed; the candidate segments are the consecutive pairs of the current path, except the
  arc between two tangent points of one obstacle;
* each candidate is wrapped and classified as the wrap object's ``wrapLine`` does (OpenSim's return
  code, :data:`shoulder_pin.paths.reference.wrapping.MANDATORY` etc.): the first MANDATORY candidate is taken;
  otherwise, among the WRAPPED candidates, the one that lengthens the path least. OpenSim's ellipsoid
  is mandatory whenever it wraps; its sphere without a quadrant never is (always "wrapped"); its
  cylinder is mandatory when the segment cuts it and, with a quadrant, an end point is on the active
  side;
* with two or more wraps the passes repeat (at most 8) until the length changes by less than 0.5 mm,
  and if in the first pass wrap 0 did not wrap while wrap 1 had a point inside its obstacle, the order
  of the two is swapped;
* cylinders in a path with two or more wrap objects use OpenSim's iterated tangent points
  (``wrap_cylinder(method="iterated")``), in a single-wrap path its non-iterated ones ("opensim").

**Stale tangent-point locations (OpenSim 4.6 behaviour, reproduced).** OpenSim reads a path point's
ground location through ``Point::getLocationInGround``, whose cache stays valid for the whole position
realisation. A tangent point gets a new location at every pass, but the path-length computations
(``calcPathLengthChange`` of a "wrapped" candidate and ``calcPathLength`` after each pass) keep using
the location it had the FIRST time they read it; only the wrap computations (which use the point's
local location) and the arc lengths see the update. So with two wraps, the reported length is the
straight segments between the first-pass tangent points plus the LAST pass's arcs, and
``getCurrentPath`` reports those first-read locations. Ignoring this gave errors of up to 12 mm
(Infraspinatus, TeresMajor); reproducing it gives OpenSim's lengths to ~1e-5 m. ``MusclePaths.points``
holds the locations OpenSim reports (the ones its length is made of); ``MusclePaths.points_latest`` the
last computed tangent points (where the arcs start and end).

Moment arms: OpenSim's planar ellipsoid wrap is not a shortest path, so its length is no envelope;
for a muscle whose only wrap object is such an ellipsoid the exact gradient of the wrapped length
(:mod:`shoulder_pin.kernels.wrap_ellipsoid_gradient`) is added at the segment's two ends
(``MusclePaths.corrections``). With two wrap objects and stale points the length is not an envelope
either: the compiled wrap loop records each evaluation a pass keeps, and the reverse pass of
:mod:`shoulder_pin.kernels.path_adjoint` turns the length's gradient into extra point forces
(``MusclePaths.extra_forces``). So every muscle's moment arms equal ``-dL/dq`` of these lengths (the
envelope formula, which those six muscles kept before, was up to ~35 mm off for Infraspinatus_I).
OpenSim's own ``computeMomentArm`` (``GeometryPath::addInEquivalentForces``: directions between the
stale ground locations, applied at the latest local locations) is the envelope formula, and differs
from finite differences of its own length by up to ~13 mm for Infraspinatus_I.

Engines: :func:`compute_paths` runs the "opensim" mode in the compiled kernels of
:mod:`shoulder_pin.kernels` (:func:`compute_paths`: :func:`path_workspace`, ~160 µs for 33
muscles with the exact gradients on one thread, ~105 µs on two) or in the vectorised numpy code below
(:func:`reference_paths`, the reference the kernels are tested
against, ~7 ms). Both follow exactly the rules above. The kernels run the muscles on numba's threads
where that is safe (:func:`shoulder_pin.kernels.workspace.parallel_available`; ``SHOULDER_PIN_THREADS=1``
forces one thread), with the same results to the bit.

Tangent points belong to their obstacle's body (for moment arms). In the numpy engine each muscle runs
OpenSim's loop on its own; the wraps of all muscles that next need the same obstacle type (sphere / cylinder /
ellipsoid, same quadrant and method) are computed in one vectorised call with per-row dimensions,
choosing at each round the type most muscles wait for (about 10 calls per posture). The Python loop
is over the muscles' path bookkeeping only.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from shoulder_pin.errors import WrappingError
from shoulder_pin.model.data import ShoulderData
from shoulder_pin.model.frozen import BODIES, FixedPoint, Model, MovingPoint
from shoulder_pin.paths.reference.wrap_ellipsoid import ellipsoid_core
from shoulder_pin.paths.reference.wrapping import (
    INSIDE,
    MANDATORY,
    NO_WRAP,
    WRAPPED,
    _cylinder_core,
    _parse_quadrant,
    _sphere_core,
)
from shoulder_pin.posture.pose import Posture, forward_kinematics, opensim_gh_coordinates

__all__ = [
    "PATH_MODES",
    "MusclePaths",
    "PathPlan",
    "compute_paths",
    "muscle_lengths",
    "new_path_workspace",
    "path_plan",
    "path_workspace",
]

_MAX_PASSES = 8
_PASS_TOL = 0.0005  # OpenSim's convergence tolerance on the path length between passes [m]
#: "shortest" mode alternates the wraps of a two-wrap path to convergence, so the path is the joint shortest
_SHORTEST_PASS_TOL, _SHORTEST_MAX_PASSES = 1e-12, 200
_KINDS = ("sphere", "cylinder", "ellipsoid")


def _empty(*shape: int, dtype: type = float) -> Callable[[], np.ndarray]:
    """A ``default_factory`` of an empty array (:class:`PathPlan`'s derived arrays: ``path_plan`` sets them all)."""
    return lambda: np.zeros(shape, dtype=dtype)


@dataclass(frozen=True)
class PathPlan:
    """Per-model arrays that do not change with posture (built once, cached on the model).

    Node ids: path point ``k`` (all muscles' points in one list) is node ``k``; the tangent point
    ``side`` (0, 1) of wrap slot ``g`` (all muscles' wraps in one list) is node ``P + 2 g + side``.
    """

    point_body: np.ndarray  # (P,) body index (into BODIES) of every path point, all muscles
    point_local: np.ndarray  # (P, 3) location in its body [m] (moving points: 0, filled per posture)
    moving: tuple[tuple[int, MovingPoint], ...]  # (global point index, definition)
    muscle_points: tuple[tuple[int, ...], ...]  # global point indices of each muscle, in order
    muscle_wraps: tuple[tuple[str, ...], ...]  # obstacle names of each muscle, in order
    wrap_methods: tuple[tuple[str, ...], ...]  # method per wrap (cylinders: "iterated" / "opensim")
    obstacle_body: dict[str, int]
    # --- derived arrays (posture independent) used by compute_paths
    slot_offset: np.ndarray = field(repr=False, default_factory=_empty(0, dtype=int))  # (m+1,) first wrap slot of each muscle
    slot_group: np.ndarray = field(repr=False, default_factory=_empty(0, dtype=int))  # (G,) index into `groups`
    slot_obstacle: np.ndarray = field(repr=False, default_factory=_empty(0, dtype=int))  # (G,) index into `obstacle_names`
    slot_active: tuple = field(repr=False, default=())  # (G,) obstacle active
    slot_dims: np.ndarray = field(repr=False, default_factory=_empty(0, 3, dtype=float))  # (G, 3): radius, length | radii
    groups: tuple = field(repr=False, default=())  # (kind, axis, sign, method)
    obstacle_names: tuple = field(repr=False, default=())
    obstacle_body_idx: np.ndarray = field(repr=False, default_factory=_empty(0, dtype=int))  # (O,)
    obstacle_rotation: np.ndarray = field(repr=False, default_factory=_empty(0, 3, 3, dtype=float))  # (O, 3, 3) in its body
    obstacle_translation: np.ndarray = field(repr=False, default_factory=_empty(0, 3, dtype=float))  # (O, 3) in its body
    node_body: np.ndarray = field(repr=False, default_factory=_empty(0, dtype=int))  # (P + 2G,) body index of every node
    moving_index: np.ndarray = field(repr=False, default_factory=_empty(0, dtype=int))  # (K,) point index of moving points
    moving_lin: np.ndarray = field(repr=False, default_factory=_empty(4, 0, 3, dtype=float))  # (4, K, 3): x0, y0, slope, scale
    moving_error: str = ""  # a moving point compute_paths cannot evaluate (raised per call)


def path_plan(model: Model, multi_wrap_cylinder: str = "iterated", ellipsoid_method: str | None = None) -> PathPlan:
    """The model's :class:`PathPlan` (cached).

    ``multi_wrap_cylinder``: cylinder method on paths with two or more wrap objects ("iterated" is
    OpenSim's; "geodesic" its limit). ``ellipsoid_method``: override of the source's per-muscle ellipsoid
    method ("hybrid"/"midpoint"), e.g. "geodesic"; None keeps the source's.
    """
    return model.derived(("path_plan", multi_wrap_cylinder, ellipsoid_method),
                         lambda: _build_path_plan(model, multi_wrap_cylinder, ellipsoid_method))


def _build_path_plan(model: Model, multi_wrap_cylinder: str, ellipsoid_method: str | None) -> PathPlan:
    body_idx = {b: i for i, b in enumerate(BODIES)}
    bodies: list[int] = []
    local: list[np.ndarray] = []
    moving: list[tuple[int, MovingPoint]] = []
    per_muscle: list[tuple[int, ...]] = []
    for m in model.muscles:
        idx: list[int] = []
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
    obstacle_names = tuple(model.obstacles)
    ob_index = {n: i for i, n in enumerate(obstacle_names)}
    muscle_wraps = tuple(tuple(w.obstacle for w in m.wraps) for m in model.muscles)
    # cylinders: OpenSim iterates the tangent points only on paths with two or more wrap objects
    def method(m, w) -> str:
        kind = model.obstacles[w.obstacle].kind
        if kind == "cylinder":
            if multi_wrap_cylinder == "geodesic":
                return "geodesic"
            return multi_wrap_cylinder if len(m.wraps) > 1 else "opensim"
        if kind == "ellipsoid" and ellipsoid_method is not None:
            return ellipsoid_method
        return w.method

    wrap_methods = tuple(tuple(method(m, w) for w in m.wraps) for m in model.muscles)
    groups: list[tuple] = []
    slot_group, slot_obstacle, slot_active, slot_dims = [], [], [], []
    for names, methods in zip(muscle_wraps, wrap_methods):
        for name, meth in zip(names, methods):
            ob = model.obstacles[name]
            if ob.kind not in _KINDS:
                raise WrappingError(f"obstacle {name}: unknown kind {ob.kind!r}")
            axis, sign = _parse_quadrant(ob.quadrant)
            key = (ob.kind, axis, sign, meth)
            if key not in groups:
                groups.append(key)
            slot_group.append(groups.index(key))
            slot_obstacle.append(ob_index[name])
            slot_active.append(bool(ob.active))
            slot_dims.append(np.asarray(ob.radii, float) if ob.kind == "ellipsoid"
                             else np.array([ob.radius, ob.length, 0.0]))
    n_slots = len(slot_group)
    slot_offset = np.cumsum([0] + [len(w) for w in muscle_wraps])
    obstacle_body = {n: body_idx[o.body] for n, o in model.obstacles.items()}
    slot_body = np.array([obstacle_body[obstacle_names[o]] for o in slot_obstacle], dtype=int)
    node_body = np.concatenate([np.array(bodies, dtype=int), np.repeat(slot_body, 2)])
    # moving points: OpenSim SimmSplines with two knots are straight lines (linear extrapolation)
    moving_error = ""
    lin = np.zeros((4, len(moving), 3))
    for i, (_k, mp) in enumerate(moving):
        if mp.coordinate != "shoulder_elv":
            moving_error = moving_error or (f"moving point {mp.name} depends on {mp.coordinate}; "
                                            "only shoulder_elv is supported")
        if any(len(x) > 2 for x in mp.knots_x):
            moving_error = moving_error or (f"moving point {mp.name}: splines with more than 2 knots are "
                                            "not supported yet")
            continue
        for ax in range(3):
            x, y = mp.knots_x[ax], mp.knots_y[ax]
            lin[0, i, ax], lin[1, i, ax] = x[0], y[0]
            lin[2, i, ax] = (y[1] - y[0]) / (x[1] - x[0])
            lin[3, i, ax] = mp.scale[ax]
    plan = PathPlan(
        point_body=np.array(bodies), point_local=np.array(local), moving=tuple(moving),
        muscle_points=tuple(per_muscle), muscle_wraps=muscle_wraps, wrap_methods=wrap_methods,
        obstacle_body=obstacle_body,
        slot_offset=slot_offset, slot_group=np.array(slot_group, dtype=int),
        slot_obstacle=np.array(slot_obstacle, dtype=int), slot_active=tuple(slot_active),
        slot_dims=np.array(slot_dims).reshape(n_slots, 3), groups=tuple(groups), obstacle_names=obstacle_names,
        obstacle_body_idx=np.array([obstacle_body[n] for n in obstacle_names], dtype=int),
        obstacle_rotation=np.array([model.obstacles[n].rotation for n in obstacle_names]).reshape(-1, 3, 3),
        obstacle_translation=np.array([model.obstacles[n].translation for n in obstacle_names]).reshape(-1, 3),
        node_body=node_body, moving_index=np.array([k for k, _ in moving], dtype=int), moving_lin=lin,
        moving_error=moving_error,
    )
    return plan


@dataclass(frozen=True)
class MusclePaths:
    """Paths of all muscles at one posture (thorax frame, metres).

    Attributes:
        lengths: (m,) muscle–tendon path lengths [m] (OpenSim's: the straight segments between
            ``points`` plus the ``arcs``).
        points: per muscle, (k, 3) ordered path points incl. tangent points, at the locations OpenSim
            reports and builds its length from (see the module docstring on stale tangent points).
        bodies: per muscle, (k,) body index (into ``BODIES``) each point moves with.
        arcs: per muscle, (k−1,) arc length [m] of segment i→i+1 where it runs on an obstacle, else 0.
        is_arc: per muscle, (k−1,) bool.
        moving_rate: per muscle, (k, 3) ∂point/∂shoulder_elv [m/rad] (non-zero for moving points).
        wrapped: per muscle, the obstacle names it touches at this posture.
        dq_domega_gh: (3, 3) rates of the source's GH coordinates per GH angular velocity (humerus frame).
        points_latest: per muscle, (k, 3) like ``points`` but with the tangent points where the last
            pass put them (the ends of the arcs). Equal to ``points`` for muscles with one wrap object.
        corrections: per muscle, (k, 3) ``∂L/∂P`` at each point beyond the envelope's unit vectors [m/m]:
            non-zero at the two ends of an OpenSim ellipsoid wrap (planar "hybrid"/"midpoint" path, one
            wrap object), whose length is not an envelope; see
            :mod:`shoulder_pin.kernels.wrap_ellipsoid_gradient`.
        correction_bodies: per muscle, (k,) the body (index into ``BODIES``) that feels ``−corrections``
            at the same place: the wrap obstacle's (-1 where none).
        extra_forces: ``(P (K, 3), f (K, 3), body (K,), muscle (K,), moving rate (K, 3))``, the rest of
            the exact gradient of paths whose length mixes wrap passes (two or more wrap objects, stale
            points): point forces ``f = ∂L/∂P`` [m/m] at ``P`` on ``body``, from the reverse pass of
            :mod:`shoulder_pin.kernels.path_adjoint`; empty where there are none.

    The per-muscle arrays are read-only views into shared arrays.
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
    points_latest: tuple[np.ndarray, ...] = field(repr=False, default=())
    corrections: tuple[np.ndarray, ...] = field(repr=False, default=())
    correction_bodies: tuple[np.ndarray, ...] = field(repr=False, default=())
    extra_forces: tuple[np.ndarray, ...] = field(repr=False, default=())
    #: memo of values derived from these paths alone (``moment_arms.point_forces``): pure, so computing one
    #: twice from two threads stores the same value
    derived: dict = field(repr=False, default_factory=dict, compare=False)


def _body_frames(model: Model, posture: Posture, data: ShoulderData | None = None) -> tuple[np.ndarray, np.ndarray]:
    pdata = forward_kinematics(model, posture, data)
    ids = model.derived("body_frame_ids", lambda: tuple(model.frame_ids[b] for b in BODIES))
    R = np.empty((len(BODIES), 3, 3))
    t = np.empty((len(BODIES), 3))
    for i, fid in enumerate(ids):
        M = pdata.oMf[fid]
        R[i], t[i] = M.rotation, M.translation
    return R, t


def _wrap_rows(key: tuple, P: np.ndarray, S: np.ndarray, dims: np.ndarray) -> dict:
    """Wrap rows ``P -> S`` (obstacle frames) of one group ``(kind, axis, sign, method)``."""
    kind, axis, sign, method = key
    if kind == "sphere":
        return _sphere_core(P, S, dims[:, 0], axis, sign, "straight")
    if kind == "cylinder":
        return _cylinder_core(P, S, dims[:, 0], dims[:, 1], axis, sign, "straight", method)
    return ellipsoid_core(P, S, dims, axis, sign, method, "straight")


def _norms(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.add.reduce(v * v, axis=1))


def _path_lengths(node_lists: list[list[int]], seen: np.ndarray, arc: np.ndarray, is_seen: list[bool],
                  fresh: np.ndarray, n_pts: int) -> list[float]:
    """OpenSim's ``calcPathLength`` of each path: marks every node as read (``seen``) first."""
    if not node_lists:
        return []
    flat = [x for nodes in node_lists for x in nodes]
    new = [x for x in flat if not is_seen[x]]
    if new:
        seen[new] = fresh[new]
        for x in new:
            is_seen[x] = True
    nodes = np.array(flat)
    pos = seen[nodes]
    seg = _norms(pos[1:] - pos[:-1])
    wrap = nodes >= n_pts
    slot = (nodes - n_pts) >> 1
    on_arc = wrap[:-1] & wrap[1:] & (slot[:-1] == slot[1:])
    seg = np.where(on_arc, arc[np.where(on_arc, slot[1:], 0)], seg)
    ends = np.cumsum([len(n) for n in node_lists])
    starts = np.concatenate([[0], ends[:-1]])
    # segments starts[k] .. ends[k] - 2 belong to path k (the one at ends[k] - 1 crosses to the next)
    return [float(np.sum(seg[s:e - 1])) for s, e in zip(starts.tolist(), ends.tolist())]


#: path modes of :func:`compute_paths`
PATH_MODES = ("opensim", "shortest")


def compute_paths(model: Model, posture: Posture, mode: str = "opensim", *,
                  data: ShoulderData | None = None) -> MusclePaths:
    """All muscle paths at ``posture`` (see the module docstring for the wrapping rules), computed by the
    numba kernels of :mod:`shoulder_pin.kernels` (equal to the numpy reference,
    :func:`shoulder_pin.paths.reference.compute_paths_reference`, to round-off, ~60× faster).

    ``mode="opensim"`` (default) reproduces OpenSim 4.6's lengths (to 0.01 mm): its ellipsoid
    algorithm, its cylinder iterates and its cached first-pass tangent points in two-wrap paths. Those
    lengths are not shortest paths; the paths carry the rest of their exact gradient
    (``corrections``, ``extra_forces``), so the moment arms equal −dL/dq for every muscle (OpenSim's
    own ``computeMomentArm``, the envelope formula, does not: up to ~13 mm off). ``mode="shortest"``
    makes every wrap an exact geodesic with fresh tangent points (lengths differ from OpenSim's by up
    to ~8 mm in the two-wrap paths); slower.

    ``data``: the :class:`~shoulder_pin.model.data.ShoulderData` to compute in (default: the calling thread's).
    """
    if mode not in PATH_MODES:
        raise WrappingError(f"unknown path mode {mode!r}; valid modes are: {', '.join(PATH_MODES)}")
    return _compiled_paths(model, posture, mode, data=data)


def reference_paths(model: Model, posture: Posture, mode: str = "opensim", *,
                    data: ShoulderData | None = None) -> MusclePaths:
    """:func:`compute_paths` by the vectorised numpy reference (its two-wrap gradient terms still come from
    the kernels' tape); public as :func:`shoulder_pin.paths.reference.compute_paths_reference`."""
    if mode == "opensim":
        return _compute_paths(model, posture, data=data)
    if mode == "shortest":
        return _compute_paths(model, posture, stale_points=False, multi_wrap_cylinder="geodesic",
                              ellipsoid_method="geodesic", pass_tol=_SHORTEST_PASS_TOL, max_passes=_SHORTEST_MAX_PASSES,
                              data=data)
    raise WrappingError(f"unknown path mode {mode!r}; valid modes are: {', '.join(PATH_MODES)}")


def _compute_paths(model: Model, posture: Posture, *, stale_points: bool = True,
                   multi_wrap_cylinder: str = "iterated", ellipsoid_method: str | None = None,
                   pass_tol: float = _PASS_TOL, max_passes: int = _MAX_PASSES,
                   data: ShoulderData | None = None) -> MusclePaths:
    """:func:`compute_paths` with OpenSim's two multi-wrap behaviours as switches (for experiments).

    ``stale_points=False`` uses every tangent point's latest location in the lengths (no cached
    first-read locations); with ``multi_wrap_cylinder="geodesic"`` too, paths with two or more wrap
    objects are made of exact geodesic pieces whose lengths have the envelope property, but they
    differ from OpenSim's (by up to ~12 mm for Infraspinatus_I on the reference postures).
    """
    plan = path_plan(model, multi_wrap_cylinder, ellipsoid_method)
    data = model.thread_data() if data is None else data.check(model)
    R, t = _body_frames(model, posture, data)
    q_gh, dq_dw = opensim_gh_coordinates(model, posture)
    if plan.moving_error:
        raise WrappingError(plan.moving_error)
    pb = plan.point_body
    local = plan.point_local.copy()
    rate_local = np.zeros_like(local)
    if len(plan.moving_index):
        x0, y0, slope, scale = plan.moving_lin  # every moving point of the source depends on shoulder_elv
        local[plan.moving_index] = scale * (y0 + slope * (q_gh[1] - x0))
        rate_local[plan.moving_index] = scale * slope
    Rp = R[pb]
    world = t[pb] + np.einsum("nij,nj->ni", Rp, local)
    world_rate = np.einsum("nij,nj->ni", Rp, rate_local)
    if not np.isfinite(world).all():
        raise WrappingError("path points are not finite at this posture")

    n_mus = len(plan.muscle_points)
    n_pts = len(pb)
    woff = plan.slot_offset.tolist()
    n_slots = woff[-1]
    # obstacle frames in the thorax: x_thorax = to + Ro x_obstacle
    ob_body = plan.obstacle_body_idx
    Ro = np.einsum("oij,ojk->oik", R[ob_body], plan.obstacle_rotation)
    to = t[ob_body] + np.einsum("oij,oj->oi", R[ob_body], plan.obstacle_translation)
    slot_ob = plan.slot_obstacle
    slot_group = plan.slot_group
    slot_active = plan.slot_active
    n_wraps = [len(w) for w in plan.muscle_wraps]

    # Node locations: `fresh` = latest location; `seen` = the location OpenSim's length computations
    # use (the first one they read, see the module docstring); is_seen: read at least once.
    fresh = np.zeros((n_pts + 2 * n_slots, 3))
    fresh[:n_pts] = world
    seen = fresh.copy() if stale_points else fresh  # without stale points both are the same array
    is_seen = [True] * n_pts + [not stale_points] * (2 * n_slots)
    arc = np.zeros(n_slots)
    paths: list[list[int]] = [list(pts) for pts in plan.muscle_points]

    def see(x: int) -> None:
        if not is_seen[x]:
            seen[x] = fresh[x]
            is_seen[x] = True

    # Every muscle runs OpenSim's loop on its own: passes kk = 0..7, in each pass its wraps in `order`.
    # Muscles are independent, so their steps need not be in lock-step: at each round the group
    # (obstacle type, quadrant, method) that most waiting muscles need next is wrapped for all of them
    # in one call, which takes fewer calls than advancing every muscle by one wrap per round.
    order = [list(range(k)) for k in n_wraps]
    results = [[NO_WRAP] * k for k in n_wraps]
    kk = [0] * n_mus  # current pass of each muscle
    pos = [0] * n_mus  # position in `order` of the next wrap
    last_len = [np.inf] * n_mus
    waiting = [m for m in range(n_mus) if n_wraps[m]]

    def end_of_pass(done: list[int]) -> None:
        """OpenSim's calcPathLength, convergence test and order swap for muscles that ended a pass."""
        multi = [m for m in done if n_wraps[m] > 1]  # single-wrap paths: one pass, nothing to test
        for m, length in zip(multi, _path_lengths([paths[m] for m in multi], seen, arc, is_seen, fresh, n_pts)):
            converged = abs(length - last_len[m]) < pass_tol
            last_len[m] = length
            if (not converged and kk[m] == 0 and results[m][0] == NO_WRAP and results[m][1] == INSIDE):
                order[m][0], order[m][1] = order[m][1], order[m][0]
                nodes = paths[m]
                w1 = n_pts + 2 * woff[m]  # wrap 0 (as listed) leaves the path
                if w1 in nodes:
                    j = nodes.index(w1)
                    del nodes[j:j + 2]
            if not converged and kk[m] + 1 < max_passes:
                kk[m] += 1
                pos[m] = 0
                results[m] = [NO_WRAP] * n_wraps[m]
                waiting.append(m)

    def advance(m: int, done: list[int]) -> None:
        """Move muscle ``m`` past the wrap it just applied or skipped; a finished pass goes to ``done``."""
        pos[m] += 1
        if pos[m] == n_wraps[m]:
            waiting.remove(m)
            done.append(m)

    while waiting:
        # skip wraps over inactive obstacles (OpenSim: result noWrap, the old tangent points removed)
        done: list[int] = []
        for m in list(waiting):
            while m in waiting and not slot_active[woff[m] + order[m][pos[m]]]:
                w1 = n_pts + 2 * (woff[m] + order[m][pos[m]])
                if w1 in paths[m]:
                    j = paths[m].index(w1)
                    del paths[m][j:j + 2]
                advance(m, done)
        if done:
            end_of_pass(done)
            continue
        need = [slot_group[woff[m] + order[m][pos[m]]] for m in waiting]
        group = max(set(need), key=lambda k: (need.count(k), -k))
        now = [m for m, k in zip(waiting, need) if k == group]
        req_g: list[int] = []
        req_j: list[int] = []
        req_a: list[int] = []
        req_b: list[int] = []
        stage: list[tuple[int, int, int, int]] = []
        for m in now:
            g = woff[m] + order[m][pos[m]]
            w1 = n_pts + 2 * g
            nodes = paths[m]
            if w1 in nodes:
                j = nodes.index(w1)
                del nodes[j:j + 2]
            lo = len(req_g)
            prev = nodes[0]
            for j in range(1, len(nodes)):
                b = nodes[j]
                # not the arc between the two tangent points of one wrap
                if prev < n_pts or b < n_pts or (prev - n_pts) >> 1 != (b - n_pts) >> 1:
                    req_g.append(g)
                    req_j.append(j - 1)
                    req_a.append(prev)
                    req_b.append(b)
                prev = b
            stage.append((m, g, lo, len(req_g)))
        rg = np.array(req_g)
        ra, rb = np.array(req_a), np.array(req_b)
        ob = slot_ob[rg]
        Rq, tq = Ro[ob], to[ob]
        Pw, Sw = fresh[ra], fresh[rb]
        P = np.einsum("nji,nj->ni", Rq, Pw - tq)
        S = np.einsum("nji,nj->ni", Rq, Sw - tq)
        res = _wrap_rows(plan.groups[group], P, S, plan.slot_dims[rg])
        arcs_r = res["arc"]
        t1w = tq + np.einsum("nij,nj->ni", Rq, res["t1"])
        t2w = tq + np.einsum("nij,nj->ni", Rq, res["t2"])
        # length change as OpenSim's calcPathLengthChange sees it (end points at their `seen` locations)
        sa = np.array([is_seen[x] for x in req_a])
        sb = np.array([is_seen[x] for x in req_b])
        A = np.where(sa[:, None], seen[ra], Pw)
        B = np.where(sb[:, None], seen[rb], Sw)
        change = (_norms(A - t1w) + arcs_r + _norms(t2w - B) - _norms(A - B)).tolist()
        codes = res["code"].tolist()
        done = []
        for m, g, lo, hi in stage:
            best, min_change, code = -1, np.inf, NO_WRAP
            for r_i in range(lo, hi):
                code = codes[r_i]
                if code == MANDATORY:
                    best = r_i
                    break
                if code == WRAPPED:
                    see(req_a[r_i])
                    see(req_b[r_i])
                    if change[r_i] < min_change:
                        best, min_change = r_i, change[r_i]
            results[m][pos[m]] = code
            if best >= 0:
                w1 = n_pts + 2 * g
                fresh[w1], fresh[w1 + 1], arc[g] = t1w[best], t2w[best], arcs_r[best]
                j = req_j[best]
                paths[m][j + 1:j + 1] = [w1, w1 + 1]
            advance(m, done)
        if done:
            end_of_pass(done)

    counts = [len(p) for p in paths]
    node_ids = np.fromiter((x for p in paths for x in p), dtype=np.int64, count=sum(counts))
    for x in node_ids[node_ids >= n_pts].tolist():
        see(x)
    return _result(model, plan, node_ids, counts, seen, fresh, arc, world_rate, q_gh, dq_dw, R, t, q_elv=q_gh[1],
                   stale=stale_points, data=data)


def new_path_workspace(model: Model, mode: str = "opensim"):
    """A new :class:`shoulder_pin.kernels.workspace.PathWorkspace` of the model for a path mode (own buffers)."""
    from shoulder_pin.kernels.workspace import PathWorkspace

    if mode == "opensim":
        plan = path_plan(model)
        kwargs: dict[str, Any] = {"pass_tol": _PASS_TOL, "max_passes": _MAX_PASSES}
    elif mode == "shortest":
        plan = path_plan(model, "geodesic", "geodesic")
        kwargs = {"stale_points": False, "pass_tol": _SHORTEST_PASS_TOL, "max_passes": _SHORTEST_MAX_PASSES}
    else:
        raise WrappingError(f"unknown path mode {mode!r}; valid modes are: {', '.join(PATH_MODES)}")
    if plan.moving_error:
        raise WrappingError(plan.moving_error)
    return PathWorkspace(plan, **kwargs)


def path_workspace(model: Model, mode: str = "opensim", data: ShoulderData | None = None):
    """The :class:`~shoulder_pin.kernels.workspace.PathWorkspace` of ``data`` (default: the calling thread's)
    for ``mode``: its buffers are overwritten by every run, so threads must not share one."""
    data = model.thread_data() if data is None else data.check(model)
    return data.buffer(("path_workspace", mode), lambda: new_path_workspace(model, mode))


class GHCoordinates:
    """The source's GH coordinates of a GH rotation by the compiled kernel (buffers reused per call)."""

    def __init__(self, model: Model):
        from shoulder_pin.kernels.gh import gh_coordinates

        self._kernel = gh_coordinates
        self.model = model
        axes = [np.asarray(a, dtype=float) for a in model.coordinates["shoulder_elv"]["axes"]]
        if not (np.allclose(axes[0], [0, 1, 0]) and np.allclose(axes[1], [-1, 0, 0])):
            raise WrappingError("GH coordinate axes of this model are not (Y, −X, a3); not supported")
        a1, a2, a3 = (np.ascontiguousarray(a) for a in axes)
        self.axes = (a1, a2, a3)
        lo, hi = model.coordinates["shoulder_elv"]["range"]
        self.range = (float(lo), float(hi))
        self.q, self.rates, self._work = np.zeros(3), np.zeros((3, 3)), np.zeros((5, 3, 3))

    def __call__(self, R_gh: np.ndarray, posture: Posture | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(q, ∂q/∂ω)`` as :func:`shoulder_pin.posture.pose.opensim_gh_coordinates` (buffers)."""
        if not self._kernel(R_gh, *self.axes, *self.range, self.q, self.rates, self._work):
            # G (nearly) singular, shoulder_elv at the coordinate's own singularity: the numpy reference
            # whole (its pseudo-inverse; there the last digits of q decide the branch, so q is taken too)
            q, rates = opensim_gh_coordinates(self.model, posture if posture is not None else _GHOnly(R_gh))
            self.q[:], self.rates[:] = q, rates
        return self.q, self.rates


@dataclass(frozen=True)
class _GHOnly:
    gh: np.ndarray


def gh_coordinates(model: Model, data: ShoulderData | None = None) -> GHCoordinates:
    """The :class:`GHCoordinates` of ``data`` (default: the calling thread's); its buffers are overwritten per call."""
    data = model.thread_data() if data is None else data.check(model)
    return data.buffer("gh_coordinates", lambda: GHCoordinates(model))


def _compiled_paths(model: Model, posture: Posture, mode: str = "opensim", data: ShoulderData | None = None) -> MusclePaths:
    """:func:`compute_paths` in the compiled kernels; the outputs copied into a :class:`MusclePaths`."""
    data = model.thread_data() if data is None else data.check(model)
    ws = path_workspace(model, mode, data)
    plan = ws.plan
    R, t = _body_frames(model, posture, data)
    q_gh, dq_dw = (a.copy() for a in gh_coordinates(model, data)(np.ascontiguousarray(posture.gh), posture))
    ws.run(R, t, q_gh[1])
    counts = ws.counts.tolist()
    nodes = np.concatenate([ws.nodes[m, :c] for m, c in enumerate(counts)])
    return _result(model, plan, nodes, counts, ws.seen, ws.fresh, ws.arc, ws.world_rate, q_gh, dq_dw, R, t,
                   ws.corr, ws.corr_body, _extra_forces(ws), data=data)


def _extra_forces(ws) -> tuple[np.ndarray, ...]:
    """The reverse pass's extra point forces of a workspace's last run, stacked: ``(P (K, 3), f (K, 3),
    body (K,), muscle (K,), moving rate (K, 3))`` (copies; see :mod:`shoulder_pin.kernels.path_adjoint`)."""
    rows = np.concatenate([np.arange(s, s + c) for s, c in zip(ws.xf_start.tolist(), ws.xf_count.tolist())])
    rows = rows.astype(np.int64)
    owner = np.repeat(np.arange(ws.n_muscles), ws.xf_count)
    node = ws.xf_node[rows]
    rate = np.where((node >= 0)[:, None], ws.world_rate[np.maximum(node, 0)], 0.0)
    return ws.xf_pos[rows], ws.xf_force[rows], ws.xf_body[rows], owner, rate.reshape(-1, 3)


def _gradient_corrections(data: ShoulderData, plan: PathPlan, nodes: np.ndarray, counts: list[int], seen: np.ndarray,
                          R: np.ndarray, t: np.ndarray, q_elv: float, stale: bool) -> tuple[np.ndarray, np.ndarray, tuple]:
    """``(corr, corr_body, extra forces)`` for paths computed outside a workspace (the numpy engine): the
    same compiled :func:`shoulder_pin.kernels.paths.wrap_gradients` on a workspace of the plan kept with
    it per thread (its buffers are overwritten by every call); for paths whose length mixes wrap passes
    the workspace's own run, whose tape the reverse pass needs (its paths are the numpy engine's to
    round-off, ``tests/test_kernels_wrap.py``)."""
    from shoulder_pin.kernels.workspace import PathWorkspace, kernel_supports

    ws = data.buffer(("gradient_workspace", id(plan), stale),
                     lambda: PathWorkspace(plan, stale_points=stale) if kernel_supports(plan) else False)
    if not isinstance(ws, PathWorkspace):  # False: the compiled stage cannot take this plan
        return np.zeros_like(seen), np.full(len(seen), -1, dtype=np.int64), ()
    if ws.tape_muscle.any():
        ws.run(np.ascontiguousarray(R), np.ascontiguousarray(t), q_elv)
        return ws.corr.copy(), ws.corr_body.copy(), _extra_forces(ws)
    grid = np.zeros((len(counts), ws.nodes.shape[1]), dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    for m, (s, c) in enumerate(zip(starts.tolist(), counts)):
        grid[m, :c] = nodes[s:s + c]
    b = plan.obstacle_body_idx
    Ro = np.ascontiguousarray(R[b] @ plan.obstacle_rotation)
    to = np.ascontiguousarray(t[b] + np.einsum("oij,oj->oi", R[b], plan.obstacle_translation))
    ws.gradients(grid, np.asarray(counts, dtype=np.int64), np.ascontiguousarray(seen), Ro, to)
    return ws.corr.copy(), ws.corr_body.copy(), ()


def _split(a: np.ndarray, cuts: np.ndarray) -> tuple[np.ndarray, ...]:
    a.flags.writeable = False
    bounds = [0, *cuts.tolist(), len(a)]
    return tuple(a[s:e] for s, e in itertools.pairwise(bounds))


def _result(model: Model, plan: PathPlan, nodes: np.ndarray, counts: list[int], seen: np.ndarray, fresh: np.ndarray,
            arc: np.ndarray, world_rate: np.ndarray, q_gh: np.ndarray, dq_dw: np.ndarray, R: np.ndarray,
            t: np.ndarray, corr: np.ndarray | None = None, corr_body: np.ndarray | None = None,
            extra: tuple = (), *, q_elv: float = 0.0, stale: bool = True,
            data: ShoulderData | None = None) -> MusclePaths:
    """:class:`MusclePaths` from the muscles' final node lists (``nodes``, ``counts``) and node locations;
    ``corr``/``corr_body`` per node and the ``extra`` point forces (:func:`_gradient_corrections` for
    the paths of ``stale`` points at shoulder_elv ``q_elv`` when not given)."""
    if corr is None or corr_body is None:
        data = model.thread_data() if data is None else data
        corr, corr_body, extra = _gradient_corrections(data, plan, nodes, counts, seen, R, t, q_elv, stale)
    n_pts, n_mus = len(plan.point_body), len(counts)
    n_slots = int(plan.slot_offset[-1])
    ends = np.cumsum(counts)
    pos, pos_latest = seen[nodes], fresh[nodes]
    is_wrap = nodes >= n_pts
    slot = np.where(is_wrap, (nodes - n_pts) >> 1, -1)
    rate = np.zeros((len(nodes), 3))
    rate[~is_wrap] = world_rate[nodes[~is_wrap]]
    seg_all = _norms(pos[1:] - pos[:-1])
    arc_seg = is_wrap[:-1] & is_wrap[1:] & (slot[:-1] == slot[1:])
    keep = np.ones(len(nodes) - 1, bool)
    keep[ends[:-1] - 1] = False  # segments across two muscles
    is_arc = arc_seg[keep]
    arcs = np.where(is_arc, arc[np.maximum(slot[1:], 0)][keep] if n_slots else 0.0, 0.0)
    seg = np.where(is_arc, arcs, seg_all[keep])
    seg_ends = ends - np.arange(1, n_mus + 1)
    lengths = np.add.reduceat(seg, np.concatenate([[0], seg_ends[:-1]])) if len(seg) else np.zeros(n_mus)
    lengths = np.where(np.array(counts) > 1, lengths, 0.0)
    if not np.all(np.isfinite(lengths)):
        bad = [model.muscle_names[i] for i in np.flatnonzero(~np.isfinite(lengths))]
        raise WrappingError(f"path length is not finite for {bad} at this posture")
    woff = plan.slot_offset.tolist()
    wrapped = []
    start = 0
    for m, c in enumerate(counts):
        names = plan.muscle_wraps[m]
        used = nodes[start:start + c].tolist()
        start += c
        wrapped.append(tuple(sorted({names[((x - n_pts) >> 1) - woff[m]] for x in used if x >= n_pts}))
                       if names else ())
    cuts, seg_cuts = ends[:-1], seg_ends[:-1]
    return MusclePaths(lengths, _split(pos, cuts), _split(plan.node_body[nodes], cuts), _split(arcs, seg_cuts),
                       _split(is_arc, seg_cuts), _split(rate, cuts), tuple(wrapped), q_gh, dq_dw, R, t,
                       points_latest=_split(pos_latest, cuts), corrections=_split(corr[nodes], cuts),
                       correction_bodies=_split(corr_body[nodes], cuts), extra_forces=extra)


def muscle_lengths(model: Model, posture: Posture) -> np.ndarray:
    """Muscle–tendon path lengths (m,) [m] at ``posture``, in ``model.muscle_names`` order."""
    return compute_paths(model, posture).lengths

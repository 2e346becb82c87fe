"""Buffers and plan arrays of the compiled path stage, made once per model and reused every posture.

A :class:`PathWorkspace` turns a :class:`shoulder_pin.paths.PathPlan` into the flat arrays the kernels
take and owns every output buffer, so that :meth:`PathWorkspace.run` allocates nothing: it fills
``lengths`` (m,) [m], the node lists and locations, and, with :meth:`PathWorkspace.moment_arms`,
``arms`` (11, m) [m], ``subtree`` (3, 3, m) and, with :meth:`PathWorkspace.capacity`, ``f_act`` and
``f_pas`` (m,) [N]. The arrays are overwritten by the next call: copy what must outlive it.
"""

from __future__ import annotations

import numpy as np

from shoulder_pin.errors import WrappingError
from shoulder_pin.kernels import arms as _arms
from shoulder_pin.kernels import path_adjoint as _adjoint
from shoulder_pin.kernels import paths as _paths

__all__ = ["PathWorkspace", "kernel_supports"]

_KIND = {"sphere": _paths.KIND_SPHERE, "cylinder": _paths.KIND_CYLINDER, "ellipsoid": _paths.KIND_ELLIPSOID}
_METHOD = {("sphere", "hybrid"): 0, ("cylinder", "opensim"): 0, ("cylinder", "iterated"): 1,
           ("cylinder", "geodesic"): 2, ("ellipsoid", "hybrid"): 0, ("ellipsoid", "midpoint"): 1,
           ("ellipsoid", "geodesic"): 2}
_ELLIPSOID_GEODESIC = _METHOD[("ellipsoid", "geodesic")]


def kernel_supports(plan) -> bool:
    """True when every wrap of ``plan`` uses a method the kernels implement."""
    return all((kind, method) in _METHOD or kind == "sphere" for kind, _a, _s, method in plan.groups)


class PathWorkspace:
    """Plan arrays + buffers for one model and one :class:`~shoulder_pin.paths.PathPlan` (see module docstring)."""

    def __init__(self, plan, *, stale_points: bool = True, pass_tol: float = 0.0005, max_passes: int = 8):
        if not kernel_supports(plan):
            raise WrappingError(f"the compiled path stage has no wrap method among {sorted({g[3] for g in plan.groups})}; "
                                "use the numpy path stage")
        self.plan = plan
        self.stale, self.pass_tol, self.max_passes = bool(stale_points), float(pass_tol), int(max_passes)
        groups = plan.groups
        g_kind = np.array([_KIND[g[0]] for g in groups], dtype=np.int64)
        g_method = np.array([_METHOD.get((g[0], g[3]), 0) for g in groups], dtype=np.int64)
        g_axis = np.array([g[1] for g in groups], dtype=np.int64)
        g_sign = np.array([g[2] for g in groups], dtype=np.int64)
        sg = np.asarray(plan.slot_group, dtype=np.int64)
        self.slot_kind, self.slot_method = g_kind[sg].copy(), g_method[sg].copy()
        self.slot_axis, self.slot_sign = g_axis[sg].copy(), g_sign[sg].copy()
        self.slot_obstacle = np.asarray(plan.slot_obstacle, dtype=np.int64)
        self.slot_active = np.array(plan.slot_active, dtype=np.bool_).reshape(-1)
        self.slot_dims = np.ascontiguousarray(plan.slot_dims, dtype=float).reshape(-1, 3)
        self.slot_offset = np.asarray(plan.slot_offset, dtype=np.int64)
        self.point_body = np.asarray(plan.point_body, dtype=np.int64)
        self.point_local = np.ascontiguousarray(plan.point_local, dtype=float).reshape(-1, 3)
        self.moving_index = np.asarray(plan.moving_index, dtype=np.int64)
        self.moving_lin = np.ascontiguousarray(plan.moving_lin, dtype=float)
        counts = [len(p) for p in plan.muscle_points]
        self.muscle_point_offset = np.cumsum([0] + counts).astype(np.int64)
        self.muscle_points = np.array([k for p in plan.muscle_points for k in p], dtype=np.int64)
        self.obstacle_body = np.asarray(plan.obstacle_body_idx, dtype=np.int64)
        self.obstacle_rotation = np.ascontiguousarray(plan.obstacle_rotation, dtype=float).reshape(-1, 3, 3)
        self.obstacle_translation = np.ascontiguousarray(plan.obstacle_translation, dtype=float).reshape(-1, 3)
        self.node_body = np.asarray(plan.node_body, dtype=np.int64)
        n_mus, n_pts, n_slots = len(counts), len(self.point_body), len(self.slot_kind)
        n_wraps = np.diff(self.slot_offset)
        self.n_muscles, self.n_points = n_mus, n_pts
        # buffers
        self.world_rate = np.zeros((n_pts, 3))
        self.fresh = np.zeros((n_pts + 2 * n_slots, 3))
        self.seen = np.zeros_like(self.fresh)
        self.is_seen = np.zeros(len(self.fresh), dtype=np.bool_)
        self.arc = np.zeros(max(n_slots, 1))
        n_ob = max(len(self.obstacle_body), 1)
        self.Ro, self.to = np.zeros((n_ob, 3, 3)), np.zeros((n_ob, 3))
        self.order = np.zeros(max(int(n_wraps.max(initial=0)), 2), dtype=np.int64)
        self.results = np.zeros_like(self.order)
        self.P, self.S, self.out, self.best = np.zeros(3), np.zeros(3), np.zeros(8), np.zeros(13)
        width = int(max((c + 2 * k for c, k in zip(counts, n_wraps)), default=1))
        self.nodes = np.zeros((n_mus, width), dtype=np.int64)
        self.counts = np.zeros(n_mus, dtype=np.int64)
        self.lengths = np.zeros(n_mus)
        self.corr, self.corr_body = np.zeros_like(self.fresh), np.full(len(self.fresh), -1, dtype=np.int64)
        # a muscle's only wrap object, an ellipsoid by OpenSim's planar method: wrapped with its exact gradient
        single = np.repeat(n_wraps == 1, n_wraps)
        self.slot_gradient = (single & (self.slot_kind == _paths.KIND_ELLIPSOID)
                              & (self.slot_method != _ELLIPSOID_GEODESIC)).astype(np.bool_)
        self.slot_grad = np.zeros((max(n_slots, 1), 7))
        # paths whose length mixes wrap passes (OpenSim's stale tangent points, two or more wraps): the tape
        # of their wrap evaluations and the reverse pass's extra point forces (shoulder_pin.kernels.path_adjoint)
        has_vjp = ~((self.slot_kind == _paths.KIND_ELLIPSOID) & (self.slot_method == _ELLIPSOID_GEODESIC))
        self.tape_muscle = np.array([self.stale and k > 1 and bool(has_vjp[g:g + k].all())
                                     for g, k in zip(self.slot_offset[:-1], n_wraps)], dtype=np.bool_)
        n_tape = max(int(sum(self.max_passes * k for k, t in zip(n_wraps, self.tape_muscle) if t)), 1)
        self.version = np.full((len(self.fresh), 2), -1, dtype=np.int64)
        self.arc_version = np.full(max(n_slots, 1), -1, dtype=np.int64)
        self.tape = np.zeros((n_tape, 5), dtype=np.int64)
        self.tape_ends = np.zeros((n_tape, 6))
        self.tape_offset = np.zeros(n_mus + 1, dtype=np.int64)
        self._adj, self._tb, self._vb = np.zeros((n_tape, 7)), np.zeros(3), np.zeros(3)
        self.xf_offset = np.zeros(n_mus + 1, dtype=np.int64)
        self.xf_body = np.zeros(4 * n_tape, dtype=np.int64)
        self.xf_node = np.zeros(4 * n_tape, dtype=np.int64)
        self.xf_pos, self.xf_force = np.zeros((4 * n_tape, 3)), np.zeros((4 * n_tape, 3))
        self._any_tape = bool(self.tape_muscle.any())
        self._grad, self._out = np.zeros(7), np.zeros(7)
        self.arms = np.zeros((11, n_mus))
        self.subtree = np.zeros((3, 3, n_mus))
        self._torque, self._e0, self._e1 = np.zeros((5, 3)), np.zeros(3), np.zeros(3)
        self.f_act, self.f_pas, self.fibre_length = np.zeros(n_mus), np.zeros(n_mus), np.zeros(n_mus)

    def run(self, R: np.ndarray, t: np.ndarray, q_elv: float) -> np.ndarray:
        """All paths for body rotations ``R`` (7, 3, 3) and origins ``t`` (7, 3) [m] in the thorax frame
        and the source's shoulder_elv ``q_elv`` [rad]; returns :attr:`lengths` (m,) [m] (a buffer)."""
        status = _paths.assemble_paths(
            R, t, float(q_elv), self.point_body, self.point_local, self.moving_index, self.moving_lin,
            self.muscle_point_offset, self.muscle_points, self.slot_offset,
            self.slot_kind, self.slot_method, self.slot_axis, self.slot_sign, self.slot_obstacle, self.slot_active,
            self.slot_dims, self.obstacle_body, self.obstacle_rotation, self.obstacle_translation,
            self.stale, self.pass_tol, self.max_passes, self.slot_gradient,
            self.world_rate, self.fresh, self.seen, self.is_seen, self.arc, self.Ro, self.to, self.order,
            self.results, self.P, self.S, self.out, self.best, self.nodes, self.counts, self.lengths,
            self._grad, self.slot_grad, self.tape_muscle, self.version, self.arc_version, self.tape, self.tape_ends,
            self.tape_offset)
        if status != _paths.OK:
            raise WrappingError("muscle path points or lengths are not finite at this posture")
        self.gradients(self.nodes, self.counts, self.seen, self.Ro, self.to, compute=False)
        if self._any_tape:
            _adjoint.path_adjoints(
                self.nodes, self.counts, self.seen, self.n_points, self.node_body, self.tape_muscle, self.tape,
                self.tape_ends, self.tape_offset, self.version, self.arc_version, self.slot_kind, self.slot_method,
                self.slot_axis, self.slot_sign, self.slot_obstacle, self.slot_dims, self.obstacle_body, self.Ro, self.to,
                self._adj, self._tb, self._vb, self.out, self._grad, self.xf_offset, self.xf_body, self.xf_node,
                self.xf_pos, self.xf_force)
        return self.lengths

    def gradients(self, nodes: np.ndarray, counts: np.ndarray, pos: np.ndarray, Ro: np.ndarray, to: np.ndarray,
                  compute: bool = True) -> None:
        """Fill :attr:`corr` / :attr:`corr_body` (:func:`shoulder_pin.kernels.paths.wrap_gradients`) for
        paths ``nodes`` (m, width), ``counts`` (m,), node locations ``pos`` (N, 3) and obstacle frames
        ``Ro`` (O, 3, 3), ``to`` (O, 3) in the thorax frame [m]; ``compute=False``: from the gradients
        :meth:`run` left (its own paths only)."""
        _paths.wrap_gradients(nodes, counts, pos, self.n_points, self.slot_offset, self.slot_gradient, self.slot_method,
                              self.slot_axis, self.slot_sign, self.slot_obstacle, self.slot_dims, self.obstacle_body,
                              Ro, to, self.P, self.S, self._out, self._grad, self.slot_grad, bool(compute),
                              self.corr, self.corr_body)

    def moment_arms(self, joint_rotation: np.ndarray, joint_centre: np.ndarray, joint_child: np.ndarray,
                    forearm_axes: np.ndarray, dqelv_domega: np.ndarray) -> np.ndarray:
        """Moment arms (11, m) [m] of the last :meth:`run` (see :func:`shoulder_pin.kernels.arms.moment_arms`)."""
        _arms.moment_arms(self.nodes, self.counts, self.seen, self.node_body, self.n_points, self.world_rate,
                          self.corr, self.corr_body, self.xf_offset, self.xf_body, self.xf_node, self.xf_pos,
                          self.xf_force, joint_rotation, joint_centre, joint_child, forearm_axes, dqelv_domega,
                          self._torque, self._e0, self._e1, self.arms, self.subtree)
        return self.arms

    def capacity(self, max_force, optimal_length, slack_length, thickness, passive_on: bool) -> tuple[np.ndarray, np.ndarray]:
        """Rigid-tendon ``(f_act, f_pas)`` [N] of the last :meth:`run` (buffers)."""
        _arms.capacity(self.lengths, max_force, optimal_length, slack_length, thickness, bool(passive_on),
                       self.f_act, self.f_pas, self.fibre_length)
        return self.f_act, self.f_pas

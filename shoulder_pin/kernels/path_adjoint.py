"""Compiled reverse pass: the exact length gradient of paths whose length mixes wrap passes.

In a path with two or more wrap objects OpenSim 4.6 iterates its wrap loop, and its length reads each
tangent point where it was FIRST read (a pass may have moved it since) and each arc where the LAST
pass left it (:mod:`shoulder_pin.paths.assemble`). That length is not an envelope: moving a path point moves
the wraps evaluated from it, whose tangent points are the end points of later evaluations, and so on.
:func:`muscle_adjoint` differentiates it exactly, by reverse mode over the tape
:func:`shoulder_pin.kernels.paths.assemble_paths` records (every wrap evaluation a pass kept, with the
versions of its two end nodes):

1. the final length seeds the cotangents: each straight segment's unit vectors on the entries behind
   its two ends' ``seen`` locations, each arc a 1 on the entry behind it;
2. the entries are visited last to first; each one's cotangents ``(t1b, t2b, arcb)`` are turned into
   its end points' by the wrap's vector–Jacobian product (:mod:`shoulder_pin.kernels.wrap_jacobian`,
   :func:`~shoulder_pin.kernels.wrap_ellipsoid_gradient.ellipsoid_wrap_vjp`), in the obstacle's frame:
   the wrap depends on its end points relative to the obstacle, so an end point's cotangent ``c``
   pulls that point's source with ``+c`` and the obstacle's body with ``-c``, at the same place;
3. a source is a path point, or a tangent point of an earlier entry: its cotangent is added to that
   entry's (which is visited later), and its body feels it at the tangent point (the rigid part).

The forces beyond the envelope's (which :func:`shoulder_pin.kernels.arms.moment_arms` already applies
at the final nodes) are written as "extra point forces", muscle by muscle: muscle ``m``'s are rows
``xf_start[m]`` to ``xf_start[m] + xf_count[m]`` of ``xf_body`` (K,), ``xf_node`` (K,) (the path
point, for the latissimus' moving points, or -1), ``xf_pos`` (K, 3) and ``xf_force`` (K, 3) [m, N per
N of tension], thorax frame. An evaluation whose product is undefined (a degenerate wrap, an end point on an ellipsoid)
contributes its envelope only.
"""

from __future__ import annotations

import math

from numba import njit

from shoulder_pin.kernels.records import TAPE_NODES, TAPE_SLOT, TAPE_VERSIONS
from shoulder_pin.kernels.wrap_ellipsoid_gradient import ellipsoid_wrap_vjp_recorded
from shoulder_pin.kernels.wrap_jacobian import jacobian_vjp, sphere_wrap_vjp

__all__ = ["muscle_adjoint"]

_KIND_SPHERE, _KIND_CYLINDER = 0, 1  # as shoulder_pin.kernels.paths.KIND_*


@njit(cache=True)
def _emit(k, body, node, x0, x1, x2, f0, f1, f2, xf_body, xf_node, xf_pos, xf_force):
    xf_body[k], xf_node[k] = body, node
    xf_pos[k, 0], xf_pos[k, 1], xf_pos[k, 2] = x0, x1, x2
    xf_force[k, 0], xf_force[k, 1], xf_force[k, 2] = f0, f1, f2
    return k + 1


@njit(cache=True)
def _seed(adj, version, n_pts, x, f0, f1, f2):
    """Add ``f = dL/d(seen location)`` of tangent node ``x`` to the cotangent of the entry behind it."""
    v = version[x, 1]
    if x < n_pts or v < 0:
        return
    c = 3 * ((x - n_pts) & 1)
    adj[v, c] += f0
    adj[v, c + 1] += f1
    adj[v, c + 2] += f2


@njit(cache=True)
def muscle_adjoint(m, nodes, counts, pos, n_pts, node_body, tape, tape_ends, tape_jac, tape_record, tape_fan,
                   tape_start, tape_count, version,
                   arc_version, slot_kind, slot_method, slot_axis, slot_sign, slot_obstacle, slot_dims, obstacle_body,
                   Ro, to, adj, tb, vb, out, grad, xf_start, xf_count, xf_body, xf_node, xf_pos, xf_force):
    """Fill muscle ``m``'s extra point forces (see the module docstring): rows ``xf_start[m]`` on,
    ``xf_count[m]`` of them.

    ``nodes``/``counts``/``pos`` (= ``seen``), the tape arrays and the obstacle frames ``Ro``, ``to``
    are those :func:`shoulder_pin.kernels.paths.assemble_paths` left (``tape_jac``: the cylinders'
    Jacobians, ``tape_record``/``tape_fan``: the ellipsoids' intermediates, recorded with the wrap;
    muscle ``m``'s tape entries:
    ``tape_start[m]`` on, ``tape_count[m]`` of them); ``adj`` (E, 7) holds the entries' cotangents
    ``[t1b, t2b, arcb]`` (thorax frame); ``tb``, ``vb`` (3,), ``out`` (8,), ``grad`` (7,): scratch.
    Touches only muscle ``m``'s rows, so muscles may run in parallel. Flat arguments, not the records of
    :mod:`shoulder_pin.kernels.records`: it runs inside the path kernel's prange body, where a record
    captured by the loop made the threaded kernel slower.
    """
    k = xf_start[m]
    e0 = tape_start[m]
    e1 = e0 + tape_count[m]
    for e in range(e0, e1):
        for i in range(7):
            adj[e, i] = 0.0
    # 1. the final length: straight segments between seen locations, arcs where the last pass left them
    cnt = counts[m]
    mn = nodes[m]
    for j in range(1, cnt):
        a, b = mn[j - 1], mn[j]
        if a >= n_pts and b >= n_pts and (a - n_pts) >> 1 == (b - n_pts) >> 1:
            v = arc_version[(b - n_pts) >> 1]
            if v >= 0:
                adj[v, 6] += 1.0
            continue
        d0, d1, d2 = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], pos[b, 2] - pos[a, 2]
        n = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not n > 1e-12:
            continue
        d0, d1, d2 = d0 / n, d1 / n, d2 / n
        _seed(adj, version, n_pts, a, -d0, -d1, -d2)
        _seed(adj, version, n_pts, b, d0, d1, d2)
    # 2.-3. the entries, last to first
    for e in range(e1 - 1, e0 - 1, -1):
        if (adj[e, 0] == 0.0 and adj[e, 1] == 0.0 and adj[e, 2] == 0.0 and adj[e, 3] == 0.0
                and adj[e, 4] == 0.0 and adj[e, 5] == 0.0 and adj[e, 6] == 0.0):
            continue
        g = tape[e, TAPE_SLOT]
        ob = slot_obstacle[g]
        for i in range(3):  # cotangents into the obstacle frame: Roᵀ c
            tb[i] = Ro[ob, 0, i] * adj[e, 0] + Ro[ob, 1, i] * adj[e, 1] + Ro[ob, 2, i] * adj[e, 2]
            vb[i] = Ro[ob, 0, i] * adj[e, 3] + Ro[ob, 1, i] * adj[e, 4] + Ro[ob, 2, i] * adj[e, 5]
        P, S = tape_ends[e, 0:3], tape_ends[e, 3:6]
        kind = slot_kind[g]
        if kind == _KIND_SPHERE:
            sphere_wrap_vjp(P, S, slot_dims[g, 0], slot_axis[g], slot_sign[g], tb, vb, adj[e, 6], grad)
        elif kind == _KIND_CYLINDER:  # its Jacobian came with the wrap
            jacobian_vjp(tape_jac[e], tb, vb, adj[e, 6], grad)
        else:  # from the intermediates recorded with the wrap
            ellipsoid_wrap_vjp_recorded(P, S, slot_dims[g], slot_axis[g], slot_sign[g], slot_method[g],
                                        tape_record[e], tape_fan[e], out, grad, tb, vb, adj[e, 6])
        if grad[6] != 1.0:
            continue
        ob_body = obstacle_body[ob]
        for end in range(2):
            x = tape[e, TAPE_NODES + end]
            src = tape[e, TAPE_VERSIONS + end]
            o = 3 * end
            c0 = Ro[ob, 0, 0] * grad[o] + Ro[ob, 0, 1] * grad[o + 1] + Ro[ob, 0, 2] * grad[o + 2]
            c1 = Ro[ob, 1, 0] * grad[o] + Ro[ob, 1, 1] * grad[o + 1] + Ro[ob, 1, 2] * grad[o + 2]
            c2 = Ro[ob, 2, 0] * grad[o] + Ro[ob, 2, 1] * grad[o + 1] + Ro[ob, 2, 2] * grad[o + 2]
            if src >= 0:  # a tangent point of an earlier entry: its cotangent grows
                cs = 3 * ((x - n_pts) & 1)
                adj[src, cs] += c0
                adj[src, cs + 1] += c1
                adj[src, cs + 2] += c2
            if node_body[x] == ob_body:
                continue  # the source moves with the obstacle: the pair cancels
            q0 = to[ob, 0] + Ro[ob, 0, 0] * tape_ends[e, o] + Ro[ob, 0, 1] * tape_ends[e, o + 1] + Ro[ob, 0, 2] * tape_ends[e, o + 2]
            q1 = to[ob, 1] + Ro[ob, 1, 0] * tape_ends[e, o] + Ro[ob, 1, 1] * tape_ends[e, o + 1] + Ro[ob, 1, 2] * tape_ends[e, o + 2]
            q2 = to[ob, 2] + Ro[ob, 2, 0] * tape_ends[e, o] + Ro[ob, 2, 1] * tape_ends[e, o + 1] + Ro[ob, 2, 2] * tape_ends[e, o + 2]
            k = _emit(k, node_body[x], x if x < n_pts else -1, q0, q1, q2, c0, c1, c2,
                      xf_body, xf_node, xf_pos, xf_force)
            k = _emit(k, ob_body, -1, q0, q1, q2, -c0, -c1, -c2, xf_body, xf_node, xf_pos, xf_force)
    xf_count[m] = k - xf_start[m]

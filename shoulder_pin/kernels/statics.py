"""Compiled per-pose fill of the statics QP (the real-time path), in preallocated arrays.

The QP is :func:`shoulder_pin.statics.build_problem`'s; this module only fills the posture-dependent
entries of a layout that one ``build_problem`` call fixed (rows ``S``, variable slices, constant
columns such as reserves). Units: moments N·m, forces N, contact unknowns kN (``contact_unit``).
"""

from __future__ import annotations

import math

from numba import njit

from shoulder_pin.kernels.arms import add_generalized_force
from shoulder_pin.kernels.records import ContactColumns, ContactSurface, JointFrames, PoseTerms, QPArrays, QPLayout

__all__ = ["contact_columns", "fill_qp"]


@njit(cache=True)
def contact_columns(points, surface, frames, out):
    """:func:`_contact_columns` for the records or the plain tuples of their fields (see
    :mod:`shoulder_pin.kernels.records`)."""
    _contact_columns(points, ContactSurface(*surface), JointFrames(*frames), ContactColumns(*out))


@njit(cache=True)
def _contact_columns(points, surface, frames, out):
    """Scapulothoracic contacts TS, AI (``points`` (2, 3), thorax frame) on ``surface`` (a
    :class:`~shoulder_pin.kernels.records.ContactSurface`), with the joint frames ``frames`` (a
    :class:`~shoulder_pin.kernels.records.JointFrames`), into ``out`` (a
    :class:`~shoulder_pin.kernels.records.ContactColumns`): unit normals ``dirs`` (2, 3), generalized forces
    of a unit push ``cols`` (11, 2), and ``allowed`` (2,) where the gap ≤ ``surface.tol`` [m]."""
    centre, rotation, radii, scales = surface.centre, surface.rotation, surface.radii, surface.scales
    normal, cols, dirs, allowed = out.normal, out.cols, out.dirs, out.allowed
    for i in range(2):
        p = points[i]
        d0, d1, d2 = p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]
        s2 = 0.0
        n0 = n1 = n2 = 0.0
        for k in range(3):
            u = (d0 * rotation[0, k] + d1 * rotation[1, k] + d2 * rotation[2, k]) / radii[k]
            s2 += u * u
            w = u / radii[k]
            n0 += rotation[0, k] * w
            n1 += rotation[1, k] * w
            n2 += rotation[2, k] * w
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        normal[0], normal[1], normal[2] = n0 / nn, n1 / nn, n2 / nn
        gap = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * (1.0 - scales[i] / math.sqrt(s2))
        allowed[i] = abs(gap) <= surface.tol
        for k in range(3):
            dirs[i, k] = normal[k]
        for k in range(cols.shape[0]):
            cols[k, i] = 0.0
        add_generalized_force(frames.rotation, frames.centre, frames.child, frames.forearm_axes, surface.scapula, p,
                              normal, out.zero3, cols[:, i])


@njit(cache=True)
def fill_qp(terms, layout, qp):
    """:func:`_fill_qp` for the records or the plain tuples of their fields (see
    :mod:`shoulder_pin.kernels.records`)."""
    _fill_qp(PoseTerms(*terms), QPLayout(*layout), QPArrays(*qp))


@njit(cache=True)
def _fill_qp(terms, layout, qp):
    """Fill the QP ``qp`` (a :class:`~shoulder_pin.kernels.records.QPArrays`) in place from the posture's
    ``terms`` (a :class:`~shoulder_pin.kernels.records.PoseTerms`) and the ``layout`` (a
    :class:`~shoulder_pin.kernels.records.QPLayout`): ``A_full`` (11, n) muscle and contact columns,
    ``b_full`` (11,), the kept rows ``A = S A_full``, ``b = S b_full``, the diagonal of ``H`` and ``g`` for
    the muscles, the contact upper bounds ``ub``, the GH reaction ``F = F0 + G x`` and the cone rows
    ``C x ≤ u`` (cone in the scapula frame).

    ``layout.stress_objective``: True for Σ w (F/σ)² criteria (``scale`` = 1/(PCSA·1 MPa) per muscle, times
    the fibre-length ratio for volume_stress2), False for Σ w a².
    """
    arms, f_act, f_pas, cols, allowed = terms.arms, terms.f_act, terms.f_pas, terms.contact_cols, terms.contact_allowed
    tau_req, tau_ext, subtree_gh, R_scapula = terms.tau_req, terms.tau_ext, terms.subtree_gh, terms.R_scapula
    S, cone_local, w, scale = layout.S, layout.cone_local, layout.weights, layout.scale
    reg_a, contact_unit = layout.reg_a, layout.contact_unit
    A_full, b_full, H, g, A, b, C, u, ub = qp.A_full, qp.b_full, qp.H, qp.g, qp.A, qp.b, qp.C, qp.u, qp.ub
    F0, G = qp.F0, qp.G
    n_rows, m = arms.shape[0], arms.shape[1]
    n = A_full.shape[1]
    for r in range(n_rows):
        acc = tau_req[r] - tau_ext[r]
        for j in range(m):
            A_full[r, j] = arms[r, j] * f_act[j]
            acc -= arms[r, j] * f_pas[j]
        b_full[r] = acc
        A_full[r, m] = cols[r, 0] * contact_unit
        A_full[r, m + 1] = cols[r, 1] * contact_unit
    for i in range(S.shape[0]):
        acc = 0.0
        for r in range(n_rows):
            acc += S[i, r] * b_full[r]
        b[i] = acc
        for j in range(n):
            acc = 0.0
            for r in range(n_rows):
                acc += S[i, r] * A_full[r, j]
            A[i, j] = acc
    for j in range(m):
        if layout.stress_objective:
            s = f_act[j] * scale[j]
            H[j, j] = 2.0 * w[j] * s * s + 2.0 * reg_a
            g[j] = 2.0 * w[j] * f_act[j] * f_pas[j] * scale[j] * scale[j]
        else:
            H[j, j] = 2.0 * w[j] + 2.0 * reg_a
            g[j] = 0.0
    for i in range(2):
        ub[m + i] = math.inf if allowed[i] else 0.0
    for k in range(3):
        acc = terms.gh_load_force[k] - terms.gh_rnea_force[k]
        for j in range(m):
            G[k, j] = subtree_gh[k, j] * f_act[j]
            acc += subtree_gh[k, j] * f_pas[j]
        F0[k] = acc
    for i in range(C.shape[0]):
        r0 = cone_local[i, 0] * R_scapula[0, 0] + cone_local[i, 1] * R_scapula[0, 1] + cone_local[i, 2] * R_scapula[0, 2]
        r1 = cone_local[i, 0] * R_scapula[1, 0] + cone_local[i, 1] * R_scapula[1, 1] + cone_local[i, 2] * R_scapula[1, 2]
        r2 = cone_local[i, 0] * R_scapula[2, 0] + cone_local[i, 1] * R_scapula[2, 1] + cone_local[i, 2] * R_scapula[2, 2]
        for j in range(n):
            C[i, j] = r0 * G[0, j] + r1 * G[1, j] + r2 * G[2, j]
        u[i] = -(r0 * F0[0] + r1 * F0[1] + r2 * F0[2])

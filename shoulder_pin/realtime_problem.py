"""The statics QP of one pose, filled in place: the real-time path of :class:`shoulder_pin.realtime.RealtimeSolver`.

:class:`RealtimeProblem` is :func:`shoulder_pin.statics.build_problem` split in two. The layout (rows
kept, variable slices, bounds, weights, constant columns, the glenoid cone in the scapula frame) is
taken once from a ``build_problem`` call; :meth:`RealtimeProblem.fill` then computes, for a Pinocchio
configuration ``q`` (14,) and loads, everything that depends on the pose — kinematics and RNEA
(Pinocchio), muscle paths, moment arms and capacities (the compiled kernels of
:mod:`shoulder_pin.kernels`), contact columns, the QP arrays and the GH reaction map — into arrays
allocated once. The QP equals ``build_problem``'s to round-off (tested).

Supported options: the QP criteria (stress2, volume_stress2, activation2), every GH cone, every
``sc_axial`` mode, reserves, ``balance_elbow``; passive "off" and "rigid" in the kernels ("equilibrium"
falls back to numpy and allocates); both path modes ("shortest": ~0.8 ms a tick for its geodesic
wraps). Velocities and accelerations are zero (quasi-static control ticks).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from shoulder_pin.errors import ShoulderPinError
from shoulder_pin.glenoid import glenoid_cone
from shoulder_pin.hill import hill_parameters, muscle_capacity
from shoulder_pin.kernels.arms import add_generalized_force
from shoulder_pin.kernels.kinematics import REVOLUTE as _REVOLUTE
from shoulder_pin.kernels.kinematics import SPHERICAL as _SPHERICAL
from shoulder_pin.kernels.kinematics import forward_kinematics
from shoulder_pin.kernels.statics import contact_columns, fill_qp
from shoulder_pin.loads import Load, applied_forces
from shoulder_pin.model import BALL_JOINTS, BODIES, JOINT_CHILD_BODY, Model
from shoulder_pin.paths import GHCoordinates, new_path_workspace
from shoulder_pin.posture import Posture
from shoulder_pin.rhythm import contact_ellipsoid_scales
from shoulder_pin.statics import (
    _CONTACT_UNIT,
    _MPA,
    _REG_A,
    LP_CRITERIA,
    StaticsOptions,
    _weights,
    build_problem,
)

__all__ = ["RealtimeProblem"]

_SCAPULA = BODIES.index("scapula")
_HUMERUS = BODIES.index("humerus")


class RealtimeProblem:
    """Layout + buffers of the pose QP (see the module docstring). Arrays are overwritten by each fill."""

    def __init__(self, model: Model, options: StaticsOptions, reference: Posture | None = None):
        if options.criterion in LP_CRITERIA:
            raise ShoulderPinError("the real-time problem holds the QP criteria: stress2, volume_stress2, activation2")
        self.model, self.options = model, options
        ref = build_problem(model, reference if reference is not None else model.rest_posture, (), options)
        self.template = ref
        qp = ref.qp
        self.n, self.n_eq, self.n_in = qp.n, qp.n_eq, qp.n_in
        self.slices, self.row_names = ref.slices, ref.row_names
        m = model.n_muscles
        self.S = np.ascontiguousarray(ref.row_selection)
        self.A_full = np.array(ref.A_full)  # constant columns (reserves, ligament) stay as built
        self.b_full = np.zeros(model.nv)
        self.H, self.g = np.array(qp.H), np.array(qp.g)
        self.A, self.b = np.array(qp.A), np.array(qp.b)
        self.C, self.l, self.u = np.array(qp.C), np.array(qp.l), np.array(qp.u)
        self.lb, self.ub = np.array(qp.lb), np.array(qp.ub)
        self.F0_gh, self.G_gh = np.zeros(3), np.zeros((3, self.n))
        cone = glenoid_cone(options.gh_stability, np.eye(3), options.cone_facets)
        self.cone_local = np.zeros((0, 3)) if cone is None else np.ascontiguousarray(cone.rows)
        p = hill_parameters(model)
        self._hill = (p.max_isometric_force, p.optimal_fiber_length, p.tendon_slack_length, p.thickness)
        self._lopt = p.optimal_fiber_length
        self.weights = np.ascontiguousarray(_weights(model, options.weights), dtype=float)
        self._stress_scale = 1.0 / (p.pcsa * _MPA)
        self.scale = self._stress_scale.copy()
        self.stress_objective = options.criterion in ("stress2", "volume_stress2")
        self.passive_on = options.passive != "off"
        # kinematics buffers
        self.pm = model.pin_spherical
        self.data = self.pm.createData()
        self._zero_v = np.zeros(model.nv)
        self._q = np.zeros(self.pm.nq)
        self._frames_current = False
        # compiled kinematics: the body frames (BODIES order), then the TS and AI contact landmarks
        pm = self.pm
        e = model.thoracic_ellipsoid
        frames = [pm.frames[model.frame_ids[n]] for n in (*BODIES, *e.landmarks)]
        self._fk = (np.array(pm.parents, dtype=np.int64),
                    np.array([_SPHERICAL if pm.joints[i].nq == 4 else _REVOLUTE for i in range(pm.njoints)], dtype=np.int64),
                    np.array([pm.joints[i].idx_q for i in range(pm.njoints)], dtype=np.int64),
                    np.array([np.asarray(pm.joints[i].extract().axis, float) if pm.joints[i].nq == 1 and i > 0
                              else np.zeros(3) for i in range(pm.njoints)]),
                    np.array([pm.jointPlacements[i].rotation for i in range(pm.njoints)]),
                    np.array([pm.jointPlacements[i].translation for i in range(pm.njoints)]),
                    np.array([f.parentJoint for f in frames], dtype=np.int64),
                    np.array([f.placement.rotation for f in frames]), np.array([f.placement.translation for f in frames]))
        self._joint_R_all, self._joint_t_all = np.zeros((pm.njoints, 3, 3)), np.zeros((pm.njoints, 3))
        self._frame_R, self._frame_t = np.zeros((len(frames), 3, 3)), np.zeros((len(frames), 3))
        self._fk_work = np.zeros((2, 3, 3))
        nb = len(BODIES)
        self.R, self.t = self._frame_R[:nb], self._frame_t[:nb]  # views: filled by the kinematics kernel
        self.contact_points = self._frame_t[nb:nb + 2]
        self.joint_R, self.joint_c = self._joint_R_all[1:6], self._joint_t_all[1:6]
        self.joint_child = np.array(JOINT_CHILD_BODY, dtype=np.int64)
        self.forearm_axes = np.array([np.asarray(self.pm.joints[J].extract().axis, float) for J in (4, 5)])
        self.R_gh = np.zeros((3, 3))
        self.ws = new_path_workspace(model, options.path_mode)  # its own buffers: the tick reads them after the run
        self.gh = GHCoordinates(model)
        self._ellipsoid = (np.asarray(e.centre, float), np.ascontiguousarray(e.rotation, dtype=float),
                           np.asarray(e.radii, float), np.asarray(contact_ellipsoid_scales(model), float))
        self.cols, self.dirs = np.zeros((model.nv, 2)), np.zeros((2, 3))
        self.allowed = np.zeros(2, dtype=np.bool_)
        self._normal, self._zero3 = np.zeros(3), np.zeros(3)
        self.tau_req, self.tau_ext = np.zeros(model.nv), np.zeros(model.nv)
        self.gh_rnea, self.gh_load = np.zeros(3), np.zeros(3)
        self._gh_joint = self.pm.getJointId("gh")
        self.body_weight = ref.body_weight
        self.m = m

    def fill(self, q: np.ndarray, loads: Sequence[Load] = ()) -> None:
        """Fill every array for the spherical configuration ``q`` (14,) and ``loads`` (thorax frame)."""
        self.kinematics(q)
        self.paths()
        self.moment_arms()
        self.capacity()
        self.assemble(loads)

    # the stages of fill(), in order (separate for the benchmark)
    def kinematics(self, q: np.ndarray) -> None:
        """RNEA gravity torques (Pinocchio) at ``q``; body, contact and joint frames (compiled); GH coordinates."""
        pm, data = self.pm, self.data
        self._q[:] = q
        self._frames_current = False
        self.tau_req[:] = pin.rnea(pm, data, q, self._zero_v, self._zero_v)  # gravity; fills data.f (joint frames)
        forward_kinematics(q, *self._fk, self._joint_R_all, self._joint_t_all, self._frame_R, self._frame_t,
                           self._fk_work)
        R = self.R
        np.matmul(R[_SCAPULA].T, R[_HUMERUS], out=self.R_gh)
        self.q_gh, self.gh_rates = self.gh(self.R_gh)

    def pinocchio_data(self) -> pin.Data:
        """Pinocchio data with every joint and frame placement of the last :meth:`kinematics` call."""
        if not self._frames_current:
            pin.framesForwardKinematics(self.pm, self.data, self._q)
            self._frames_current = True
        return self.data

    def paths(self) -> np.ndarray:
        """Muscle paths (compiled), each muscle's moment arms and subtree forces with it; returns the
        lengths (m,) [m]."""
        return self.ws.run(self.R, self.t, self.q_gh[1], self._joint_frames())

    def _joint_frames(self) -> tuple:
        return self.joint_R, self.joint_c, self.joint_child, self.forearm_axes, self.gh_rates[1]

    def moment_arms(self) -> np.ndarray:
        """Moment arms (11, m) [m] and the per-joint subtree forces of the last paths (computed by
        :meth:`paths` already; otherwise here)."""
        if self.ws.arms_current:
            return self.ws.arms
        return self.ws.moment_arms(*self._joint_frames())

    def capacity(self) -> None:
        """``f_act``, ``f_pas`` (m,) [N] of the last paths."""
        ws = self.ws
        if self.options.passive == "equilibrium":
            _f_act, f_pas = muscle_capacity(self.model, ws.lengths, "equilibrium")  # f_act: the kernel's (rigid)
            ws.capacity(*self._hill, False)
            ws.f_pas[:] = f_pas
        else:
            ws.capacity(*self._hill, self.passive_on)
        if self.options.criterion == "volume_stress2":
            np.multiply(self._stress_scale, ws.fibre_length, out=self.scale)
            self.scale /= self._lopt

    def assemble(self, loads: Sequence[Load] = ()) -> None:
        """Loads, scapulothoracic contacts and the QP arrays (compiled fill)."""
        data, ws, R = self.data, self.ws, self.R
        self.tau_ext[:] = 0.0
        self.gh_load[:] = 0.0
        if loads:
            data = self.pinocchio_data()  # the loads' points
            for body, point, force, couple in applied_forces(self.model, data, tuple(loads)):
                add_generalized_force(self.joint_R, self.joint_c, self.joint_child, self.forearm_axes, body,
                                      point, force, couple, self.tau_ext)
                if body >= _HUMERUS:
                    self.gh_load += force
        centre, rot, radii, scales = self._ellipsoid
        contact_columns(self.contact_points, centre, rot, radii, scales, self.options.contact_tolerance, _SCAPULA,
                        self.joint_R, self.joint_c, self.joint_child, self.forearm_axes, self._zero3, self._normal,
                        self.cols, self.dirs, self.allowed)
        # RNEA's force through the GH joint, from its joint frame (data.f) to the thorax frame
        np.matmul(self.joint_R[BALL_JOINTS.index("gh")], data.f[self._gh_joint].linear, out=self.gh_rnea)
        fill_qp(ws.arms, ws.f_act, ws.f_pas, self.cols, self.allowed, self.tau_req, self.tau_ext, self.S, ws.subtree[2],
                self.gh_rnea, self.gh_load, self.cone_local, R[_SCAPULA], self.weights, self.scale, _REG_A,
                _CONTACT_UNIT, self.stress_objective, self.A_full, self.b_full, self.H, self.g, self.A, self.b,
                self.C, self.u, self.ub, self.F0_gh, self.G_gh)

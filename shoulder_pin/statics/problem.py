"""The pose problem as data: :class:`StaticProblem`, what every solve of one pose starts from.

It is made by the compiled fill (:class:`shoulder_pin.statics.layout.PoseQP`, the one builder the
library uses) or by the numpy reference (:func:`shoulder_pin.statics.reference.build_problem_reference`,
which the tests hold the fill to). Frames: the thorax frame unless a field says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from shoulder_pin.solvers import QPProblem
from shoulder_pin.statics.options import StaticsOptions

__all__ = ["StaticProblem"]


@dataclass(frozen=True, eq=False)
class StaticProblem:
    """One pose's problem: the QP (or LP) data and the affine maps needed for the outputs."""

    options: StaticsOptions
    qp: QPProblem
    row_names: tuple[str, ...]
    n_muscles: int
    slices: dict[str, slice]
    f_act: np.ndarray  # (m,) [N]
    f_pas: np.ndarray  # (m,) [N]
    A_full: np.ndarray  # (11, n): all generalized-force rows of the unknowns
    b_full: np.ndarray  # (11,)
    sc_axis: np.ndarray  # clavicle long axis, clavicle frame
    reactions: dict[str, tuple[np.ndarray, np.ndarray]]  # joint → (F0 (3,), G (3, n)): F = F0 + G x, thorax
    bone_rotations: dict[str, np.ndarray]
    glenoid_axis: np.ndarray  # thorax frame
    body_weight: float  # [N]
    lp_cost: np.ndarray | None = None  # for the LP criteria
    lp_ub: tuple[np.ndarray, np.ndarray] | None = None
    b_load: np.ndarray | None = None  # part of qp.b due to the external loads (scale s: b = b0 + s b_load)
    u_load: np.ndarray | None = None  # part of qp.u due to the external loads
    row_selection: np.ndarray | None = None  # S: kept rows = S @ (11 generalized-force rows)
    cone_rows: np.ndarray | None = None  # K (N, 3): K @ F_GH ≤ 0 [thorax frame], None without a cone
    # OpenSim's ST and SC joint constraints at this pose (a JointConstraintWrenches), with
    # scapula_joint="opensim" or sc_axial="opensim" (formulation="rmr"); None otherwise
    joint_wrenches: Any = None

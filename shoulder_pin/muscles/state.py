"""The muscles at one posture: lengths, moment arms and Hill capacities from one compiled pass.

:func:`muscle_state` runs the compiled path stage once per posture — OpenSim's wrapping, the exact
gradient of every length and the moment arms (:mod:`shoulder_pin.kernels`) — and the Hill capacities,
into buffers of a :class:`~shoulder_pin.model.data.ShoulderData`, and keeps the result for that posture, so
``model.muscle_lengths(p)``, ``model.moment_arms(p)`` and ``model.muscle_capacity(p)`` on the same
posture share one computation (the model API of :class:`~shoulder_pin.shoulder.ShoulderModel`). The
results equal :func:`shoulder_pin.paths.assemble.compute_paths`, :func:`shoulder_pin.paths.arms.moment_arms`
and :func:`shoulder_pin.muscles.hill.muscle_capacity` to round-off (``tests/test_compiled_stage.py``).

Frames and units: lengths [m]; moment arms −∂L/∂v [m], rows SC x,y,z, AC x,y,z, GH x,y,z (child body
frames), elbow flexion, pronation–supination; forces [N].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoulder_pin.errors import PostureError, UnknownNameError
from shoulder_pin.model.data import ShoulderData
from shoulder_pin.model.frozen import BODIES, Model
from shoulder_pin.muscles.hill import PASSIVE_MODES, hill_parameters, muscle_capacity
from shoulder_pin.paths.assemble import PATH_MODES, GHCoordinates, new_path_workspace
from shoulder_pin.paths.frames import CompiledKinematics
from shoulder_pin.posture.pose import Posture

__all__ = ["MuscleState", "muscle_state"]

_SCAPULA, _HUMERUS = BODIES.index("scapula"), BODIES.index("humerus")


@dataclass(frozen=True)
class MuscleState:
    """Read-only views of one posture's muscle quantities (valid until the next :func:`muscle_state` call
    with the same data and path mode for another posture; copy what you keep).

    Attributes:
        lengths: (m,) muscle–tendon lengths [m].
        moment_arms: (11, m) −∂L/∂v [m] (see the module docstring for the rows).
        f_act: (m,) active capacity [N] (force at full activation, minus passive).
        f_pas: (m,) passive force [N] (0 with ``passive="off"``).
    """

    lengths: np.ndarray
    moment_arms: np.ndarray
    f_act: np.ndarray
    f_pas: np.ndarray


class _StateBuffers:
    """One path mode's workspace and the key of the posture it holds."""

    def __init__(self, model: Model, mode: str):
        self.ws = new_path_workspace(model, mode)
        self.key: bytes | None = None
        self.passive: str | None = None
        self.fk = CompiledKinematics(model)
        self.gh = GHCoordinates(model)
        self.R_gh = np.zeros((3, 3))
        self.views: MuscleState | None = None


def muscle_state(model: Model, posture: Posture, mode: str = "opensim", passive: str = "off",
                 data: ShoulderData | None = None) -> MuscleState:
    """Lengths, moment arms (11 rows) and capacities at ``posture`` (one compiled pass, kept per posture).

    ``mode``: a path mode of :data:`shoulder_pin.paths.assemble.PATH_MODES`; ``passive``: "off" (the statics'
    default), "rigid" (compiled) or "equilibrium" (the fibre–tendon equilibrium, numpy; see
    :mod:`shoulder_pin.muscles.hill`). ``data``: where to compute (default: the calling thread's).
    """
    if not isinstance(posture, Posture):
        raise PostureError(f"posture: a shoulder_pin.Posture, got {type(posture).__name__}")
    if mode not in PATH_MODES:
        raise UnknownNameError("path mode", mode, PATH_MODES)
    if passive not in PASSIVE_MODES:
        raise UnknownNameError("passive mode", passive, PASSIVE_MODES)
    data = model.thread_data() if data is None else data.check(model)
    buf = data.buffer(("muscle_state", mode), lambda: _StateBuffers(model, mode))
    q = posture.q
    key = q.tobytes()
    ws = buf.ws
    if key != buf.key:
        buf.key = None  # invalid until the run below succeeds
        fk = buf.fk
        fk.run(q)  # compiled: bodies and joints, no Pinocchio call
        np.matmul(fk.R[_SCAPULA].T, fk.R[_HUMERUS], out=buf.R_gh)
        q_gh, rates = buf.gh(buf.R_gh, posture)
        ws.run(fk.R, fk.t, q_gh[1], (fk.joint_R, fk.joint_c, fk.joint_child, fk.forearm_axes, rates[1]))
        buf.key, buf.passive = key, None
    if passive != buf.passive:
        p = hill_parameters(model)
        ws.capacity(p.max_isometric_force, p.optimal_fiber_length, p.tendon_slack_length, p.thickness,
                    passive == "rigid")
        if passive == "equilibrium":
            f_act, f_pas = muscle_capacity(model, ws.lengths, "equilibrium")
            ws.f_act[:], ws.f_pas[:] = f_act, f_pas
        buf.passive = passive
        buf.views = None
    if buf.views is None:
        views = [ws.lengths.view(), ws.arms.view(), ws.f_act.view(), ws.f_pas.view()]
        for v in views:
            v.flags.writeable = False
        buf.views = MuscleState(*views)
    return buf.views

"""The model stage, at the bottom of the data flow: the frozen :class:`Model` (files → Pinocchio models and
muscle data, :mod:`.frozen`), what computations write (:class:`ShoulderData`, :mod:`.data`) and the
model files (:mod:`.io`: the OpenSim importer, the URDF and muscle-file readers).
"""


from shoulder_pin.model.data import (  # noqa: F401
    ShoulderData,
)
from shoulder_pin.model.frozen import (  # noqa: F401
    BALL_JOINTS,
    BODIES,
    DEFAULT_BODY_MASS_KG,
    JOINT_CHILD_BODY,
    BallJoint,
    FixedPoint,
    Model,
    MovingPoint,
    Muscle,
    Obstacle,
    ThoracicEllipsoid,
    WrapSpec,
    default_model_files,
)

__all__ = [
    "BALL_JOINTS",
    "BODIES",
    "BallJoint",
    "DEFAULT_BODY_MASS_KG",
    "FixedPoint",
    "JOINT_CHILD_BODY",
    "Model",
    "MovingPoint",
    "Muscle",
    "Obstacle",
    "ShoulderData",
    "ThoracicEllipsoid",
    "WrapSpec",
    "default_model_files",
]

"""shoulder_pin: shoulder muscle load sharing and optimal load orientation on Pinocchio + ProxSuite.

Quick start::

    import shoulder_pin as sp
    model = sp.load_model()                      # packaged Seth et al. 2019 model
    posture = model.rhythm_posture(90, plane=30)  # humerothoracic angles [deg]
    print(model.landmark(posture, "centelbow"))   # elbow centre in the thorax frame [m]
"""

from shoulder_pin.errors import (
    InfeasibleLoadError,
    ModelFileError,
    PostureError,
    ShoulderPinError,
    SolverError,
    UnknownNameError,
    WrappingError,
)
from shoulder_pin.io.opensim import import_osim
from shoulder_pin.posture import Posture, isb_angles, posture_from_isb, posture_from_q, posture_from_rotations
from shoulder_pin.rhythm import rhythm_posture
from shoulder_pin.shoulder import ShoulderModel, load_model

__version__ = "0.1.0"

__all__ = [
    "InfeasibleLoadError",
    "ModelFileError",
    "Posture",
    "PostureError",
    "ShoulderModel",
    "ShoulderPinError",
    "SolverError",
    "UnknownNameError",
    "WrappingError",
    "__version__",
    "import_osim",
    "isb_angles",
    "load_model",
    "posture_from_isb",
    "posture_from_q",
    "posture_from_rotations",
    "rhythm_posture",
]

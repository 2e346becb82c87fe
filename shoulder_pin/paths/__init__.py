"""The muscle-path stage: paths with OpenSim's wrapping (:mod:`.assemble`, run by the compiled kernels of
:mod:`shoulder_pin.kernels`), moment arms −∂L/∂v (:mod:`.arms`), and the numpy reference the
kernels are held to (:mod:`.reference`).
"""


from shoulder_pin.paths.arms import (  # noqa: F401
    JOINT_ROWS,
    moment_arms,
    moment_arms_from_paths,
    moment_arms_joint_angles,
    point_forces,
)
from shoulder_pin.paths.assemble import (  # noqa: F401
    PATH_MODES,
    MusclePaths,
    PathPlan,
    compute_paths,
    muscle_lengths,
    new_path_workspace,
    path_plan,
    path_workspace,
)

__all__ = [
    "JOINT_ROWS",
    "MusclePaths",
    "PATH_MODES",
    "PathPlan",
    "compute_paths",
    "moment_arms",
    "moment_arms_from_paths",
    "moment_arms_joint_angles",
    "muscle_lengths",
    "new_path_workspace",
    "path_plan",
    "path_workspace",
    "point_forces",
]

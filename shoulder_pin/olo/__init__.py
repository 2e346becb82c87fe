"""The optimal-load-orientation study: orientation sweeps, OLOs and clusters (:mod:`.sweeps`), curve analysis
(:mod:`.curves`), checkpointed studies (:mod:`.study`) and their reports (:mod:`.report`).
"""


from shoulder_pin.olo.curves import (  # noqa: F401
    CircularFit,
    OLOError,
    OLOResult,
    circular_mean_deg,
    circular_moving_average,
    circular_regression,
    circular_spread_deg,
    mean_olo_deg,
    optimal_load_orientation_curve,
)
from shoulder_pin.olo.report import (  # noqa: F401
    olo_report,
    training_report,
)
from shoulder_pin.olo.study import (  # noqa: F401
    CheckpointWarning,
    StudyError,
    StudyResult,
    run_olo_study,
)
from shoulder_pin.olo.sweeps import (  # noqa: F401
    DEFAULT_MASSES,
    OLOCluster,
    OrientationSweep,
    TrainingComparison,
    curve_olo,
    group_activation,
    load_directions,
    load_frame,
    olo_cluster,
    optimal_load_orientation,
    orientation_sweep,
    orientations,
    sweep_many,
    sweeps_of_problem,
    training_comparison,
)

__all__ = [
    "CheckpointWarning",
    "CircularFit",
    "DEFAULT_MASSES",
    "OLOCluster",
    "OLOError",
    "OLOResult",
    "OrientationSweep",
    "StudyError",
    "StudyResult",
    "TrainingComparison",
    "circular_mean_deg",
    "circular_moving_average",
    "circular_regression",
    "circular_spread_deg",
    "curve_olo",
    "group_activation",
    "load_directions",
    "load_frame",
    "mean_olo_deg",
    "olo_cluster",
    "olo_report",
    "optimal_load_orientation",
    "optimal_load_orientation_curve",
    "orientation_sweep",
    "orientations",
    "run_olo_study",
    "sweep_many",
    "sweeps_of_problem",
    "training_comparison",
    "training_report",
]

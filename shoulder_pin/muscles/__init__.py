"""The muscle stage: Hill-type capacities (:mod:`.hill`) and one posture's lengths, moment arms and
capacities from one compiled pass (:mod:`.state`).
"""


from shoulder_pin.muscles.hill import (  # noqa: F401
    PASSIVE_MODES,
    SPECIFIC_TENSION_PA,
    HillParameters,
    active_force_length,
    fibre_state,
    hill_parameters,
    muscle_capacity,
    passive_force_length,
    tendon_force_length,
)
from shoulder_pin.muscles.state import (  # noqa: F401
    MuscleState,
    muscle_state,
)

__all__ = [
    "HillParameters",
    "MuscleState",
    "PASSIVE_MODES",
    "SPECIFIC_TENSION_PA",
    "active_force_length",
    "fibre_state",
    "hill_parameters",
    "muscle_capacity",
    "muscle_state",
    "passive_force_length",
    "tendon_force_length",
]

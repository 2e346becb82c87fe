"""The real-time face of the statics: :class:`RealtimeSolver` for control loops and :func:`solve_batch`
(:mod:`.solver`).
"""


from shoulder_pin.realtime.solver import (  # noqa: F401
    ACTIVE_SET_MAX_CHANGES,
    ACTIVE_SET_TOL,
    RealtimeResult,
    RealtimeSolver,
    solve_batch,
)

__all__ = [
    "ACTIVE_SET_MAX_CHANGES",
    "ACTIVE_SET_TOL",
    "RealtimeResult",
    "RealtimeSolver",
    "solve_batch",
]

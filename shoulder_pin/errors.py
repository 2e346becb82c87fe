"""Exception types of shoulder_pin.

Every error the library raises on bad input derives from :class:`ShoulderPinError`, so callers can
catch one type; the subclasses say which stage refused the input. Messages name what was wrong and
what is valid.
"""

from __future__ import annotations

__all__ = [
    "InfeasibleLoadError",
    "ModelFileError",
    "PostureError",
    "ShoulderPinError",
    "ShoulderPinWarning",
    "SolverError",
    "UnknownNameError",
    "WrappingError",
]


class ShoulderPinError(Exception):
    """Base class of every error shoulder_pin raises on purpose."""


class ShoulderPinWarning(UserWarning):
    """Base class of the warnings shoulder_pin issues (the command line prints them as one line each)."""


class ModelFileError(ShoulderPinError):
    """A model file is missing, unreadable, or does not follow its schema."""


class UnknownNameError(ShoulderPinError, KeyError):
    """A muscle, body, landmark, joint or option name is not known; the message lists the valid ones."""

    def __init__(self, kind: str, name: object, valid: "list[str] | tuple[str, ...]"):
        self.kind = kind
        self.name = name
        self.valid = tuple(valid)
        shown = ", ".join(self.valid)
        super().__init__(f"unknown {kind} {name!r}; valid {kind} names are: {shown}")

    def __str__(self) -> str:  # KeyError would add quotes around the message
        return self.args[0]


class PostureError(ShoulderPinError, ValueError):
    """A posture is not finite, not a rotation, out of range, or inconsistent."""


class WrappingError(ShoulderPinError):
    """A muscle path cannot be computed (a via point lies inside an obstacle, no tangent exists)."""


class SolverError(ShoulderPinError):
    """A QP back-end is unknown, not installed, or failed in a way that is not infeasibility."""


class InfeasibleLoadError(ShoulderPinError):
    """The muscles cannot balance the load at this posture (raised only where a result is required)."""

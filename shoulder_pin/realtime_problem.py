"""Compatibility name: the pose QP's layout and compiled fill live in :mod:`shoulder_pin.statics.layout`."""

from shoulder_pin.statics.layout import PoseQP, RealtimeProblem

__all__ = ["PoseQP", "RealtimeProblem"]

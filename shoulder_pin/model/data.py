"""What a computation writes, apart from the model: :class:`ShoulderData` (Pinocchio's model/data split).

A :class:`~shoulder_pin.model.frozen.Model` is read-only after construction and may be shared by any number
of threads. Everything an algorithm overwrites while it runs — Pinocchio's ``pin.Data``, the compiled
path stage's workspaces, the GH-coordinate buffers, the pose QP's arrays and its active-set state —
lives in a :class:`ShoulderData` made by :meth:`Model.create_data`::

    data = model.create_data()            # one per thread (or per controller)
    paths = compute_paths(model, posture, data=data)
    sol = solve(model, posture, loads, data=data)

Every algorithm takes ``(model, data, ...)``; the convenience forms without ``data`` use
:meth:`Model.thread_data`, a data object private to the calling thread, so two threads never share
one unless the caller passes the same object to both. One data object must not be used by two threads
at the same time.

Each stage keeps its own buffers in the data object under a key of its own (:meth:`ShoulderData.buffer`),
created on first use, so this module, at the bottom of the data flow, knows nothing of the stages above.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

import pinocchio as pin

if TYPE_CHECKING:  # pragma: no cover
    from shoulder_pin.model.frozen import Model

__all__ = ["ShoulderData"]

T = TypeVar("T")


class ShoulderData:
    """The mutable state of computations on one :class:`~shoulder_pin.model.frozen.Model`.

    Attributes:
        model: the model this data belongs to (a data object is never used with another model).
        pin: Pinocchio data of the model's spherical chain (``model.pin_spherical``); forward kinematics
            writes its joint and frame placements (thorax frame, m).
    """

    __slots__ = ("_buffers", "model", "pin")

    def __init__(self, model: Model):
        self.model = model
        self.pin: pin.Data = model.pin_spherical.createData()
        self._buffers: dict[Any, Any] = {}

    def buffer(self, key: Any, factory: Callable[[], T]) -> T:
        """The stage buffer stored under ``key``, made by ``factory()`` on first use (e.g. a path workspace)."""
        value = self._buffers.get(key)
        if value is None:
            value = self._buffers[key] = factory()
        return value

    def check(self, model: Model) -> ShoulderData:
        """``self`` if it belongs to ``model``; a :class:`~shoulder_pin.errors.ShoulderPinError` otherwise."""
        if self.model is not model:
            from shoulder_pin.errors import StateError

            raise StateError("this ShoulderData belongs to another model; make one with model.create_data()")
        return self

    def __repr__(self) -> str:
        return f"ShoulderData(model={self.model.urdf_path.name!r}, buffers={sorted(map(str, self._buffers))})"

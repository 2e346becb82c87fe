"""The numpy reference of the path stage: OpenSim 4.6's wrap rules written out in numpy (sphere, cylinder,
ellipsoid; :mod:`.wrapping`, :mod:`.wrap_ellipsoid`). The compiled kernels of :mod:`shoulder_pin.kernels` port
them point by point and are tested against them to round-off; the library computes with the kernels.
"""

from shoulder_pin.model.data import ShoulderData
from shoulder_pin.model.frozen import Model
from shoulder_pin.posture.pose import Posture


def compute_paths_reference(model: Model, posture: Posture, mode: str = "opensim", *,
                            data: ShoulderData | None = None):  # -> shoulder_pin.paths.MusclePaths
    """:func:`shoulder_pin.paths.compute_paths` computed by the numpy reference (for tests and checks)."""
    from shoulder_pin.paths.assemble import reference_paths

    return reference_paths(model, posture, mode, data=data)


__all__ = ["compute_paths_reference"]

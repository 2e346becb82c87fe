"""The numpy reference of the path stage: OpenSim 4.6's wrap rules written out in numpy (sphere, cylinder,
ellipsoid; :mod:`.wrapping`, :mod:`.wrap_ellipsoid`). The compiled kernels of :mod:`shoulder_pin.kernels` port
them point by point and are tested against them to round-off; the library computes with the kernels.
"""

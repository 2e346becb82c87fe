"""Compiled (numba) kernels of the hot path: wrapping, path assembly, moment arms, Hill capacity, the QP fill.

The numpy modules (:mod:`shoulder_pin.paths.reference.wrapping`, :mod:`shoulder_pin.paths.reference.wrap_ellipsoid`,
:mod:`shoulder_pin.paths.assemble`, :mod:`shoulder_pin.muscles.hill`, :func:`shoulder_pin.statics.build_problem`) stay the
readable reference and hold what runs off the hot path (drawing, the equilibrium passive mode, LP
criteria); the kernels compute the same numbers point by point without numpy temporaries (both path
modes, "opensim" and "shortest") and are tested against the reference to round-off. Modules: wrapping
(``wrap_sphere_cylinder``, ``wrap_ellipsoid``) and its derivatives (``wrap_ellipsoid_gradient``,
``wrap_jacobian``), ``paths`` (OpenSim's wrap loop, one muscle per iteration, serial or threaded),
``path_adjoint`` (the reverse pass of two-wrap paths), ``arms`` (moment arms, capacity, generalized
forces), ``gh`` (the source's GH coordinates), ``kinematics`` (joint and frame placements),
``statics`` (contacts and the QP fill), ``records`` (the kernels' arguments as named records, the
scratch buffers' column layouts), ``workspace`` (plan arrays, buffers, the thread choice).

Every kernel is ``@njit(cache=True)``: the first call on a machine compiles them (about a minute in all)
and caches the machine code in ``__pycache__`` beside the modules; later processes load it in
under a second. numba keys a cache entry on its own file only, so a kernel calling a kernel of another file
would keep stale code after that file changes: :func:`_invalidate_stale_cache` below drops every
kernel cache when any kernel source changed (a stamp of their hashes), before anything compiles.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def _invalidate_stale_cache() -> None:
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for src in sorted(here.glob("*.py")):
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    stamp_value = digest.hexdigest()
    cache = here / "__pycache__"
    stamp = cache / "kernels.stamp"
    try:
        if stamp.is_file() and stamp.read_text() == stamp_value:
            return
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(stamp_value)
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        pass


_invalidate_stale_cache()

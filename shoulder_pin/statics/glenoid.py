"""Glenoid geometry and the GH stability cone as linear inequalities.

Glenoid frame (scapula body frame): the axis ``n`` points from the glenoid centre out to the humeral
head centre; ``s`` is the scapula's Y axis (superior) made orthogonal to ``n``; ``a = s × n`` points
anteriorly. The direction comes from the ``Glenoid_Center`` marker and GH centre of the subject-scaled
copy of the same model shipped with the RMR solver (Belli et al. 2023, CC BY 4.0): glenoid centre
(−0.028275, −0.036419, −0.019079) m, GH centre (−0.008325, −0.032770, 0.008594) m, scapula frame. Its
``Glenoid_Edge`` marker gives the RMR solver's circular cone: the angle at the humeral head centre between
the glenoid centre and the glenoid edge, 19.03° (its ``get_glenoid_status``; an earlier release used
atan(11.3 mm / 34.3 mm) = 18.2°, the angle at the glenoid centre).

Cones (the force F of the humerus on the glenoid, compression C = −F·n ≥ 0, shear F·s, F·a):

* ``"kian2019"``: ellipse of shear/compression ratios 0.61 superior–inferior and 0.34
  anterior–posterior (half-angles 31.4° and 18.8°; Kian et al. 2019, after Lippitt & Matsen 1993);
* ``"rmr"``: the RMR solver's circle of 19.03°;
* ``"none"``: no constraint.

The ellipse is replaced by an inscribed polygon of ``facets`` sides (inner approximation, so a
feasible force is always inside the true cone): row k is
``(cos θ_k / A) F·s + (sin θ_k / B) F·a + cos(π/N) F·n ≤ 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoulder_pin.errors import OptionError, UnknownNameError

__all__ = ["GH_CONES", "GlenoidCone", "glenoid_axes", "glenoid_cone"]

_GLENOID_CENTRE_RMR = np.array([-0.028274890797256161, -0.036418712005872468, -0.019079392941182494])
_GH_CENTRE_RMR = np.array([-0.0083245245186914282, -0.032770446729409215, 0.0085935842954960595])
_GLENOID_EDGE_RMR = np.array([-0.034365386684743454, -0.041114643316494053, -0.010873617727058225])
_TO_CENTRE, _TO_EDGE = _GLENOID_CENTRE_RMR - _GH_CENTRE_RMR, _GLENOID_EDGE_RMR - _GH_CENTRE_RMR
_RMR_HALF_ANGLE = float(np.arccos(_TO_CENTRE @ _TO_EDGE / (np.linalg.norm(_TO_CENTRE) * np.linalg.norm(_TO_EDGE))))

#: cone name → (superior–inferior, anterior–posterior) shear/compression ratio, or None for no cone
GH_CONES: dict[str, tuple[float, float] | None] = {
    "kian2019": (0.61, 0.34),
    "rmr": (float(np.tan(_RMR_HALF_ANGLE)), float(np.tan(_RMR_HALF_ANGLE))),
    "none": None,
}


def glenoid_axes() -> np.ndarray:
    """Columns (n, s, a): glenoid axis, superior, anterior, in the scapula body frame (read-only, cached)."""
    return _GLENOID_AXES


def _glenoid_axes() -> np.ndarray:
    n = _GH_CENTRE_RMR - _GLENOID_CENTRE_RMR
    n /= np.linalg.norm(n)
    s = np.array([0.0, 1.0, 0.0]) - n[1] * n
    s /= np.linalg.norm(s)
    return np.column_stack([n, s, np.cross(s, n)])


_GLENOID_AXES = _glenoid_axes()
_GLENOID_AXES.setflags(write=False)


@dataclass(frozen=True)
class GlenoidCone:
    """A polyhedral cone: ``rows @ F ≤ 0`` keeps F (thorax frame) inside; ``name`` and ratios for reports."""

    name: str
    ratios: tuple[float, float]
    rows: np.ndarray  # (N, 3) in the thorax frame


def glenoid_cone(name: str, scapula_rotation: np.ndarray, facets: int = 16) -> GlenoidCone | None:
    """The named cone at the current scapula orientation (``None`` for ``"none"``)."""
    if name not in GH_CONES:
        raise UnknownNameError("glenoid cone", name, tuple(GH_CONES))
    ratios = GH_CONES[name]
    if ratios is None:
        return None
    if facets < 4:
        raise OptionError(f"cone_facets: an integer ≥ 4, got {facets!r}")
    axes = scapula_rotation @ glenoid_axes()
    n, s, a = axes[:, 0], axes[:, 1], axes[:, 2]
    theta = 2 * np.pi * np.arange(facets) / facets
    rows = (np.cos(theta)[:, None] / ratios[0]) * s + (np.sin(theta)[:, None] / ratios[1]) * a \
        + np.cos(np.pi / facets) * n
    return GlenoidCone(name, ratios, rows)

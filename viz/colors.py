"""Colours of the viewer: the activation colormap (viridis) and the fixed colours of bones and arrows.

The activation colormap is *viridis* (Stéfan van der Walt and Nathaniel Smith, 2015, CC0 public
domain), perceptually uniform with monotonically increasing lightness, readable with the common colour
vision deficiencies and in grey scale. The table below holds 17 of the 256 published entries of
matplotlib's listed colormap (``matplotlib._cm_listed._viridis_data``, entries 0, 16, 32, …, 255,
sRGB in [0, 1]); colours in between are interpolated linearly in sRGB, which stays within 0.021 of
the full table and keeps the luminance strictly increasing (both checked in ``tests/test_viz.py``).

Colours are sRGB triples in [0, 1]; :func:`hex_color` turns one into the integer ``0xRRGGBB`` that
Meshcat materials take.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

__all__ = [
    "ACTIVATION_CMAP_NAME",
    "BONE",
    "GH_FORCE",
    "GLENOID_CONE",
    "LOAD",
    "NO_SOLUTION",
    "OBSTACLE",
    "OLO",
    "activation_colors",
    "hex_color",
    "relative_luminance",
    "viridis",
]

#: name of the activation colormap, for titles and legends
ACTIVATION_CMAP_NAME = "viridis"

# (index into the 256-entry published table, R, G, B)
_VIRIDIS_KNOTS = np.array([
    (0, 0.267004, 0.004874, 0.329415),
    (16, 0.282327, 0.094955, 0.417331),
    (32, 0.278826, 0.175490, 0.483397),
    (48, 0.258965, 0.251537, 0.524736),
    (64, 0.229739, 0.322361, 0.545706),
    (80, 0.199430, 0.387607, 0.554642),
    (96, 0.172719, 0.448791, 0.557885),
    (112, 0.149039, 0.508051, 0.557250),
    (128, 0.127568, 0.566949, 0.550556),
    (143, 0.120081, 0.622161, 0.534946),
    (159, 0.153894, 0.680203, 0.504172),
    (175, 0.239374, 0.735588, 0.455688),
    (191, 0.360741, 0.785964, 0.387814),
    (207, 0.506271, 0.828786, 0.300362),
    (223, 0.668054, 0.861999, 0.196293),
    (239, 0.835270, 0.886029, 0.102646),
    (255, 0.993248, 0.906157, 0.143936),
])
_X = _VIRIDIS_KNOTS[:, 0] / 255.0
_RGB = _VIRIDIS_KNOTS[:, 1:]

#: muscles when there is no (optimal) solution to colour them by
NO_SOLUTION = (0.60, 0.60, 0.60)
#: bones drawn from landmarks and bone meshes (a warm ivory)
BONE = (0.89, 0.84, 0.70)
#: wrap obstacles (drawn translucent)
OBSTACLE = (0.35, 0.55, 0.85)
#: external loads (orange)
LOAD = (1.00, 0.45, 0.00)
#: the glenohumeral reaction force (red) and its glenoid stability cone (same hue, translucent)
GH_FORCE = (0.85, 0.05, 0.10)
GLENOID_CONE = (0.95, 0.35, 0.35)
#: optimal-load-orientation arrows (magenta, far from every viridis colour)
OLO = (1.00, 0.00, 1.00)


def viridis(values: Sequence[float] | np.ndarray | float) -> np.ndarray:
    """Viridis colours of ``values`` in [0, 1] (clipped; NaN gives :data:`NO_SOLUTION`): (..., 3) sRGB."""
    v = np.asarray(values, dtype=float)
    flat = v.reshape(-1)
    out = np.empty((flat.size, 3))
    ok = np.isfinite(flat)
    t = np.clip(flat[ok], 0.0, 1.0)
    for c in range(3):
        out[ok, c] = np.interp(t, _X, _RGB[:, c])
    out[~ok] = NO_SOLUTION
    return out.reshape(v.shape + (3,))


def activation_colors(activations: np.ndarray | None, n: int) -> np.ndarray:
    """(n, 3) colours of ``n`` muscles: viridis of the activations, all grey when ``activations`` is None."""
    if activations is None:
        return np.tile(np.asarray(NO_SOLUTION, float), (n, 1))
    a = np.asarray(activations, dtype=float).reshape(-1)
    if a.size != n:
        raise ValueError(f"expected {n} activations, got {a.size}")
    return viridis(a)


def hex_color(rgb: Sequence[float] | np.ndarray) -> int:
    """sRGB triple in [0, 1] → integer 0xRRGGBB (as Meshcat/three.js materials take it)."""
    r, g, b = (int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgb)
    return (r << 16) | (g << 8) | b


def relative_luminance(rgb: np.ndarray) -> np.ndarray:
    """WCAG / ITU-R BT.709 relative luminance of sRGB colours (..., 3) in [0, 1]."""
    c = np.asarray(rgb, dtype=float)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return lin @ np.array([0.2126, 0.7152, 0.0722])

"""Optimal load orientation (OLO) from an activation-versus-orientation curve, and circular statistics.

Source: paper 000 (the OLOC rehabilitation paper), section 2.3, with DESIGN.md "Optimal load orientation".
For one posture and one load magnitude a muscle's activation is sampled over load orientations
φ ∈ [0°, 360°) (all angles here are degrees). The curve is smoothed with a moving average of span 15
samples (§2.3.1, Fig. 10) — circular here, since φ wraps; the orientations where the smoothed curve is
≥ 90 % of its maximum form the optimal interval and its midpoint is the OLO (§2.3.1). Curves whose
maximum is < 0.02 are unreliable and give no OLO (§2.3.2). Several disjoint intervals are several optimal
regions (§3.1, Fig. 13, TMJ paths L1/L2); an interval covering most of the circle means the muscle is
insensitive to orientation (§2.3.2, "well-distributed relatively high activation"; §3.1, TMJ region L3).
Per-load OLOs are combined by a least-squares circular fit (§2.3.2: mean OLO over 0.5…6.0 kg) and the
OLO cluster along a trajectory by a regression fit (§3.1, Figs. 12–13): :func:`circular_mean_deg`,
:func:`circular_regression`.

Interval ends are found to sub-sample precision by linear interpolation of the smoothed curve across the
threshold. Rotating the input by k samples rotates every result by exactly k·step (no order-dependent sums).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np

from shoulder_pin.errors import OLOError

__all__ = [
    "CircularFit", "OLOError", "OLOResult", "circular_mean_and_spread_rows", "circular_mean_deg", "circular_moving_average",
    "circular_regression", "circular_spread_deg", "mean_olo_deg", "optimal_load_orientation_curve",
    "optimal_load_orientation_many",
]

#: Moving-average span [samples] (paper 000, §2.3.1, Fig. 10).
DEFAULT_SPAN = 15
#: Fraction of the smoothed maximum that delimits the optimal interval (paper 000, §2.3.1: 90 %–100 %).
DEFAULT_RATIO = 0.9
#: Smoothed maxima below this activation are unreliable (paper 000, §2.3.2) [activation, 0–1].
DEFAULT_MIN_ACTIVATION = 0.02
#: Regions covering more than this are "insensitive" [deg]. Project choice: the paper (§2.3.2) only says
#: a well-distributed high activation makes the OLO uncertain, DESIGN.md "covering most of the circle".
DEFAULT_INSENSITIVE_SPAN_DEG = 270.0
_SNAP_DEG = 1e-9  # results within this of 360° are reported as 0°


def _wrap360(a):
    """Angle(s) [deg] in [0, 360); values within 1e-9° below 360 become 0."""
    if isinstance(a, float) or np.ndim(a) == 0:  # the float test first: the analysis calls this ~10⁵ times
        r = float(a) % 360.0
        return 0.0 if r >= 360.0 - _SNAP_DEG else r
    r = np.mod(a, 360.0)
    return np.where(r >= 360.0 - _SNAP_DEG, 0.0, r)


def _finite_1d(values, name: str) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise OLOError(f"{name} must be numbers: {exc}") from None
    if v.ndim != 1 or v.size == 0:
        raise OLOError(f"{name} must be a non-empty 1-D sequence, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        bad = np.flatnonzero(~np.isfinite(v))[:5].tolist()
        raise OLOError(f"{name} contains NaN or infinite values (at indices {bad}…)")
    return v


def _check_span(span, n: int) -> int:
    try:
        s = operator.index(span)
    except TypeError:
        raise OLOError(f"span must be an integer number of samples, got {span!r}") from None
    if s < 1 or s % 2 == 0 or s > n:
        raise OLOError(f"span must be odd and 1 ≤ span ≤ {n} (the number of samples), got {s}")
    return s


def circular_moving_average(values, span: int = DEFAULT_SPAN, axis: int = -1) -> np.ndarray:
    """Centred moving average over ``span`` samples that wraps around the circle (paper 000, §2.3.1).

    Output ``i`` is the mean of ``values[i-h .. i+h]`` (indices mod n, h = (span-1)/2), so the smoothed
    curve has the input's length and its samples stay at the same orientations. ``span`` must be odd and
    1 ≤ span ≤ n; span 1 returns a copy. Works along ``axis`` of an n-D array (e.g. many muscles at once).
    """
    v = np.asarray(values, dtype=float)
    if v.ndim == 0 or v.size == 0:
        raise OLOError(f"values must be a non-empty array, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise OLOError("values contain NaN or infinite values")
    v = np.moveaxis(v, axis, -1)
    n = v.shape[-1]
    s = _check_span(span, n)
    h = s // 2
    ext = np.concatenate([v[..., n - h :], v, v[..., :h]], axis=-1)
    total = ext[..., :n].copy()
    for k in range(1, s):  # v[i-h] + … + v[i+h] in this order for every i → exactly rotation-equivariant
        total += ext[..., k : k + n]
    return np.moveaxis(total / s, -1, axis)


@dataclass(frozen=True, eq=False)
class OLOResult:
    """The optimal load orientation of one activation curve (all angles in degrees, [0, 360)).

    ``regions`` holds every disjoint interval where the smoothed curve is ≥ ``threshold``
    (= ratio·max), as (start, end) read counter-clockwise from start to end (end < start when the interval
    crosses 0°/360°); the main region — the one holding the smoothed maximum (first in φ order on a tie)
    — comes first, the others follow counter-clockwise. A region covering the whole circle is reported
    as ``(phi0, phi0 + 360)`` with width 360 and midpoint NaN. ``region_midpoints`` and ``region_widths``
    [deg] match ``regions``. ``olo_deg`` is the main region's midpoint, or None when the curve is invalid
    (max < min_activation, paper §2.3.2) or the main region is the whole circle (no orientation is
    preferred). ``insensitive``: all regions together cover more than ``insensitive_span_deg``.
    """

    olo_deg: float | None
    regions: tuple[tuple[float, float], ...]
    region_midpoints: tuple[float, ...]
    region_widths: tuple[float, ...]
    max_activation: float
    threshold: float
    valid: bool
    several_regions: bool
    insensitive: bool
    smoothed: np.ndarray

    @property
    def main_region(self) -> tuple[float, float]:
        """(start, end) of the region holding the smoothed maximum [deg]."""
        return self.regions[0]


def _grid(phi_deg, n: int) -> tuple[float, float]:
    """Validate an evenly spaced orientation grid covering the circle once; return (phi0, step) [deg]."""
    phi = _finite_1d(phi_deg, "phi_deg")
    if phi.size != n:
        raise OLOError(f"length mismatch: phi_deg has {phi.size} orientations, activation has {n}")
    if n < 3:
        raise OLOError(f"need at least 3 orientations over [0, 360), got {n}")
    step = 360.0 / n
    if not (0.0 <= phi[0] < 360.0):
        raise OLOError(f"phi_deg must lie in [0, 360), its first value is {phi[0]}")
    bad = np.flatnonzero(np.abs(np.diff(phi) - step) > 1e-6 * max(1.0, step))
    if bad.size:
        gap = phi[bad[0] + 1] - phi[bad[0]]
        raise OLOError(f"uneven spacing: phi_deg must step by 360/n = {step:g}° over [0, 360) (e.g. 0, 1, "
                       f"…, 359); it steps by {gap:g}° after index {int(bad[0])}")
    return float(phi[0]), step


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Cyclic runs of True as (first index, length); mask not all True."""
    n = mask.size
    z = int(np.argmin(mask))  # a False sample: start reading there so no run crosses the read order
    m = np.roll(mask, -z)
    starts = np.flatnonzero(m[1:] & ~m[:-1]) + 1
    ends = np.flatnonzero(m & ~np.append(m[1:], False))
    return [((int(a) + z) % n, int(b - a) + 1) for a, b in zip(starts, ends)]


def optimal_load_orientation_curve(
    phi_deg, activation, *, span: int = DEFAULT_SPAN, ratio: float = DEFAULT_RATIO,
    min_activation: float = DEFAULT_MIN_ACTIVATION,
    insensitive_span_deg: float = DEFAULT_INSENSITIVE_SPAN_DEG,
) -> OLOResult:
    """OLO of one activation curve (paper 000, §2.3): smooth, threshold at ratio·max, take the midpoint.

    ``phi_deg``: load orientations [deg], evenly spaced by 360/n over [0, 360) (e.g. 0, 1, …, 359).
    ``activation``: the muscle's activation at each orientation (finite). ``span`` [samples, odd],
    ``ratio`` (0 < ratio ≤ 1), ``min_activation`` [activation] and ``insensitive_span_deg`` [deg] default
    to the paper's 15 samples, 90 % and 0.02 (§2.3.1–2.3.2) and the project's 270°; see OLOResult.
    """
    act = _finite_1d(activation, "activation")
    phi0, step = _grid(phi_deg, act.size)
    _check_thresholds(ratio, min_activation, insensitive_span_deg)
    sm = circular_moving_average(act, span)
    return _olo_of_smoothed(sm, phi0, step, ratio, min_activation, insensitive_span_deg)


def optimal_load_orientation_many(
    phi_deg, activations, *, span: int = DEFAULT_SPAN, ratio: float = DEFAULT_RATIO,
    min_activation: float = DEFAULT_MIN_ACTIVATION,
    insensitive_span_deg: float = DEFAULT_INSENSITIVE_SPAN_DEG,
) -> list[OLOResult]:
    """:func:`optimal_load_orientation_curve` of every curve along the last axis of ``activations`` (…, n), in
    C order: the grid is checked and the curves are smoothed once for all (the same sums, so every result
    equals the one-curve function's to the bit); an analysis of many postures, loads and muscles at once."""
    try:
        acts = np.asarray(activations, dtype=float)
    except (TypeError, ValueError) as exc:
        raise OLOError(f"activations must be numbers: {exc}") from None
    if acts.ndim == 0 or acts.shape[-1] == 0:
        raise OLOError(f"activations must have orientations along the last axis, got shape {acts.shape}")
    if not np.all(np.isfinite(acts)):
        raise OLOError("activations contain NaN or infinite values")
    phi0, step = _grid(phi_deg, acts.shape[-1])
    _check_thresholds(ratio, min_activation, insensitive_span_deg)
    n = acts.shape[-1]
    sm_all = circular_moving_average(acts.reshape(-1, n), span)
    sm_all.setflags(write=False)
    N = sm_all.shape[0]
    rows = np.arange(N)
    imax = np.argmax(sm_all, axis=1)
    peak = sm_all[rows, imax]
    thr = peak - (1.0 - ratio) * np.abs(peak)
    mask = sm_all >= thr[:, None]
    whole = mask.all(axis=1)
    # runs of True, read from a False sample of each row (so no run crosses the read order), as _runs does
    z = np.argmin(mask, axis=1)
    order = (np.arange(n)[None, :] + z[:, None]) % n
    m = np.take_along_axis(mask, order, axis=1)
    m[whole] = False  # the whole circle: one region, no run
    sr, sc = np.nonzero(m[:, 1:] & ~m[:, :-1])
    er, ec = np.nonzero(m & ~np.concatenate([m[:, 1:], np.zeros((N, 1), bool)], axis=1))
    sc = sc + 1
    a = (sc + z[sr]) % n
    ln = ec - sc + 1
    b = a + ln - 1
    prev, first, last, after = sm_all[sr, (a - 1) % n], sm_all[sr, a], sm_all[sr, b % n], sm_all[sr, (b + 1) % n]
    t_left = (thr[sr] - prev) / (first - prev)
    t_right = (last - thr[sr]) / (last - after)
    start = a - 1 + t_left
    width = b + t_right - start
    r_start = (phi0 + start * step).tolist()
    r_end = (phi0 + (b + t_right) * step).tolist()
    r_mid = (phi0 + (start + width / 2.0) * step).tolist()
    r_width = (width * step).tolist()
    holds_max = ((imax[sr] - a) % n < ln).tolist()
    bounds = np.searchsorted(sr, rows, side="left").tolist() + [len(sr)]
    peaks, thrs = peak.tolist(), thr.tolist()
    out = []
    for i in range(N):
        if whole[i]:
            regions, mids, widths = [(_wrap360(phi0), _wrap360(phi0) + 360.0)], [math.nan], [360.0]
        else:
            ks = list(range(bounds[i], bounds[i + 1]))
            main = next(j for j, k in enumerate(ks) if holds_max[k])
            ks = ks[main:] + ks[:main]
            regions = [(_wrap360(r_start[k]), _wrap360(r_end[k])) for k in ks]
            mids = [_wrap360(r_mid[k]) for k in ks]
            widths = [r_width[k] for k in ks]
        valid = peaks[i] >= min_activation
        out.append(OLOResult(
            olo_deg=mids[0] if valid and not widths[0] >= 360.0 else None, regions=tuple(regions),
            region_midpoints=tuple(mids), region_widths=tuple(widths), max_activation=peaks[i], threshold=thrs[i],
            valid=bool(valid), several_regions=len(regions) > 1,
            insensitive=bool(sum(widths) > insensitive_span_deg), smoothed=sm_all[i]))
    return out


def _check_thresholds(ratio: float, min_activation: float, insensitive_span_deg: float) -> None:
    if not (0.0 < ratio <= 1.0):
        raise OLOError(f"ratio must satisfy 0 < ratio ≤ 1, got {ratio}")
    if not math.isfinite(min_activation):
        raise OLOError(f"min_activation must be finite, got {min_activation}")
    if not (0.0 < insensitive_span_deg <= 360.0):
        raise OLOError(f"insensitive_span_deg must be in (0, 360], got {insensitive_span_deg}")


def _olo_of_smoothed(sm: np.ndarray, phi0: float, step: float, ratio: float, min_activation: float,
                     insensitive_span_deg: float = DEFAULT_INSENSITIVE_SPAN_DEG) -> OLOResult:
    """The OLO of one smoothed curve ``sm`` (n,) sampled at phi0 + k·step [deg]."""
    n = sm.size
    sm = np.array(sm)
    sm.setflags(write=False)
    imax = int(np.argmax(sm))
    peak = float(sm[imax])
    thr = peak - (1.0 - ratio) * abs(peak)  # = ratio·max for a non-negative max
    mask = sm >= thr
    regions, mids, widths = [], [], []
    if mask.all():
        regions, mids, widths = [(_wrap360(phi0), _wrap360(phi0) + 360.0)], [math.nan], [360.0]
    else:
        runs = _runs(mask)
        main = next(k for k, (a, ln) in enumerate(runs) if (imax - a) % n < ln)
        for a, ln in runs[main:] + runs[:main]:
            b = a + ln - 1
            prev, last, after = sm[(a - 1) % n], sm[b % n], sm[(b + 1) % n]
            t_left = (thr - prev) / (sm[a] - prev)  # in (0, 1]: crossing between samples a-1 and a
            t_right = (last - thr) / (last - after)  # in [0, 1): crossing between samples b and b+1
            start = a - 1 + t_left  # sample units
            width = b + t_right - start
            regions.append((_wrap360(phi0 + start * step), _wrap360(phi0 + (b + t_right) * step)))
            mids.append(_wrap360(phi0 + (start + width / 2.0) * step))
            widths.append(float(width * step))
    valid = peak >= min_activation
    whole = widths[0] >= 360.0
    return OLOResult(
        olo_deg=mids[0] if valid and not whole else None, regions=tuple(regions),
        region_midpoints=tuple(mids), region_widths=tuple(widths), max_activation=peak, threshold=float(thr),
        valid=bool(valid), several_regions=len(regions) > 1,
        insensitive=bool(sum(widths) > insensitive_span_deg), smoothed=sm,
    )


def _weights(w, n: int) -> np.ndarray:
    w = np.ones(n) if w is None else _finite_1d(w, "weights")
    if w.size != n or np.any(w < 0) or w.sum() <= 0:
        raise OLOError(f"weights must be {n} non-negative numbers (one per angle) with a positive sum")
    return w


def _resultant(angles_deg, weights) -> tuple[float, float]:
    """(mean direction [deg], mean resultant length R in [0, 1])."""
    a = np.deg2rad(_finite_1d(angles_deg, "angles_deg"))
    w = _weights(weights, a.size)
    c, s = np.dot(w, np.cos(a)) / w.sum(), np.dot(w, np.sin(a)) / w.sum()
    return math.degrees(math.atan2(s, c)), min(1.0, math.hypot(c, s))


def circular_mean_deg(angles_deg, weights=None) -> float:
    """Least-squares circular mean [deg, in [0, 360)]: the direction of the (weighted) mean unit vector.

    It minimises Σ wᵢ·(1 − cos(aᵢ − μ)), chord-length least squares on the unit circle: the paper's
    "least squares-fitting" of the per-load OLOs (paper 000, §2.3.2). Raises OLOError when the mean
    vector vanishes (e.g. [0, 180]): no direction is preferred.
    """
    mu, r = _resultant(angles_deg, weights)
    if r < 1e-12:
        raise OLOError("circular mean undefined: the angles cancel (mean resultant length ≈ 0)")
    return _wrap360(mu)


def circular_spread_deg(angles_deg, weights=None) -> float:
    """Circular standard deviation sqrt(−2 ln R) [deg] (R: mean resultant length; inf if R = 0); close to
    the ordinary standard deviation for a tight cluster, 0 for identical angles."""
    _, r = _resultant(angles_deg, weights)
    return math.inf if r <= 0.0 else math.degrees(math.sqrt(max(0.0, -2.0 * math.log(r))))


def circular_mean_and_spread_rows(angles_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`circular_mean_deg` and :func:`circular_spread_deg` of every row of ``angles_deg`` (n, k) [deg],
    NaN entries skipped (a row with none, or whose angles cancel, gives NaN for both); one numpy pass for the
    rows of a study (its postures × loads)."""
    a = np.deg2rad(np.asarray(angles_deg, dtype=float))
    ok = np.isfinite(a)
    n = ok.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(ok, np.cos(np.where(ok, a, 0.0)), 0.0).sum(axis=1) / n
        s = np.where(ok, np.sin(np.where(ok, a, 0.0)), 0.0).sum(axis=1) / n
        r = np.minimum(1.0, np.hypot(c, s))
        defined = (n > 0) & (r >= 1e-12)
        mean = np.where(defined, _wrap360(np.degrees(np.arctan2(s, c))), np.nan)
        spread = np.where(defined, np.degrees(np.sqrt(np.maximum(0.0, -2.0 * np.log(np.where(defined, r, 1.0))))),
                          np.nan)
    return mean, spread


def mean_olo_deg(results) -> float | None:
    """Circular mean [deg] of the OLOs of :class:`OLOResult` s (e.g. one per load, paper 000 §2.3.2:
    0.5, 1.0, …, 6.0 kg), skipping those without an OLO; None if none has one."""
    olos = [r.olo_deg for r in results if r.olo_deg is not None]
    return circular_mean_deg(olos) if olos else None


@dataclass(frozen=True, eq=False)
class CircularFit:
    """angle(x) = wrap360(poly(x)) [deg]; ``poly`` is a numpy Polynomial on the unwrapped angles."""

    poly: np.polynomial.Polynomial
    degree: int
    centre_deg: float
    residual_rms_deg: float

    def __call__(self, x):
        """Fitted angle(s) [deg, in [0, 360)] at x (scalar → float, array → array)."""
        return _wrap360(self.poly(np.asarray(x, dtype=float)))


def circular_regression(x, angles_deg, degree: int = 1, weights=None) -> CircularFit:
    """Fit an angle [deg] as a polynomial of ``degree`` in x (paper 000, §3.1: OLO along a trajectory).

    Method: the angles are unwrapped around their circular mean μ (each becomes μ + d with d the signed
    difference in (−180°, 180°]), then an ordinary (optionally weighted) least-squares polynomial is
    fitted to the unwrapped values; the returned callable maps x to the fitted angle mod 360. This is the
    circular least-squares fit as long as every residual is well below 180° and the data lie within
    ±180° of their mean — true for one OLO cluster, not for a trend that sweeps more than a half turn
    (split such data, e.g. per optimal region). Needs at least degree + 1 points.
    """
    xv = _finite_1d(x, "x")
    a = _finite_1d(angles_deg, "angles_deg")
    if xv.size != a.size:
        raise OLOError(f"length mismatch: {xv.size} x values for {a.size} angles")
    try:
        deg = operator.index(degree)
    except TypeError:
        raise OLOError(f"degree must be a non-negative integer, got {degree!r}") from None
    if deg < 0 or xv.size < deg + 1 or np.unique(xv).size < deg + 1:
        raise OLOError(f"degree {deg} needs ≥ {deg + 1} distinct x values, got {np.unique(xv).size}")
    w = _weights(weights, a.size)
    mu = circular_mean_deg(a, w)
    y = mu + (np.mod(a - mu + 180.0, 360.0) - 180.0)
    poly = np.polynomial.Polynomial.fit(xv, y, deg, w=np.sqrt(w))
    res = np.mod(y - poly(xv) + 180.0, 360.0) - 180.0
    return CircularFit(poly, deg, mu, float(np.sqrt(np.average(res**2, weights=w))))

"""PNG plots of OLO studies (matplotlib, optional extra ``shoulder_pin[plots]``), written atomically.

Made to be read by a biomechanist: every axis says what it is and its unit; angles along a trajectory
are unwrapped (no jump at 0°/360°: φ and φ + 360° are one direction); the polar plot states where φ = 0
is and the load; muscles are titled with what they are and both names (``muscle_title``: "DLTa = middle
deltoid (acromial part) [DeltoideusScapula_M]"); figures of many muscles show the top N as small
multiples; increases over a near-zero baseline are ratios ("×440", :func:`format_increase`), not
"+44003 %".
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from shoulder_pin.errors import MissingExtraError
from shoulder_pin.fileio import atomic_target

__all__ = ["PHI_REFERENCE", "RATIO_BASELINE", "format_increase", "muscle_full_name", "muscle_title",
           "plot_activation_vs_load", "plot_olo_vs_trajectory", "plot_polar_activation", "plot_training_bars",
           "unwrap_deg"]

#: where φ = 0 is and which way φ grows (the OLO load at the elbow, paper 000 §2.3)
PHI_REFERENCE = "φ = 0: the humerus X axis (anterior) projected normal to the long axis; φ right-handed about GH → elbow"
#: below this weight-lifting mean activation an increase is shown as a ratio (×N), not in %
RATIO_BASELINE = 0.02
#: above this ratio an increase is shown as ×N even over a larger baseline (+1000 %)
RATIO_ABOVE = 11.0

# readable names of the source's muscle names: stem, part, bundle position
_STEMS = {"Trapezius": "trapezius", "SerratusAnterior": "serratus anterior", "Rhomboideus": "rhomboid",
          "LevatorScapulae": "levator scapulae", "Coracobrachialis": "coracobrachialis", "Deltoideus": "deltoid",
          "LatissimusDorsi": "latissimus dorsi", "PectoralisMajor": "pectoralis major",
          "PectoralisMinor": "pectoralis minor", "TeresMajor": "teres major", "TeresMinor": "teres minor",
          "Infraspinatus": "infraspinatus", "Subscapularis": "subscapularis", "Supraspinatus": "supraspinatus",
          "TRI": "triceps", "BIC": "biceps", "Brachialis": "brachialis", "Brachioradialis": "brachioradialis",
          "BRA": "brachialis", "BRD": "brachioradialis", "Anconeus": "anconeus", "ANC": "anconeus"}
_PARTS = {"Clavicle": "clavicular", "Scapula": "scapular", "Thorax": "thoracic"}
_POSITIONS = {"S": "superior", "M": "middle", "I": "inferior", "A": "anterior", "P": "posterior"}
_HEADS = {"long": "long head", "brevis": "short head", "lat": "lateral head", "med": "medial head"}
#: the deltoid's three parts (paper 000's DLTc / DLTa / DLTs: clavicular = anterior, acromial = middle,
#: scapular spine = posterior)
_DELTOID = {("Clavicle", "A"): "anterior deltoid (clavicular part)", ("Scapula", "M"): "middle deltoid (acromial part)",
            ("Scapula", "P"): "posterior deltoid (spinal part)"}


def muscle_full_name(source_name: str) -> str:
    """What a source muscle is, in words: ``DeltoideusScapula_M`` → "middle deltoid (acromial part)",
    ``SerratusAnterior_I`` → "inferior serratus anterior", ``BIC_long`` → "biceps, long head". A name the
    rules do not know is returned as it is."""
    m = re.fullmatch(r"([A-Z][A-Za-z]*?)(Clavicle|Scapula|Thorax)?(?:_([SMIAP]))?", source_name)
    if m and m.group(1) in _STEMS:
        stem, part, pos = m.groups()
        if stem == "Deltoideus" and (part, pos) in _DELTOID:
            return _DELTOID[(part, pos)]
        words = (f"{_POSITIONS[pos]} " if pos else "") + _STEMS[stem]
        return words + (f" ({_PARTS[part]} part)" if part else "")
    m = re.fullmatch(r"([A-Z]+)_?(long|brevis|lat|med)", source_name)
    if m and m.group(1) in _STEMS:
        return f"{_STEMS[m.group(1)]}, {_HEADS[m.group(2)]}"
    return source_name


def _aliases_of(model: Any, source: str) -> list[str]:
    """The aliases of one source muscle, lettered ones (DLTa) before numbered ones (DLT2)."""
    names = [a for a, t in model.aliases.items() if tuple(t) == (source,)]
    return sorted(names, key=lambda a: (any(c.isdigit() for c in a), a))


def muscle_title(model: Any, name: str) -> str:
    """A muscle (or alias, or alias of a group) as a title: what it is and both names, e.g.
    ``DLTa = middle deltoid (acromial part) [DeltoideusScapula_M]``,
    ``DeltoideusScapula_M = middle deltoid (acromial part) [DLTa]``, ``SUPR = supraspinatus [2 bundles]``."""
    targets = [model.muscle_names[i] for i in model.muscle_group(name)]
    if len(targets) > 1:
        full = {re.sub(r"^(superior|middle|inferior|anterior|posterior) ", "", muscle_full_name(t)) for t in targets}
        what = full.pop() if len(full) == 1 else ", ".join(muscle_full_name(t) for t in targets)
        return f"{name} = {what} [{len(targets)} bundles]"
    source = targets[0]
    if name != source:
        return f"{name} = {muscle_full_name(source)} [{source}]"
    aliases = _aliases_of(model, source)
    return f"{source} = {muscle_full_name(source)}" + (f" [{aliases[0]}]" if aliases else "")


def format_increase(weight_lifting: float | None, olo: float | None) -> str:
    """An increase of mean activation as text: "+102 %" over a baseline ≥ :data:`RATIO_BASELINE` (up to
    +1000 %), a ratio "×440" over a smaller one or beyond, "-" where the baseline is 0 (no finite increase)."""
    if weight_lifting is None or olo is None or not (math.isfinite(weight_lifting) and math.isfinite(olo)):
        return "-"
    if weight_lifting <= 1e-9:
        return "-"
    ratio = olo / weight_lifting
    if weight_lifting >= RATIO_BASELINE and ratio <= RATIO_ABOVE:
        return f"{100.0 * (ratio - 1.0):+.0f} %"
    return f"×{ratio:.0f}" if ratio >= 10 else f"×{ratio:.1f}"


def unwrap_deg(angles: Any, reference: Any = None) -> np.ndarray:
    """Angles [deg] along a trajectory without jumps of ~360°: each finite value is moved by a multiple of
    360° to lie within 180° of the previous finite one (NaN stays NaN, gaps are bridged). With
    ``reference`` (same shape), each value goes within 180° of the reference there instead (for scatter
    points around an unwrapped curve)."""
    a = np.array(angles, dtype=float)
    out = np.full_like(a, np.nan)
    if reference is not None:
        ref = np.asarray(reference, dtype=float)
        ok = np.isfinite(a) & np.isfinite(ref)
        out[ok] = a[ok] - 360.0 * np.round((a[ok] - ref[ok]) / 360.0)
        bare = np.isfinite(a) & ~np.isfinite(ref)
        out[bare] = a[bare]
        return out
    prev = None
    for i, v in enumerate(a):
        if not np.isfinite(v):
            continue
        if prev is not None:
            v = v - 360.0 * round((v - prev) / 360.0)
        out[i] = prev = v
    if np.any(np.isfinite(out)):  # start the curve in [0, 360)
        first = out[np.isfinite(out)][0]
        out -= 360.0 * math.floor(first / 360.0)
    return out


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise MissingExtraError("plots need matplotlib: pip install 'shoulder_pin[plots]'") from None
    return plt


def _save(fig: Any, path: str | Path, *, tight: bool = True) -> Path:
    """Write ``fig`` as a PNG atomically (zlib level 1: ~30 % faster to write than the default 6, larger files)."""
    try:
        with atomic_target(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight" if tight else None, pil_kwargs={"compress_level": 1})
    finally:
        _pyplot().close(fig)
    return Path(path)


def plot_polar_activation(path: str | Path, phi_deg: np.ndarray, curves: dict[str, np.ndarray],
                          olo_deg: dict[str, float | None], title: str) -> Path:
    """Activation against load orientation φ (polar: φ = 0 to the right, counter-clockwise), OLO arrows.

    ``curves``: label (e.g. the elevation "60°") → activation (0–1) at ``phi_deg``; ``title`` should name
    the muscle and the load (e.g. "DLTa = middle deltoid …, 2 kg at the elbow")."""
    plt = _pyplot()
    fig = plt.figure(figsize=(6, 6.4))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("E")
    ax.set_theta_direction(1)
    theta = np.radians(np.append(phi_deg, phi_deg[0]))
    top = 0.0
    for label, c in curves.items():
        c = np.asarray(c, dtype=float)
        top = max(top, float(np.nanmax(c)) if np.any(np.isfinite(c)) else 0.0)
        olo = olo_deg.get(label)
        line, = ax.plot(theta, np.append(c, c[0]), label=f"elevation {label}" + (f", OLO {olo:.0f}°" if olo is not None
                                                                                  else ", no OLO"))
        if olo is not None:
            ax.annotate("", xy=(np.radians(olo), float(np.nanmax(c))), xytext=(0, 0),
                        arrowprops={"arrowstyle": "->", "color": line.get_color(), "lw": 2})
    ax.set_xticks(np.radians(np.arange(0, 360, 45)),
                  ["φ = 0°"] + [f"{d}°" for d in range(45, 360, 45)])
    ax.set_rlabel_position(100)
    ax.set_ylim(0, max(top * 1.1, 0.05))
    ax.text(np.radians(100), ax.get_ylim()[1] * 1.02, "activation", fontsize=8, ha="left")
    ax.set_title(title + "\nactivation (radius, 0–1) against load orientation φ [deg]", fontsize=10)
    fig.text(0.5, 0.015, PHI_REFERENCE, ha="center", fontsize=7, wrap=True)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.12, -0.16), fontsize=8)
    return _save(fig, path)


def plot_olo_vs_trajectory(path: str | Path, x: np.ndarray, per_load: np.ndarray, mean: np.ndarray, fitted: np.ndarray,
                           masses: Sequence[float], muscle: str, xlabel: str = "humerothoracic elevation [deg]") -> Path:
    """Per-load OLOs (dots), their circular mean and the regression along the trajectory, unwrapped."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    mean_u = unwrap_deg(mean)
    fit_u = unwrap_deg(fitted, mean_u if np.any(np.isfinite(mean_u)) else None)
    if not np.any(np.isfinite(mean_u)):
        fit_u = unwrap_deg(fitted)
    guide = np.where(np.isfinite(mean_u), mean_u, fit_u)
    per_load = np.asarray(per_load, dtype=float).reshape(len(x), -1)
    for j, m in enumerate(masses):
        ax.scatter(x, unwrap_deg(per_load[:, j], guide), s=8, color=plt.cm.viridis(j / max(1, len(masses) - 1)),
                   alpha=0.6, label=f"{m:g} kg" if j in (0, len(masses) - 1) else None)
    ax.plot(x, mean_u, "k.", label="circular mean over loads")
    ax.plot(x, fit_u, "r-", label="regression along the trajectory")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("optimal load orientation φ [deg] (unwrapped)")
    ax.set_title(f"optimal load orientation of {muscle}", fontsize=10)
    fig.text(0.5, -0.02, PHI_REFERENCE + "; φ and φ ± 360° are one direction", ha="center", fontsize=7)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_olo_overview(path: str | Path, x: np.ndarray, mean_olo_deg: dict[str, np.ndarray],
                      max_activation: dict[str, np.ndarray], title: str,
                      xlabel: str = "humerothoracic elevation [deg]") -> Path:
    """Every muscle of a study on one page: two heat maps, muscle (row) against the trajectory (column).

    Left: the OLO (circular mean over the loads) [deg] in a cyclic colour map (0° and 360° the same colour),
    green where there is no valid OLO; right: the largest activation over loads and orientations (0–1).
    ``mean_olo_deg`` and ``max_activation``: name → (n_x,). The overview of a study of many muscles (two
    images, ~0.3 s, where two PNGs per muscle take ~0.4 s each)."""
    plt = _pyplot()
    names = list(mean_olo_deg)
    xv = np.asarray(x, dtype=float)
    olo = np.array([np.asarray(mean_olo_deg[n], dtype=float) for n in names]).reshape(len(names), len(xv))
    act = np.array([np.asarray(max_activation[n], dtype=float) for n in names]).reshape(len(names), len(xv))
    half = (xv[1] - xv[0]) / 2.0 if len(xv) > 1 else 0.5
    extent = (xv[0] - half, xv[-1] + half, len(names) - 0.5, -0.5)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 1.2 + 0.2 * len(names)), sharey=True)
    cyc = plt.get_cmap("twilight").with_extremes(bad="#7fc97f")  # a colour the cyclic map does not use
    im1 = ax1.imshow(np.ma.masked_invalid(olo), cmap=cyc, vmin=0.0, vmax=360.0, aspect="auto", extent=extent,
                     interpolation="nearest")
    im2 = ax2.imshow(np.ma.masked_invalid(act), cmap="viridis", vmin=0.0, vmax=max(0.05, float(np.nanmax(act, initial=0))),
                     aspect="auto", extent=extent, interpolation="nearest")
    ax1.set_yticks(range(len(names)), names, fontsize=7)
    for ax, im, label in ((ax1, im1, "OLO φ [deg] (mean over loads; green: none)"),
                          (ax2, im2, "max activation over loads and orientations (0–1)")):
        ax.set_xlabel(xlabel, fontsize=8)
        ax.tick_params(labelsize=7)
        bar = fig.colorbar(im, ax=ax, fraction=0.05, pad=0.02)
        bar.ax.tick_params(labelsize=7)
        bar.set_label(label, fontsize=7)
        if im is im1:
            bar.set_ticks([0, 90, 180, 270, 360])
    fig.suptitle(title + "\n" + PHI_REFERENCE, fontsize=8)
    return _save(fig, path)


def plot_training_bars(path: str | Path, names: Sequence[str], weight_lifting: np.ndarray, olo: np.ndarray,
                       title: str) -> Path:
    """Mean activation per muscle, weight lifting against OLO loading (paper 000, Fig. 14); each pair is
    labelled with its increase (:func:`format_increase`)."""
    plt = _pyplot()
    wl, ol = np.asarray(weight_lifting, float), np.asarray(olo, float)
    fig, ax = plt.subplots(figsize=(max(7, 0.42 * len(names)), 5))
    x = np.arange(len(names))
    ax.bar(x - 0.2, wl, 0.4, label="weight lifting (vertical load)")
    ax.bar(x + 0.2, ol, 0.4, label="OLO loading")
    for i in range(len(names)):
        ax.text(x[i], max(wl[i], ol[i]) + 0.01, format_increase(float(wl[i]), float(ol[i])), ha="center",
                va="bottom", fontsize=6, rotation=90)
    ax.set_xticks(x, names, rotation=75, ha="right", fontsize=6)
    ax.set_ylabel("mean activation over the trajectory (0–1)")
    ax.set_ylim(0, max(1e-3, float(np.nanmax(np.concatenate([wl, ol])))) * 1.3)
    ax.set_title(title + f"\nincrease above each pair: % (×ratio over a baseline < {RATIO_BASELINE:g} or above "
                 f"+{100 * (RATIO_ABOVE - 1):.0f} %)", fontsize=9)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_activation_vs_load(path: str | Path, masses: Sequence[float], table: dict[str, np.ndarray], title: str,
                            *, labels: dict[str, str] | None = None, top: int = 9) -> Path:
    """Mean activation against load magnitude (paper 000, Figs. 16–17) for the ``top`` muscles of the
    largest activation, one small panel each on shared axes (the others are named in the caption)."""
    plt = _pyplot()
    ranked = sorted(table, key=lambda n: -float(np.nanmax(table[n])) if np.any(np.isfinite(table[n])) else 0.0)
    shown = ranked[:top]
    cols = min(3, max(1, len(shown)))
    rows = max(1, math.ceil(len(shown) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 2.5 * rows + 0.8), sharex=True, sharey=True,
                             squeeze=False)
    peak = max((float(np.nanmax(table[n])) for n in shown if np.any(np.isfinite(table[n]))), default=1.0)
    for k, ax in enumerate(axes.flat):
        if k >= len(shown):
            ax.set_visible(False)
            continue
        n = shown[k]
        ax.plot(masses, table[n], marker="o", ms=3)
        ax.set_title((labels or {}).get(n, n), fontsize=7)
        ax.set_ylim(0, max(0.05, 1.1 * peak))
        ax.grid(alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel("mean activation (0–1)", fontsize=8)
        if k >= len(shown) - cols:
            ax.set_xlabel("load at the elbow [kg]", fontsize=8)
    rest = len(ranked) - len(shown)
    fig.suptitle(f"{title}: mean activation against load, top {len(shown)} of {len(ranked)} muscles by peak"
                 + (f" ({rest} others lower)" if rest else ""), fontsize=10)
    return _save(fig, path)

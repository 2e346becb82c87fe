"""PNG plots of OLO studies (matplotlib, optional extra ``shoulder_pin[plots]``), written atomically."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from shoulder_pin.errors import MissingExtraError
from shoulder_pin.fileio import atomic_target

__all__ = ["plot_activation_vs_load", "plot_olo_vs_trajectory", "plot_polar_activation", "plot_training_bars"]


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise MissingExtraError("plots need matplotlib: pip install 'shoulder_pin[plots]'") from None
    return plt


def _save(fig: Any, path: str | Path) -> Path:
    try:
        with atomic_target(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight")
    finally:
        _pyplot().close(fig)
    return Path(path)


def plot_polar_activation(path: str | Path, phi_deg: np.ndarray, curves: dict[str, np.ndarray],
                          olo_deg: dict[str, float | None], title: str) -> Path:
    """Activation against load orientation (polar, φ counter-clockwise from the reference), OLO marked."""
    plt = _pyplot()
    fig = plt.figure(figsize=(5.5, 5.5))
    ax = fig.add_subplot(projection="polar")
    theta = np.radians(np.append(phi_deg, phi_deg[0]))
    for label, c in curves.items():
        line, = ax.plot(theta, np.append(c, c[0]), label=label)
        olo = olo_deg.get(label)
        if olo is not None:
            ax.annotate("", xy=(np.radians(olo), float(np.max(c))), xytext=(0, 0),
                        arrowprops={"arrowstyle": "->", "color": line.get_color(), "lw": 2})
    ax.set_title(title, fontsize=10)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.15, -0.15), fontsize=8)
    return _save(fig, path)


def plot_olo_vs_trajectory(path: str | Path, x: np.ndarray, per_load: np.ndarray, mean: np.ndarray, fitted: np.ndarray,
                           masses: Sequence[float], muscle: str, xlabel: str = "elevation [deg]") -> Path:
    """Per-load OLOs (dots), their circular mean and the regression along the trajectory."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for j, m in enumerate(masses):
        ax.scatter(x, per_load[:, j], s=8, color=plt.cm.viridis(j / max(1, len(masses) - 1)), alpha=0.6,
                   label=f"{m:g} kg" if j in (0, len(masses) - 1) else None)
    ax.plot(x, mean, "k.", label="mean over loads")
    ax.plot(x, fitted, "r-", label="regression")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("OLO φ [deg]")
    ax.set_ylim(0, 360)
    ax.set_title(f"optimal load orientation of {muscle}")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_training_bars(path: str | Path, names: Sequence[str], weight_lifting: np.ndarray, olo: np.ndarray,
                       title: str) -> Path:
    """Mean activation per muscle, weight lifting against OLO loading (paper 000, Fig. 14)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(6, 0.35 * len(names)), 4))
    x = np.arange(len(names))
    ax.bar(x - 0.2, weight_lifting, 0.4, label="weight lifting")
    ax.bar(x + 0.2, olo, 0.4, label="OLO loading")
    ax.set_xticks(x, names, rotation=70, ha="right", fontsize=7)
    ax.set_ylabel("mean activation")
    ax.set_title(title)
    ax.legend()
    return _save(fig, path)


def plot_activation_vs_load(path: str | Path, masses: Sequence[float], table: dict[str, np.ndarray], title: str) -> Path:
    """Mean activation against load magnitude per muscle (paper 000, Figs. 16–17)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, values in table.items():
        ax.plot(masses, values, marker="o", ms=3, label=name)
    ax.set_xlabel("load [kg]")
    ax.set_ylabel("mean activation")
    ax.set_title(title)
    ax.legend(fontsize=6, ncol=2)
    return _save(fig, path)

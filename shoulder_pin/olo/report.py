"""OLO and training reports: the studies behind ``shoulder-pin olo`` and ``shoulder-pin train``.

Each writes CSV + JSON + PNG files into an output folder, atomically, and returns the JSON content.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from shoulder_pin.fileio import atomic_target, to_jsonable, write_text_atomic
from shoulder_pin.model.frozen import Model
from shoulder_pin.olo.study import run_olo_study
from shoulder_pin.olo.sweeps import (
    curve_olo_many,
    group_activation,
    olo_cluster,
    orientations,
    training_comparison,
)
from shoulder_pin.posture.pose import Posture

__all__ = ["olo_report", "olo_report_steps", "training_report", "training_report_steps"]


def olo_report_steps(n_muscles: int, plots: bool) -> int:
    """How many times :func:`olo_report` calls ``on_step`` after the postures: per muscle its analysis and
    (with plots) its two PNGs, then the CSV and the JSON."""
    return n_muscles * (1 + 2 * bool(plots)) + 2


def training_report_steps(n_postures: int, masses: Sequence[float] | None, plots: bool) -> int:
    """How many times :func:`training_report` calls ``on_step`` besides the first comparison's postures:
    the postures of each extra magnitude, the CSV, the PNGs, the JSON."""
    n_masses = len(masses) if masses else 0
    return n_masses * n_postures + 1 + (2 * bool(n_masses) + 1) * bool(plots) + 1


def _json(obj: Any) -> str:
    return json.dumps(to_jsonable(obj), indent=1, allow_nan=False)


#: ``plots="auto"`` renders each muscle's two PNGs when at most this many muscles are asked for
AUTO_PLOT_MUSCLES = 8


def _render_muscle_plots(job: dict[str, Any]) -> dict[str, bytes]:
    """A plot task (a Dask worker, a pool worker or this process): one muscle's two PNGs, returned as bytes so
    that the study's process writes them (a remote worker's disk is not the output folder)."""
    import tempfile

    from shoulder_pin.plots import plot_olo_vs_trajectory, plot_polar_activation

    muscle = job["muscle"]
    out: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="shoulder_pin_plots_") as tmp:
        a, b = Path(tmp) / "olo.png", Path(tmp) / "polar.png"
        plot_olo_vs_trajectory(a, job["x"], job["per_load"], job["mean"], job["fitted"], job["masses"], job["label"])
        plot_polar_activation(b, job["phi"], job["curves"], job["olos"], job["title"])
        out[f"olo_{muscle}.png"], out[f"polar_{muscle}.png"] = a.read_bytes(), b.read_bytes()
    return out


def _import_plotting() -> None:
    """Import matplotlib (Agg) in a worker ahead of its plot tasks."""
    from shoulder_pin.plots import _pyplot

    _pyplot()


def _render_overview(job: dict[str, Any]) -> dict[str, bytes]:
    """A plot task: the study's overview PNG (every muscle on one page), returned as bytes (see above)."""
    import tempfile

    from shoulder_pin.plots import plot_olo_overview

    with tempfile.TemporaryDirectory(prefix="shoulder_pin_plots_") as tmp:
        path = Path(tmp) / "overview.png"
        plot_olo_overview(path, job["x"], job["mean"], job["max_activation"], job["title"])
        return {"olo_overview.png": path.read_bytes()}


def olo_report(model: Model, postures: Sequence[Posture], elevations: Sequence[float] | np.ndarray, muscles: Sequence[str],
               masses: Sequence[float] | np.ndarray, out_dir: str | Path, *, step_deg: float = 1.0, resume: bool = False,
               plane: float = 0.0, plots: bool | str = True, progress: Callable[[int], None] | None = None,
               workers: int = 1, scheduler: str | None = None, files_progress: Callable[[int, int], None] | None = None,
               engine: Any = None, **options: Any) -> dict[str, Any]:
    """Per muscle and posture: OLO, regions, max activation, validity; the cluster fit; CSV/JSON/PNG.

    The sweeps run on the study engine (``scheduler``, ``workers``: :func:`~shoulder_pin.olo.study.run_olo_study`);
    the OLOs of all postures, loads and muscles are found in one pass (:func:`~shoulder_pin.olo.sweeps.curve_olo_many`);
    the PNGs (two per muscle) are rendered as tasks on the same workers while this process writes the tables,
    and written here as they arrive (``plots``: True/"all", False/"none", or "auto": only when at most
    :data:`AUTO_PLOT_MUSCLES` muscles are asked for). ``files_progress(done, total)`` counts the files written after
    the sweeps. ``olo.json`` is one line (the C JSON encoder).
    """
    from shoulder_pin.olo.engine import Engine

    out = Path(out_dir)
    if engine is None:
        with Engine(model, scheduler=scheduler, workers=workers) as own:
            return olo_report(model, postures, elevations, muscles, masses, out_dir, step_deg=step_deg, resume=resume,
                              plane=plane, plots=plots, progress=progress, files_progress=files_progress, engine=own,
                              **options)
    n_masses = len(masses)
    per_muscle = {name: np.empty((len(postures), n_masses), dtype=object) for name in muscles}
    phi = orientations(step_deg, options.get("phi_deg"))

    if plots not in (True, False, "auto", "all", "none"):
        from shoulder_pin.errors import OptionError

        raise OptionError(f"plots: True/'all', False/'none' or 'auto' (≤ {AUTO_PLOT_MUSCLES} muscles), got {plots!r}")
    skipped = plots == "auto" and len(muscles) > AUTO_PLOT_MUSCLES
    plots = plots in (True, "all") or (plots == "auto" and not skipped)
    overview = plots or skipped  # the one-page overview of every muscle: whenever plots are not off
    preloaded: list[bool] = []

    def analyse(i: int, acts: np.ndarray) -> None:  # one posture's OLOs, while the workers compute the others
        if overview and not preloaded:  # every chunk is queued by now: matplotlib loads as a worker runs dry
            preloaded.append(True)
            engine.preload(_import_plotting)
        curves = np.stack([group_activation(model, acts, name) for name in muscles])  # (muscles, masses, φ)
        res = curve_olo_many(phi, curves)
        for k, name in enumerate(muscles):
            per_muscle[name][i] = res[k]

    study = run_olo_study(model, postures, masses, step_deg=step_deg, out_dir=out, resume=resume,
                          engine=engine, progress=progress, on_posture=analyse, **options)
    x = np.asarray(elevations, dtype=float)
    report: dict[str, Any] = {"plane_deg": plane, "masses_kg": list(study.masses), "step_deg": step_deg,
                              "phi_reference": "humerus X axis projected normal to the long axis (GH → elbow); "
                                               "φ right-handed about the long axis",
                              "resumed_postures": study.resumed, "muscles": {}}
    report["plots"] = ("olo_overview.png and two PNGs per muscle" if plots else
                       f"olo_overview.png; the two PNGs per muscle are skipped for {len(muscles)} muscles (more than "
                       f"{AUTO_PLOT_MUSCLES}): --all-plots renders them, also later with --resume (no QP is recomputed)"
                       if skipped else "off")
    n_files = 2 + int(overview) + (2 * len(muscles) if plots else 0)
    written = 0
    rows = []
    plot_tasks = []
    j_mid = len(study.masses) // 2
    chosen = sorted({0, len(postures) // 2, len(postures) - 1})
    for muscle in muscles:
        curves_all = group_activation(model, study.activations, muscle)  # (postures, masses, φ)
        results = per_muscle[muscle]
        cluster = olo_cluster(model, postures, muscle, study.masses, x=x, sweeps=study.sweeps, results=results)
        per_posture = []
        for i in range(len(postures)):
            per_load: list[dict[str, Any]] = []
            for j, m in enumerate(study.masses):
                res = results[i, j]
                per_load.append({"mass_kg": m, "olo_deg": res.olo_deg, "regions": [list(r) for r in res.regions],
                                 "max_activation": res.max_activation, "valid": res.valid,
                                 "several_regions": res.several_regions, "insensitive": res.insensitive})
                rows.append([muscle, x[i], m, res.olo_deg, res.max_activation, res.valid, len(res.regions)])
            main = per_load[len(per_load) // 2]
            per_posture.append({"elevation_deg": x[i], "olo_deg": cluster.mean_olo_deg[i],
                                "spread_deg": cluster.spread_deg[i], "regions": main["regions"],
                                "max_activation": max(p["max_activation"] for p in per_load),
                                "valid": bool(np.isfinite(cluster.mean_olo_deg[i])),
                                "fitted_olo_deg": cluster.fitted_olo_deg[i],
                                "arrow_origin_m": cluster.arrows_origin[i], "arrow_direction": cluster.arrows_direction[i],
                                "per_load": per_load})
        report["muscles"][muscle] = {"postures": per_posture,
                                     "cluster_fit": {"method": "circular linear regression of the mean OLO on elevation",
                                                     "fitted_olo_deg": cluster.fitted_olo_deg}}
        if plots:
            job = {"muscle": muscle, "x": x, "per_load": cluster.per_load_olo_deg, "mean": cluster.mean_olo_deg,
                   "fitted": cluster.fitted_olo_deg, "masses": study.masses, "phi": study.phi_deg,
                   "curves": {f"{x[i]:g}°": curves_all[i, j_mid] for i in chosen},
                   "olos": {f"{x[i]:g}°": results[i, j_mid].olo_deg for i in chosen},
                   "title": f"{muscle_label(model, muscle)}, {study.masses[j_mid]:g} kg at the elbow",
                   "label": muscle_label(model, muscle)}
            plot_tasks.append(engine.submit(_render_muscle_plots, job))
    if overview:
        plot_tasks.insert(0, engine.submit(_render_overview, {
            "x": x, "title": f"OLO of {len(muscles)} muscles, plane {plane:g}°, "
                             f"{study.masses[0]:g}–{study.masses[-1]:g} kg at the elbow",
            "mean": {m: np.array([p["olo_deg"] for p in report["muscles"][m]["postures"]], dtype=float)
                     for m in muscles},
            "max_activation": {m: np.array([p["max_activation"] for p in report["muscles"][m]["postures"]])
                               for m in muscles}}))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["muscle", "elevation_deg", "mass_kg", "olo_deg", "max_activation", "valid", "n_regions"])
    writer.writerows(rows)
    write_text_atomic(out / "olo_table.csv", buf.getvalue())
    # one line by Python's C encoder (``indent`` falls back to the pure-Python one, ~5 s for the paper study);
    # what olo.json holds is what is returned (no re-parse of the file)
    plain = to_jsonable(report)
    text = json.dumps(plain, separators=(", ", ": "), allow_nan=False) + "\n"
    write_text_atomic(out / "olo.json", text)
    written += 2
    if files_progress is not None:
        files_progress(written, n_files)
    for task in plot_tasks:
        for name, png in task.result().items():
            with atomic_target(out / name, suffix=".png") as tmp:
                tmp.write_bytes(png)
            written += 1
            if files_progress is not None:
                files_progress(written, n_files)
    return plain


def _steps(step: Callable[[str], None], what: str) -> Callable[[int], None]:
    """A ``progress(k)`` callback (k postures done, cumulative) that calls ``step`` once per new posture."""
    done = [0]

    def progress(k: int) -> None:
        for _ in range(k - done[0]):
            step(what)
        done[0] = max(done[0], k)
    return progress


def muscle_label(model: Model, name: str) -> str:
    """``"DLTa: deltoid, acromial (middle) part (Deltoideus_ScapulaCla… )"``-style label: the name given, what it
    is, and its source name or aliases (see :func:`shoulder_pin.plots.muscle_title`)."""
    from shoulder_pin.plots import muscle_title

    return muscle_title(model, name)


def training_report(model: Model, postures: Sequence[Posture], elevations: Sequence[float] | np.ndarray, mass_kg: float,
                    out_dir: str | Path, *, plane: float = 0.0, step_deg: float = 1.0,
                    masses: Sequence[float] | None = None, plots: bool = True,
                    progress: Callable[[int], None] | None = None, on_step: Callable[[str], None] | None = None,
                    **options: Any) -> dict[str, Any]:
    """Weight lifting against OLO loading for every muscle (Fig. 14), and against load magnitude (Figs. 16–17).

    ``progress(k)``: k postures of the first comparison done; ``on_step(what)``: one more posture of a further
    magnitude or one more file (:func:`training_report_steps` of them)."""
    out = Path(out_dir)
    step = on_step or (lambda _what: None)
    comp = training_comparison(model, postures, mass_kg, step_deg=step_deg, progress=progress, **options)
    trajectory = {"plane_deg": plane, "from_deg": float(elevations[0]), "to_deg": float(elevations[-1]),
                  "n_postures": len(postures)}
    result = comp.as_dict(trajectory)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["muscle", "weight_lifting", "olo", "increase_pct", "valid"])
    for n, w, o, p, v in zip(comp.muscles, comp.weight_lifting, comp.olo, comp.increase_pct, comp.valid):
        writer.writerow([n, repr(float(w)), repr(float(o)), "" if not np.isfinite(p) else repr(float(p)), bool(v)])
    write_text_atomic(out / "training.csv", buf.getvalue())
    step("training.csv")
    if masses:
        by_weight_lifting: dict[str, list[float]] = {}
        by_olo: dict[str, list[float]] = {}
        for m in masses:
            c = training_comparison(model, postures, m, step_deg=step_deg, progress=_steps(step, f"{m:g} kg"),
                                    **options)
            for n, w, o in zip(c.muscles, c.weight_lifting, c.olo):
                by_weight_lifting.setdefault(n, []).append(float(w))
                by_olo.setdefault(n, []).append(float(o))
        result["by_load"] = {"masses_kg": list(masses), "weight_lifting": by_weight_lifting, "olo": by_olo}
        if plots:
            from shoulder_pin.plots import plot_activation_vs_load

            labels = {n: muscle_label(model, n) for n in by_olo}
            plot_activation_vs_load(out / "activation_vs_load_olo.png", masses,
                                    {n: np.array(v) for n, v in by_olo.items()}, "OLO loading", labels=labels)
            step("activation_vs_load_olo.png")
            plot_activation_vs_load(out / "activation_vs_load_weight_lifting.png", masses,
                                    {n: np.array(v) for n, v in by_weight_lifting.items()}, "weight lifting",
                                    labels=labels)
            step("activation_vs_load_weight_lifting.png")
    if plots:
        from shoulder_pin.plots import plot_training_bars

        plot_training_bars(out / "training.png", [muscle_label(model, n) for n in comp.muscles], comp.weight_lifting,
                           comp.olo, f"{mass_kg:g} kg at the elbow, plane {plane:g}°, "
                                     f"elevation {elevations[0]:g}°→{elevations[-1]:g}°")
        step("training.png")
    write_text_atomic(out / "training.json", _json(result))
    step("training.json")
    return json.loads(_json(result))

"""Populations: the default model scaled to subjects, and OLO studies over a list of subjects on one engine.

A subjects file (``--subjects FILE``) is a YAML or JSON list (read with ``yaml.safe_load``: no tags, anchors
or aliases), each entry one subject or one draw of sampled subjects::

    - name: s01                      # [A-Za-z0-9_.-]+, the subject's folder name
      body_mass_kg: 82               # default: the model's body mass
      segment_lengths_m:             # from landmarks measured on the subject: uniform factor = given / model's
        humerus: 0.31                # GH centre → elbow centre (centelbow)
        clavicle: 0.15               # sc → acc landmarks
        scapula: 0.10                # aa → ts (the spine of the scapula)
        thorax: 0.17                 # ij → px (the sternum)
      scale: {ulna: 1.05, radius: 1.05, hand: [1.0, 1.05, 1.0]}   # factors given directly (per body axis)
      force_scaling: none            # or "mass^(2/3)"
    - sample: {n: 8, seed: 1, body_mass_kg: [55, 95], scale_sd: 0.05, prefix: sim}

A ``sample`` entry draws ``n`` subjects (seeded, reproducible): body mass uniform in the range, a global
size factor g ~ N(1, scale_sd) and per body g·N(1, scale_sd/2), both clipped to [0.7, 1.3]. Scaling itself
is :func:`shoulder_pin.model.scale.write_scaled_model` (OpenSim's rules); :func:`scale_model` adds the muscle
length ratios, measured on the geometry-scaled model at the rest posture (rhythm elevation 0).
"""

from __future__ import annotations

import json
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import yaml

from shoulder_pin.errors import ModelFileError, OptionError
from shoulder_pin.fileio import to_jsonable, write_text_atomic
from shoulder_pin.model.frozen import Model
from shoulder_pin.model.scale import FORCE_SCALINGS, scale_factors, write_scaled_model
from shoulder_pin.olo.curves import circular_mean_deg
from shoulder_pin.shoulder import ShoulderModel, load_model

__all__ = ["SEGMENTS", "Subject", "fitted_scale_factors", "load_subjects", "population_olo", "scale_model",
           "segment_lengths", "write_supplement_for"]

#: segment lengths a subject may give: body → the two landmarks (or joint centre) it is measured between
SEGMENTS = {"humerus": ("gh", "centelbow"), "clavicle": ("sc", "acc"), "scapula": ("aa", "ts"), "thorax": ("ij", "px")}
_NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}")
_KEYS = {"name", "body_mass_kg", "segment_lengths_m", "scale", "force_scaling"}


@dataclass(frozen=True)
class Subject:
    """One subject: name, body mass [kg] (None: the model's), measured segment lengths [m], direct factors."""

    name: str
    body_mass_kg: float | None = None
    segment_lengths_m: dict[str, float] = field(default_factory=dict)
    scale: dict[str, Any] = field(default_factory=dict)
    force_scaling: str = "none"


def segment_lengths(model: Model) -> dict[str, float]:
    """The model's segment lengths [m] (:data:`SEGMENTS`), each in its body's frame."""
    out = {}
    for body, (a, b) in SEGMENTS.items():
        pa = model.joints["gh"].centre_in_child if a == "gh" else model.landmark_location(a)[1]
        out[body] = float(np.linalg.norm(model.landmark_location(b)[1] - pa))
    return out


def _subject(entry: dict[str, Any], where: str) -> Subject:
    unknown = sorted(set(entry) - _KEYS)
    if unknown:
        raise OptionError(f"{where}: unknown keys {unknown}; valid: {sorted(_KEYS)} (or one 'sample' key)")
    name = str(entry.get("name", ""))
    if not _NAME.fullmatch(name):
        raise OptionError(f"{where}: name {name!r} must be 1-64 of A-Z a-z 0-9 _ . -")
    mass = entry.get("body_mass_kg")
    if mass is not None and not (isinstance(mass, (int, float)) and not isinstance(mass, bool) and 0 < mass < 1000):
        raise OptionError(f"{where}: body_mass_kg must be a number of kg in (0, 1000), got {mass!r}")
    lengths = entry.get("segment_lengths_m") or {}
    if not isinstance(lengths, dict) or any(k not in SEGMENTS for k in lengths):
        raise OptionError(f"{where}: segment_lengths_m maps {', '.join(SEGMENTS)} to metres, got {lengths!r}")
    for k, v in lengths.items():
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < 2):
            raise OptionError(f"{where}: segment_lengths_m.{k} must be in (0, 2) m, got {v!r}")
    scale = entry.get("scale") or {}
    if not isinstance(scale, dict):
        raise OptionError(f"{where}: scale maps bodies to factors, got {scale!r}")
    scale_factors(scale)  # validates
    force = entry.get("force_scaling", "none")
    if force not in FORCE_SCALINGS:
        raise OptionError(f"{where}: force_scaling {force!r}; valid: {', '.join(FORCE_SCALINGS)}")
    overlap = set(scale) & set(lengths)
    if overlap:
        raise OptionError(f"{where}: {sorted(overlap)} given both as scale and as segment_lengths_m")
    return Subject(name, None if mass is None else float(mass), {k: float(v) for k, v in lengths.items()},
                   dict(scale), force)


def _sampled(spec: Any, where: str) -> list[Subject]:
    if not isinstance(spec, dict) or not {"n", "seed"} <= set(spec):
        raise OptionError(f"{where}: sample needs n and seed (and optionally body_mass_kg [lo, hi], scale_sd, prefix)")
    n, seed = spec["n"], spec["seed"]
    if not (isinstance(n, int) and 1 <= n <= 10000) or not isinstance(seed, int):
        raise OptionError(f"{where}: sample.n must be an integer in [1, 10000] and seed an integer")
    lo, hi = spec.get("body_mass_kg", [70.0, 70.0])
    sd = float(spec.get("scale_sd", 0.05))
    if not (0 < lo <= hi < 1000) or not (0 <= sd <= 0.2):
        raise OptionError(f"{where}: sample.body_mass_kg [lo, hi] in (0, 1000) kg and scale_sd in [0, 0.2]")
    prefix = str(spec.get("prefix", "sample"))
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        g = float(np.clip(rng.normal(1.0, sd), 0.7, 1.3))
        factors = {b: float(np.clip(g * rng.normal(1.0, sd / 2), 0.7, 1.3))
                   for b in ("thorax", "clavicle", "scapula", "humerus", "ulna", "radius", "hand")}
        out.append(_subject({"name": f"{prefix}{i:03d}", "body_mass_kg": float(rng.uniform(lo, hi)), "scale": factors},
                            f"{where} draw {i}"))
    return out


def load_subjects(path: str | Path) -> list[Subject]:
    """Subjects from a YAML/JSON list (module docstring); names must be unique."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ModelFileError(f"subjects file {path}: unreadable ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, list) or not data:
        raise OptionError(f"subjects file {path}: a non-empty list of subjects")
    subjects: list[Subject] = []
    for k, entry in enumerate(data):
        where = f"{path} entry {k}"
        if not isinstance(entry, dict):
            raise OptionError(f"{where}: a mapping (name, body_mass_kg, ...) or {{sample: ...}}")
        subjects += _sampled(entry["sample"], where) if set(entry) == {"sample"} else [_subject(entry, where)]
    names = [s.name for s in subjects]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise OptionError(f"subjects file {path}: names {dup} appear more than once")
    return subjects


def scale_model(model: Model, subject: Subject, folder: str | Path | None = None) -> ShoulderModel:
    """``model`` scaled to ``subject`` (files written into ``folder``, default a new temporary folder).

    Per-body factors: from ``segment_lengths_m`` (uniform: given / :func:`segment_lengths`) and ``scale``;
    bodies without either get 1. Mass ratio: subject's body mass / the model's. Optimal fibre and tendon slack
    lengths follow the musculotendon length ratio at the rest posture (OpenSim's scale tool); F0 as
    ``force_scaling`` says.
    """
    base = segment_lengths(model)
    factors: dict[str, Any] = {b: subject.segment_lengths_m[b] / base[b] for b in subject.segment_lengths_m}
    factors.update(subject.scale)
    mass = subject.body_mass_kg if subject.body_mass_kg is not None else model.body_mass
    ratio = mass / model.body_mass
    out = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix=f"shoulder_pin_{subject.name}_"))
    geometry = out / "geometry"
    write_scaled_model(model.urdf_path, model.muscles_path, geometry, factors, ratio, label=subject.name)
    scaled_geometry = load_model(geometry / "shoulder.urdf", body_mass=mass)
    if not isinstance(model, ShoulderModel):
        raise OptionError("scale_model needs a ShoulderModel (load_model())")
    length_ratio = rest_length_ratio(model, scaled_geometry, model.muscle_names)
    write_scaled_model(model.urdf_path, model.muscles_path, out, factors, ratio, length_ratio=length_ratio,
                       force_scaling=subject.force_scaling, label=subject.name)
    return load_model(out / "shoulder.urdf", body_mass=mass)


def population_olo(model: Model, subjects: Sequence[Subject], elevations: Sequence[float] | np.ndarray,
                   muscles: Sequence[str], masses: Sequence[float] | np.ndarray, out_dir: str | Path, *,
                   plane: float = 0.0, axial: float = 0.0,
                   step_deg: float = 1.0, resume: bool = False, scheduler: str | None = None, workers: int = 1,
                   plots: bool | str = "auto", progress: Callable[[str, int, int], None] | None = None,
                   **options: Any) -> dict[str, Any]:
    """The OLO study (:func:`~shoulder_pin.olo.report.olo_report`) of every subject on one engine.

    Each subject's scaled model goes to ``out_dir/<name>/model`` and its report to ``out_dir/<name>``;
    ``out_dir/population.json`` and ``population.csv`` hold per subject and muscle the circular mean OLO over
    the trajectory [deg] and the share of postures with a valid OLO. ``progress(subject, done, total)``.
    """
    from shoulder_pin.olo.engine import Engine
    from shoulder_pin.olo.report import olo_report

    out = Path(out_dir)
    summary: dict[str, Any] = {"plane_deg": plane, "axial_deg": axial, "elevation_deg": list(map(float, elevations)),
                               "masses_kg": list(map(float, masses)), "muscles": list(muscles), "subjects": {}}
    rows = [["subject", "body_mass_kg", "muscle", "mean_olo_deg", "valid_share"]]
    with Engine(model, scheduler=scheduler, workers=workers) as engine:
        for subject in subjects:
            folder = out / subject.name
            scaled = scale_model(model, subject, folder / "model")
            postures = [scaled.rhythm_posture(float(e), plane, axial) for e in elevations]
            n_post = len(postures)
            say = (lambda k, s=subject.name, n=n_post: progress(s, k, n)) if progress is not None else None
            rep = olo_report(scaled, postures, elevations, muscles, masses, folder, step_deg=step_deg, resume=resume,
                             plane=plane, plots=plots, progress=say, engine=engine, **options)
            per = {}
            for name in muscles:
                olos = [p["olo_deg"] for p in rep["muscles"][name]["postures"] if p["olo_deg"] is not None]
                mean = circular_mean_deg(olos) if olos else None
                share = len(olos) / len(postures)
                per[name] = {"mean_olo_deg": mean, "valid_share": share}
                rows.append([subject.name, repr(scaled.body_mass), name, "" if mean is None else repr(mean), repr(share)])
            summary["subjects"][subject.name] = {"body_mass_kg": scaled.body_mass,
                                                 "segment_lengths_m": segment_lengths(scaled), "muscles": per}
    write_text_atomic(out / "population.json", json.dumps(to_jsonable(summary), indent=1, allow_nan=False))
    write_text_atomic(out / "population.csv", "".join(",".join(map(str, r)) + "\n" for r in rows))
    return summary


def rest_length_ratio(before: ShoulderModel, after: ShoulderModel, names: Sequence[str]) -> dict[str, float]:
    """Per muscle of ``names``: its musculotendon length at the rest posture (the rhythm at 0°) in ``after`` over
    that in ``before`` — how OpenSim's scale tool scales fibre and tendon slack lengths."""
    lengths = [dict(zip(m.muscle_names, m.muscle_lengths(m.rhythm_posture(0.0)).tolist())) for m in (before, after)]
    return {n: lengths[1][n] / lengths[0][n] for n in names}


def fitted_scale_factors(reference: Model, subject: Model, min_points: int = 3) -> dict[str, np.ndarray]:
    """Per-body scale factors (3,) that map ``reference``'s body-fixed points onto ``subject``'s, fitted axis by
    axis by least squares over the points both models share: the muscles' path points (same muscle, same
    point) and the joint centres. The inverse of OpenSim's scale tool for a subject-scaled copy of a model;
    a body with fewer than ``min_points`` shared points gets 1."""
    pairs: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    theirs = {m.name: m for m in subject.muscles}
    for mine in reference.muscles:
        other = theirs.get(mine.name)
        if other is None or len(other.points) != len(mine.points):
            continue
        for p, q in zip(mine.points, other.points):
            if p.body == q.body and hasattr(p, "location") and hasattr(q, "location"):  # fixed points
                pairs.setdefault(p.body, []).append((np.asarray(p.location, float), np.asarray(q.location, float)))
    for name, joint in reference.joints.items():
        other_joint = subject.joints.get(name)
        if other_joint is None:
            continue
        pairs.setdefault(joint.parent, []).append((np.asarray(joint.centre_in_parent, float),
                                                   np.asarray(other_joint.centre_in_parent, float)))
        pairs.setdefault(joint.child, []).append((np.asarray(joint.centre_in_child, float),
                                                  np.asarray(other_joint.centre_in_child, float)))
    factors = {}
    for body, pts in pairs.items():
        if len(pts) < min_points:
            continue
        g, s = np.array([a for a, _b in pts]), np.array([b for _a, b in pts])
        den = (g * g).sum(axis=0)
        factors[body] = np.where(den > 1e-12, (g * s).sum(axis=0) / np.where(den > 1e-12, den, 1.0), 1.0)
    return factors


def write_supplement_for(model_dir: str | Path, reference: ShoulderModel | None = None) -> tuple[Path, dict[str, np.ndarray]]:
    """Write ``supplement.yaml`` (the elbow muscles and ligaments the source lacks) into ``model_dir``, the packaged
    model's supplement scaled to the model there: body factors from :func:`fitted_scale_factors` (a subject-scaled
    copy of the source model) for the thorax, clavicle and scapula, the humerus's length ratio for the arm's
    bodies; fibre and tendon slack lengths by the musculotendon length ratio at the rest posture, F0 unchanged
    (OpenSim's scale tool). Returns the path and the factors.

    Raises:
        ModelFileError: the reference model has no supplement, or the model in ``model_dir`` is unreadable.
    """
    from shoulder_pin.model.scale import scale_supplement

    ref = reference if reference is not None else load_model()
    if ref.supplement_path is None:
        raise ModelFileError("the reference model has no supplement.yaml to scale")
    out = Path(model_dir)
    subject = load_model(out / "shoulder.urdf", supplement=False)
    fitted = fitted_scale_factors(ref, subject)
    # the girdle: per-axis factors fitted to its many shared points; the arm (few shared points along a long
    # bone): uniform, the humerus's GH-to-elbow length ratio, for the humerus and the forearm bodies
    arm = segment_lengths(subject)["humerus"] / segment_lengths(ref)["humerus"]
    chosen: dict[str, Any] = {b: fitted[b] for b in ("thorax", "clavicle", "scapula") if b in fitted}
    chosen.update({b: arm for b in ("humerus", "ulna", "radius", "hand")})
    f = scale_factors(chosen)
    label = f"the model in {out.name} (girdle factors fitted to its muscle points and joint centres, arm by its length)"
    source_names = set(subject.muscle_names)
    names = [n for n in ref.muscle_names if n not in source_names]  # the supplement's muscles
    with tempfile.TemporaryDirectory(prefix="shoulder_pin_supplement_") as tmp:
        scale_supplement(ref.supplement_path, Path(tmp), f, None, 1.0, label)
        geometry = load_model(out / "shoulder.urdf", supplement=Path(tmp) / "supplement.yaml")
        length_ratio = rest_length_ratio(ref, geometry, names)
    path = scale_supplement(ref.supplement_path, out, f, length_ratio, 1.0, label)
    load_model(out / "shoulder.urdf")  # the written supplement loads with the model
    return path, f

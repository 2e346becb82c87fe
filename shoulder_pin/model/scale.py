"""Scaling the model files to a subject, the way OpenSim's scale tool does.

Given per-body scale factors ``s = (sx, sy, sz)`` (each body's own frame) and a body-mass ratio, the files
``shoulder.urdf`` + ``muscles.yaml`` are rewritten:

* everything fixed in a body's frame is multiplied component-wise by that body's factors: joint origins
  (URDF, in the parent link's frame), joint centres in parent and child, landmarks (marker joints), centres
  of mass, muscle path points, the knots of moving path points, wrap-object translations;
* wrap-object sizes are scaled by the body's factors taken along the obstacle's own axes
  (``‖S·R·e_i‖``): sphere radius by their mean, cylinder radius by the mean of its two cross-section axes and
  length by its axis, ellipsoid radii axis by axis; the scapulothoracic ellipsoid (thorax frame) likewise;
* masses are multiplied by the mass ratio (OpenSim's "preserve mass distribution"), and inertias follow
  the scaled second moments of mass: ``Σ = tr(I)/2·1 − I``, ``Σ' = ratio · S Σ S``, ``I' = tr(Σ')·1 − Σ'``
  (exact for a rigid body stretched by S);
* muscles (OpenSim ``Muscle::postScale``): optimal fibre length and tendon slack length are multiplied by
  the ratio of the musculotendon length after and before scaling at the rest posture (``length_ratio``,
  computed by the caller from the two models' paths, since paths are a stage above this one), so the
  fibre-to-tendon proportions are kept; the peak isometric force F0 is unchanged (OpenSim's default) or,
  with ``force_scaling="mass^(2/3)"``, multiplied by ratio^(2/3) (a muscle's cross-section scales with
  mass^(2/3) under geometric similarity).

The rewritten files are plain URDF and YAML (``dump_model_file``: schema-checked, no aliases) with a header naming the scaling.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from shoulder_pin.errors import ModelFileError, OptionError
from shoulder_pin.model.io.model_file import dump_model_file, load_model_file
from shoulder_pin.model.io.xml_safe import parse_model_xml

__all__ = ["FORCE_SCALINGS", "scale_factors", "scale_supplement", "write_scaled_model"]

#: how peak isometric forces scale: OpenSim's default (unchanged) or with mass^(2/3)
FORCE_SCALINGS = ("none", "mass^(2/3)")
_BODIES = ("thorax", "clavicle", "scapula", "humerus", "ulna", "radius", "hand")


def scale_factors(factors: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Per-body factors (3,) from ``{body: s}`` (s a number or three numbers, > 0); bodies not named get 1."""
    out = {b: np.ones(3) for b in _BODIES}
    for body, value in factors.items():
        if body not in _BODIES:
            raise OptionError(f"scale factor for unknown body {body!r}; bodies: {', '.join(_BODIES)}")
        s = np.broadcast_to(np.asarray(value, dtype=float), (3,)).astype(float) if np.ndim(value) <= 1 else None
        if s is None or s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise OptionError(f"scale factor of {body}: a positive number or three, got {value!r}")
        out[body] = s
    return out


def _vec(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split()])


def _fmt(v: np.ndarray) -> str:
    return " ".join(repr(float(x)) for x in v)


def _link_bodies(root: ET.Element) -> dict[str, str]:
    """The body each URDF link belongs to (a body link itself, or the body its chain of joints hangs from)."""
    parent = {j.find("child").get("link"): j.find("parent").get("link") for j in root.iter("joint")}  # type: ignore[union-attr]
    out = {}
    for link in root.iter("link"):
        name = link.get("name", "")
        cur: str = name
        while cur not in _BODIES and cur in parent:
            cur = str(parent[cur])
        out[name] = cur if cur in _BODIES else "thorax"
    return out


def _scaled_inertia(el: ET.Element, S: np.ndarray, ratio: float) -> None:
    g = {k: float(el.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    inertia = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    sigma = ratio * (np.diag(S) @ sigma @ np.diag(S))
    new = np.trace(sigma) * np.eye(3) - sigma
    for k, (a, b) in {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2), "izz": (2, 2)}.items():
        el.set(k, repr(float(new[a, b])))


def _local_factors(S: np.ndarray, rotation: Any) -> np.ndarray:
    R = np.asarray(rotation, dtype=float)
    return np.linalg.norm(np.diag(S) @ R, axis=0)


def _scale_wrap_objects(wraps: list[dict[str, Any]], f: dict[str, np.ndarray]) -> None:
    """Wrap objects of a muscle or supplement file, scaled in place with their bodies."""
    for w in wraps:
        S = f[w["body"]]
        w["translation"] = (np.asarray(w["translation"]) * S).tolist()
        loc = _local_factors(S, w["rotation"])
        if w["type"] == "sphere":
            w["radius"] = float(w["radius"] * loc.mean())
        elif w["type"] == "cylinder":
            w["radius"] = float(w["radius"] * loc[:2].mean())
            w["length"] = float(w["length"] * loc[2])
        elif w["type"] == "ellipsoid":
            w["radii"] = (np.asarray(w["radii"]) * loc).tolist()
        else:  # pragma: no cover - the schema allows these three
            raise ModelFileError(f"wrap object {w['name']}: cannot scale type {w['type']!r}")


def _scale_muscles(muscles: list[dict[str, Any]], f: dict[str, np.ndarray], length_ratio: Mapping[str, float] | None,
                   force: float) -> None:
    """Muscles of a muscle or supplement file, scaled in place: points with their bodies, fibre and tendon
    lengths with the musculotendon length ratio, F0 by ``force``."""
    for m in muscles:
        for p in m["points"]:
            S = f[p["body"]]
            if "location" in p:
                p["location"] = (np.asarray(p["location"]) * S).tolist()
            else:
                for k, a in enumerate("xyz"):
                    p[a]["y"] = (np.asarray(p[a]["y"]) * S[k]).tolist()
        r = 1.0 if length_ratio is None else float(length_ratio[m["name"]])
        if not (np.isfinite(r) and r > 0):
            raise OptionError(f"length ratio of {m['name']} must be positive, got {r!r}")
        m["optimal_fiber_length"] = float(m["optimal_fiber_length"] * r)
        m["tendon_slack_length"] = float(m["tendon_slack_length"] * r)
        m["max_isometric_force"] = float(m["max_isometric_force"] * force)


def scale_supplement(path: str | Path, out: str | Path, f: dict[str, np.ndarray],
                     length_ratio: Mapping[str, float] | None, force: float, label: str) -> Path:
    """The supplement ``path`` (``supplement.yaml``: elbow muscles, their wraps, ligaments) scaled like the muscle
    file by the body factors ``f`` and written to ``out/supplement.yaml``; a ligament's slack length with the
    mean factor of its two bodies. Returns the written path."""
    import yaml

    from shoulder_pin.fileio import write_text_atomic
    from shoulder_pin.model.io.model_file import _NoAliasLoader

    raw = yaml.load(Path(path).read_text(encoding="utf-8"), Loader=_NoAliasLoader)  # noqa: S506 - the safe loader
    _scale_wrap_objects(raw["wrap_objects"], f)
    _scale_muscles(raw["muscles"], f, length_ratio, force)
    for lig in raw["ligaments"]:
        for p in lig["points"]:
            p["location"] = (np.asarray(p["location"]) * f[p["body"]]).tolist()
        if "slack_length" in lig:
            lig["slack_length"] = float(lig["slack_length"] * np.mean([f[p["body"]].mean() for p in lig["points"]]))
    return write_text_atomic(Path(out) / "supplement.yaml", f"# scaled by shoulder_pin (model/scale.py) for {label}\n"
                             + yaml.safe_dump(raw, sort_keys=False, width=120))


def write_scaled_model(urdf_path: str | Path, muscles_path: str | Path, out_dir: str | Path, factors: Mapping[str, Any],
                       mass_ratio: float = 1.0, *, length_ratio: Mapping[str, float] | None = None,
                       force_scaling: str = "none", label: str = "subject") -> tuple[Path, Path]:
    """Write the scaled ``shoulder.urdf`` and ``muscles.yaml`` into ``out_dir`` (see the module docstring).

    ``factors``: ``{body: s}``; ``mass_ratio``: subject's body mass / the model's; ``length_ratio``: per muscle
    name, musculotendon length after / before scaling at the rest posture (None: fibre and tendon lengths kept).
    Returns the two paths.
    """
    if force_scaling not in FORCE_SCALINGS:
        raise OptionError(f"force_scaling {force_scaling!r}; valid: {', '.join(FORCE_SCALINGS)}")
    if not (np.isfinite(mass_ratio) and mass_ratio > 0):
        raise OptionError(f"mass_ratio must be positive, got {mass_ratio!r}")
    f = scale_factors(factors)
    urdf_path, muscles_path, out = Path(urdf_path), Path(muscles_path), Path(out_dir)
    root = parse_model_xml(urdf_path.read_bytes(), urdf_path, "URDF")
    bodies = _link_bodies(root)
    for joint in root.iter("joint"):
        origin = joint.find("origin")
        par = joint.find("parent")
        if origin is not None and par is not None and origin.get("xyz"):
            origin.set("xyz", _fmt(_vec(origin.get("xyz", "0 0 0")) * f[bodies.get(par.get("link", ""), "thorax")]))
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        S = f[bodies[link.get("name", "")]]
        origin, mass, inertia = inertial.find("origin"), inertial.find("mass"), inertial.find("inertia")
        if origin is not None and origin.get("xyz"):
            origin.set("xyz", _fmt(_vec(origin.get("xyz", "0 0 0")) * S))
        if mass is not None:
            mass.set("value", repr(float(mass.get("value", "0")) * mass_ratio))
        if inertia is not None:
            _scaled_inertia(inertia, S, mass_ratio)
    raw = copy.deepcopy(load_model_file(muscles_path))
    for j in raw["joints"].values():
        j["centre_in_parent"] = (np.asarray(j["centre_in_parent"]) * f[j["parent"]]).tolist()
        j["centre_in_child"] = (np.asarray(j["centre_in_child"]) * f[j["child"]]).tolist()
    st = raw["scapulothoracic"]
    st["centre"] = (np.asarray(st["centre"]) * f["thorax"]).tolist()
    st["radii"] = (np.asarray(st["radii"]) * _local_factors(f["thorax"], st["rotation"])).tolist()
    _scale_wrap_objects(raw["wrap_objects"], f)
    force = mass_ratio ** (2.0 / 3.0) if force_scaling == "mass^(2/3)" else 1.0
    _scale_muscles(raw["muscles"], f, length_ratio, force)
    out.mkdir(parents=True, exist_ok=True)
    from shoulder_pin.fileio import write_text_atomic

    header = f"<!-- scaled by shoulder_pin (model/scale.py) for {label}: body factors, mass ratio {mass_ratio:g} -->\n"
    text = ET.tostring(root, encoding="unicode")
    urdf_out = write_text_atomic(out / "shoulder.urdf", '<?xml version="1.0"?>\n' + header + text + "\n")

    supplement = muscles_path.with_name("supplement.yaml")
    if supplement.is_file():
        scale_supplement(supplement, out, f, length_ratio, force, label)
    yaml_out = write_text_atomic(out / "muscles.yaml", dump_model_file(
        raw, f"scaled by shoulder_pin (model/scale.py) for {label}; mass ratio {mass_ratio:g}, forces {force_scaling}"))
    return urdf_out, yaml_out

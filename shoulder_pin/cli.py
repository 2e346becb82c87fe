"""The ``shoulder-pin`` command line: argument parsing and printing only, no mechanics.

Exit status: 0 success, 1 bad input (message on stderr), 2 an infeasible pose or load.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from shoulder_pin.errors import ShoulderPinError

__all__ = ["main"]


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def _print_json(obj: Any) -> None:
    print(json.dumps(_jsonable(obj), indent=1, allow_nan=False))


def _load(args: argparse.Namespace):  # noqa: ANN202 - returns ShoulderModel
    from shoulder_pin.shoulder import load_model

    return load_model(args.model, body_mass=args.body_mass)


# -- commands ----------------------------------------------------------------------------------------

def cmd_info(args: argparse.Namespace) -> int:
    from shoulder_pin.model import BODIES

    model = _load(args)
    masses = model.body_masses
    info = {
        "model": model.source.get("model", ""),
        "urdf": str(model.urdf_path),
        "body_mass_kg": model.body_mass,
        "arm_mass_kg": model.arm_mass,
        "arm_mass_pct_body_mass": 100 * model.arm_mass / model.body_mass,
        "bodies": {b: {"mass_kg": masses[b]} for b in BODIES},
        "joints": {k: {"parent": j.parent, "child": j.child, "centre_in_parent_m": j.centre_in_parent}
                   for k, j in model.joints.items()},
        "n_muscles": model.n_muscles,
        "muscles": [{"name": m.name, "max_isometric_force_N": m.max_isometric_force,
                     "optimal_fiber_length_m": m.optimal_fiber_length,
                     "tendon_slack_length_m": m.tendon_slack_length,
                     "aliases": sorted(a for a, t in model.aliases.items() if t == (m.name,)),
                     "wraps": [w.obstacle for w in m.wraps]} for m in model.muscles],
        "obstacles": [{"name": o.name, "type": o.kind, "body": o.body, "quadrant": o.quadrant, "active": o.active}
                      for o in model.obstacles.values()],
        "landmarks": list(model.landmark_names),
    }
    if args.json:
        _print_json(info)
        return 0
    print(f"{info['model']}")
    print(f"URDF: {info['urdf']}")
    print(f"body mass {model.body_mass:.1f} kg; arm {model.arm_mass:.3f} kg = {info['arm_mass_pct_body_mass']:.2f} %")
    print("\nbody        mass [kg]")
    for b in BODIES:
        print(f"  {b:<10}{masses[b]:9.4f}")
    print(f"\n{model.n_muscles} muscles (F0 [N], l_opt [mm], l_slack [mm], wraps, aliases):")
    for m in info["muscles"]:
        print(f"  {m['name']:<27}{m['max_isometric_force_N']:8.1f}{1000 * m['optimal_fiber_length_m']:7.1f}"
              f"{1000 * m['tendon_slack_length_m']:7.1f}  {','.join(m['wraps']) or '-':<26}{','.join(m['aliases'])}")
    print(f"\n{len(info['obstacles'])} obstacles: " + ", ".join(f"{o['name']} ({o['type']}, {o['body']})"
                                                          for o in info["obstacles"]))
    print(f"landmarks: {', '.join(model.landmark_names)}")
    return 0


def cmd_posture(args: argparse.Namespace) -> int:
    from shoulder_pin.rhythm import rhythm_posture

    model = _load(args)
    result = rhythm_posture(model, args.elevation, args.plane, args.axial, elbow_flexion=args.elbow_flexion)
    posture = result.posture
    angles = model.isb_angles(posture)
    landmarks = {n: model.landmark(posture, n) for n in model.landmark_names}
    out = {
        "input": {"elevation_deg": args.elevation, "plane_deg": args.plane, "axial_deg": args.axial},
        "isb_deg": angles,
        "dsem_deg": {"clavicle_YZX": result.clavicle_deg, "scapula_YZX": result.scapula_deg,
                     "humerus_YZY": result.humerus_deg},
        "rhythm_regression_deg": {"clavicle_YZX": result.regression_clavicle_deg,
                                  "scapula_YZX": result.regression_scapula_deg},
        "contact_residual_m": dict(zip(model.thoracic_ellipsoid.landmarks, result.residual_m)),
        "q": posture.q,
        "landmarks_m": landmarks,
    }
    if args.json:
        _print_json(out)
        return 0
    print(f"humerothoracic elevation {args.elevation}°, plane {args.plane}°, axial {args.axial}°")
    print("\nISB angles [deg] (relative to the thorax; ac, gh: joint angles)")
    for k, v in angles.items():
        print(f"  {k:<9}" + "".join(f"{x:9.2f}" for x in v))
    print("\nTS / AI distance from their contact ellipsoids [mm]: "
          + ", ".join(f"{1000 * r:.2e}" for r in result.residual_m))
    print("\nlandmarks in the thorax frame [mm]")
    for n, p in landmarks.items():
        print(f"  {n:<26}" + "".join(f"{1000 * x:9.1f}" for x in p))
    return 0


def cmd_import_osim(args: argparse.Namespace) -> int:
    from shoulder_pin.io.opensim import import_osim

    paths = import_osim(args.file, args.out)
    for kind, path in paths.items():
        print(f"wrote {kind}: {path}")
    return 0


# -- parser --------------------------------------------------------------------------------------------

def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="shoulder-pin", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version="shoulder_pin 0.1.0")
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, func: Callable[[argparse.Namespace], int], help_text: str, model: bool = True):
        p = sub.add_parser(name, help=help_text, description=help_text)
        if model:
            p.add_argument("--model", default=None, help="shoulder.urdf or its folder (default: packaged model)")
            p.add_argument("--body-mass", type=float, default=70.0, help="body mass [kg] (default 70)")
        p.set_defaults(func=func)
        return p

    p = add("info", cmd_info, "bodies, masses, muscles and obstacles of the model")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")

    p = add("posture", cmd_posture, "rhythm posture: ISB angles and landmark positions")
    p.add_argument("--elevation", type=float, required=True, help="humerothoracic elevation [deg]")
    p.add_argument("--plane", type=float, default=0.0, help="plane of elevation [deg] (0 coronal, 90 sagittal)")
    p.add_argument("--axial", type=float, default=0.0, help="humerus axial rotation [deg]")
    p.add_argument("--elbow-flexion", type=float, default=0.0, help="elbow flexion [deg]")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")

    p = add("import-osim", cmd_import_osim, "convert an OpenSim thoracoscapular model to URDF + YAML", model=False)
    p.add_argument("file", help="the .osim file")
    p.add_argument("--out", required=True, help="output folder")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``shoulder-pin`` console script."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ShoulderPinError as exc:
        print(f"shoulder-pin {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

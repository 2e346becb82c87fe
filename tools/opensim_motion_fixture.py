#!/usr/bin/env python
"""Write an OpenSim-assembled abduction as a ``.mot`` test fixture, with OpenSim's body origins as JSON.

With OpenSim 4.6 on the thoracoscapular model: the thorax is tilted as in a measured motion
(``ground_thorax_rot_x/y/z`` = 6°, −4°, −8°: 10.8° from upright, translations at their defaults); the humerus
is raised in the scapular plane (plane_elv 30°, or ``--plane``; shoulder_elv 15° → 120°, axial_rot 20° → 0°) with the
elbow flexed 10° → 50°; the girdle coordinates start from a rough rhythm (clavicle elevation and
retraction, scapular upward rotation growing with elevation) and ``Model.assemble`` then moves them so
that the AC point constraint holds (the thorax, GH and forearm coordinates are locked while assembling).
For every frame it records the assembled coordinates and every body's origin, in ground and in the
thorax frame, and writes

* ``OUT.mot``: the coordinates in degrees (``inDegrees=yes``; translations in m), through OpenSim's own
  ``STOFileAdapter`` from a ``TimeSeriesTable`` at 100 Hz;
* ``OUT.json``: per frame the body origins [m] in the thorax frame, the thorax rotation in ground and the
  AC constraint error after assembly [m].

The default suite's ``tests/test_motion.py`` reads ``tests/data/abduction_tilted.mot`` with
``shoulder_pin.read_motion`` and checks the bodies against the JSON (≤ 0.5 mm). Usage::

    python tools/opensim_motion_fixture.py [--osim PATH] [--frames N] [--plane DEG] [--dt S] [--out tests/data/abduction_tilted]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

try:
    import opensim as osim
except ImportError:  # pragma: no cover - depends on the environment
    sys.exit("tools/opensim_motion_fixture.py needs the 'opensim' Python package (OpenSim 4.6).")

REPO = Path(__file__).resolve().parent.parent
DEFAULT_OSIM = REPO.parent / "shared" / "reference" / "seth2019-thoracoscapular" / "ThoracoscapularShoulderModel.osim"
BODIES = ("thorax", "clavicle", "scapula", "humerus", "ulna", "radius", "hand")
#: coordinates held while assembling (the girdle's six move to satisfy the AC constraint)
LOCKED = ("ground_thorax_rot_x", "ground_thorax_rot_y", "ground_thorax_rot_z", "ground_thorax_tx",
          "ground_thorax_ty", "ground_thorax_tz", "plane_elv", "shoulder_elv", "axial_rot", "elbow_flexion",
          "pro_sup")
TRANSLATIONS = ("ground_thorax_tx", "ground_thorax_ty", "ground_thorax_tz")


def frame_targets(s: float, defaults: dict[str, float], plane_deg: float = 30.0) -> dict[str, float]:
    """The coordinates [rad, m] set before assembly at progress ``s`` ∈ [0, 1] of the elevation in the plane
    ``plane_deg`` (``plane_elv``: 0 frontal, 30 scapular, 90 sagittal)."""
    d = math.radians
    elev = d(15 + 105 * s)
    return {
        "ground_thorax_rot_x": d(6.0), "ground_thorax_rot_y": d(-4.0), "ground_thorax_rot_z": d(-8.0),
        "plane_elv": d(plane_deg), "shoulder_elv": elev, "axial_rot": d(20 - 20 * s),
        "elbow_flexion": d(10 + 40 * s), "pro_sup": defaults["pro_sup"],
        "clav_prot": defaults["clav_prot"] - d(15) * s, "clav_elev": defaults["clav_elev"] + d(10) * s,
        "scapula_abduction": defaults["scapula_abduction"] - d(10) * s,
        "scapula_elevation": defaults["scapula_elevation"] + d(5) * s,
        "scapula_upward_rot": defaults["scapula_upward_rot"] + d(30) * s,
        "scapula_winging": defaults["scapula_winging"],
    }


def transform(model, state, body: str) -> tuple[np.ndarray, np.ndarray]:
    t = model.getBodySet().get(body).getTransformInGround(state)
    R = np.array([[t.R().get(i, j) for j in range(3)] for i in range(3)])
    return R, np.array([t.p().get(i) for i in range(3)])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--osim", type=Path, default=DEFAULT_OSIM)
    ap.add_argument("--frames", type=int, default=36)
    ap.add_argument("--plane", type=float, default=30.0, metavar="DEG",
                    help="plane of elevation (plane_elv) [deg]: 0 frontal, 30 scapular (the fixture), 90 sagittal")
    ap.add_argument("--dt", type=float, default=0.01, metavar="S", help="time between frames [s]")
    ap.add_argument("--out", type=Path, default=REPO / "tests" / "data" / "abduction_tilted")
    args = ap.parse_args(argv)
    model = osim.Model(str(args.osim))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    defaults = {n: coords.get(n).getValue(state) for n in names}
    table = osim.TimeSeriesTable()
    table.setColumnLabels(names)
    frames = []
    for k in range(args.frames):
        s = k / (args.frames - 1)
        for n, v in frame_targets(s, defaults, args.plane).items():
            c = coords.get(n)
            c.setLocked(state, False)
            c.setValue(state, v, False)
        for n in LOCKED:
            coords.get(n).setLocked(state, True)
        model.assemble(state)
        for n in LOCKED:
            coords.get(n).setLocked(state, False)
        model.realizePosition(state)
        con = osim.PointConstraint.safeDownCast(model.getConstraintSet().get(0))
        ends = [(osim.PhysicalFrame.safeDownCast(con.getConnectee(f"body_{i}")), getattr(con, f"get_location_body_{i}")())
                for i in (1, 2)]
        ac = [body.findStationLocationInGround(state, loc) for body, loc in ends]
        ac_error = float(np.linalg.norm([ac[0].get(i) - ac[1].get(i) for i in range(3)]))
        R_t, p_t = transform(model, state, "thorax")
        origins = {b: (R_t.T @ (transform(model, state, b)[1] - p_t)).tolist() for b in BODIES}
        values = [coords.get(n).getValue(state) for n in names]
        row = osim.RowVector([math.degrees(v) if n not in TRANSLATIONS else v for n, v in zip(names, values)])
        t = args.dt * k
        table.appendRow(t, row)
        frames.append({"time": t, "body_origins_in_thorax_m": origins, "thorax_rotation_in_ground": R_t.tolist(),
                       "ac_constraint_error_m": ac_error})
    table.addTableMetaDataString("inDegrees", "yes")
    table.addTableMetaDataString("header", "abduction_tilted")
    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    osim.STOFileAdapter.write(table, str(out.with_suffix(".mot")))
    meta = {"made_by": "tools/opensim_motion_fixture.py", "opensim": osim.__version__, "osim": args.osim.name,
            "units": "m; body origins in the thorax body frame (OpenSim axes: X anterior, Y up, Z right)",
            "frames": frames}
    out.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")
    worst = max(f["ac_constraint_error_m"] for f in frames)
    print(f"wrote {out.with_suffix('.mot')} and .json: {len(frames)} frames; largest AC constraint error "
          f"{worst:.2e} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())

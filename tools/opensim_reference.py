#!/usr/bin/env python
"""Generate OpenSim 4.6 reference data for the Seth et al. (2019) thoracoscapular shoulder model.

The script loads the ``.osim`` model with OpenSim, samples random postures of the shoulder girdle,
arm and forearm, assembles each one so that the acromioclavicular (AC) ``PointConstraint`` holds,
and writes what OpenSim computes for it (body poses, joint rotations, marker positions, muscle path
lengths and path points) to a JSON file that the shoulder_pin tests compare against.

It also checks four modelling conventions against OpenSim and prints the results:

(a) the GlenoHumeral ``CustomJoint`` rotation is ``Rot(a1, plane_elv) Rot(a2, shoulder_elv)
    Rot(a3, axial_rot)``, successive rotations about the axes of its ``SpatialTransform``;
(b) the sternoclavicular joint has the same form with ``clav_prot``, ``clav_elev`` and a third
    rotation (about (0, 1, 0)) that is constantly zero;
(c) each latissimus dorsi ``MovingPathPoint`` is located, in the thorax frame, at the
    ``SimmSpline`` of ``shoulder_elv`` times the ``MultiplierFunction`` scale;
(d) a muscle's length is its path length and nothing else: the straight segments between the
    points of its current path plus the arc lengths over the wrap surfaces.

Units and frames of the output
------------------------------
* lengths and positions in metres, angles in radians, times in microseconds;
* every position and rotation is expressed in the THORAX body frame (OpenSim axes: X anterior,
  Y superior, Z to the right). With the thorax pose ``(R_t, o_t)`` in ground,
  ``p_thorax = R_t^T (p_ground - o_t)`` and ``R_body_in_thorax = R_t^T R_body``;
* a rotation matrix ``R`` of a body in a frame maps body-frame components to that frame's
  components (``v_frame = R v_body``); it is stored as nested lists, row by row;
* relative rotations are ``R_child_in_parent = R_parent^T R_child``.

The thorax (the six ``ground_thorax`` coordinates) is locked at its default pose so that assembly
cannot move it. ``elbow_flexion`` and ``pro_sup``, locked in the source model, are unlocked so that
they can be sampled.

Usage::

    python tools/opensim_reference.py [--osim PATH] [--n-postures N] [--seed S] [--out PATH]
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import hashlib
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

try:
    import opensim as osim
except ImportError:  # pragma: no cover - depends on the environment
    sys.exit("tools/opensim_reference.py needs the 'opensim' Python package (OpenSim 4.6).")

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OSIM = (
    REPO_ROOT / ".." / "shared" / "reference" / "seth2019-thoracoscapular"
    / "ThoracoscapularShoulderModel.osim"
)
DEFAULT_OUT = REPO_ROOT / "tests" / "data" / "opensim_reference.json"

#: Bodies whose pose is recorded, in this order.
BODIES = ("clavicle", "scapula", "humerus", "ulna", "radius", "hand")

#: Coordinates locked in the source model that are unlocked to be sampled.
UNLOCK = ("elbow_flexion", "pro_sup")

#: Thorax coordinates; they keep their default value and are locked there.
THORAX_COORDINATES = (
    "ground_thorax_rot_x", "ground_thorax_rot_y", "ground_thorax_rot_z",
    "ground_thorax_tx", "ground_thorax_ty", "ground_thorax_tz",
)

#: Half-widths [rad] of the sampling intervals centred on the coordinate's default value.
AROUND_DEFAULT = {
    "clav_prot": 0.25,
    "clav_elev": 0.25,
    "scapula_abduction": 0.25,
    "scapula_elevation": 0.25,
    "scapula_upward_rot": 0.25,
    "scapula_winging": 0.25,
}

#: Absolute sampling intervals [rad].
ABSOLUTE_RANGES = {
    "plane_elv": (-0.3, 1.6),
    "shoulder_elv": (0.05, 2.2),
    "axial_rot": (-0.8, 1.0),
    "elbow_flexion": (0.0, 2.0),
    "pro_sup": (-1.0, 1.4),
}

#: A posture whose AC constraint error after assembly exceeds this distance [m] is dropped.
AC_TOLERANCE = 1e-6

#: Passes of the timing loop over all kept postures.
TIMING_REPEATS = 7

#: Joints whose rotation convention is checked: joint name -> (parent body, child body).
CHECKED_JOINTS = {
    "GlenoHumeral": ("scapula", "humerus"),
    "sternoclavicular": ("thorax", "clavicle"),
}

UNITS_AND_FRAMES = (
    "SI units: positions and lengths in m, angles and coordinates in rad, times in microseconds. "
    "All positions and rotations are expressed in the thorax body frame (OpenSim axes: X anterior, "
    "Y superior, Z right): p_thorax = R_t^T (p_ground - o_t), R_body_in_thorax = R_t^T R_body, "
    "with (R_t, o_t) the thorax pose in ground given in meta.thorax_in_ground. A rotation R of a "
    "body maps body-frame components to the expressing frame (v = R v_body), rows listed first. "
    "relative: R_sc = clavicle in thorax, R_ac = scapula in clavicle, R_gh = humerus in scapula, "
    "each R_parent^T R_child. muscle_lengths are GeometryPath lengths after realizePosition. "
    "muscle_path_points are the points of GeometryPath.getCurrentPath (active path points and the "
    "two tangent points of each active wrap); the path length is the sum of the straight segments "
    "between consecutive points, except that between two points of the same wrap object the arc "
    "length (included in muscle_wrap_arc_lengths) replaces the chord."
)


# --------------------------------------------------------------------------------------------
# small conversions
# --------------------------------------------------------------------------------------------

def vec3(v) -> np.ndarray:
    """A SimTK ``Vec3`` as a numpy array of shape (3,)."""
    return np.array([v.get(0), v.get(1), v.get(2)], dtype=float)


def mat33(rot) -> np.ndarray:
    """A SimTK ``Rotation`` (or ``Mat33``) as a numpy array of shape (3, 3)."""
    return np.array([[rot.get(i, j) for j in range(3)] for i in range(3)], dtype=float)


def axis_rotation(axis, angle: float) -> np.ndarray:
    """Rotation matrix of a right-handed rotation by ``angle`` [rad] about ``axis`` (normalised)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def rotation_angle(r: np.ndarray) -> float:
    """Angle [rad] of the rotation matrix ``r``, i.e. its geodesic distance from the identity.

    Uses ``|r - I|_F = 2 sqrt(2) sin(angle / 2)``, which stays accurate for tiny angles.
    """
    s = np.linalg.norm(np.asarray(r) - np.eye(3)) / (2.0 * np.sqrt(2.0))
    return float(2.0 * np.arcsin(np.clip(s, 0.0, 1.0)))


def as_list(a) -> list:
    """An array as nested lists of Python floats (so JSON writes them at full precision)."""
    return np.asarray(a, dtype=float).tolist()


def sha256_of(path: Path) -> str:
    """Hex SHA-256 digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 16), b""):
            h.update(chunk)
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# model set-up, sampling, assembly
# --------------------------------------------------------------------------------------------

def load_model(osim_path: Path):
    """Load the model, unlock the forearm, lock the thorax; return ``(model, default_state)``.

    ``default_state`` is the state returned by ``initSystem()``: every coordinate at its default
    value (``initSystem`` assembles it, which can move the girdle coordinates slightly).
    """
    geometry_dir = osim_path.parent / "geometry"
    if geometry_dir.is_dir():  # only silences "Couldn't find file *.vtp" warnings
        osim.ModelVisualizer.addDirToGeometrySearchPaths(str(geometry_dir))
    model = osim.Model(str(osim_path))
    model.initSystem()
    coords = model.getCoordinateSet()
    for name in UNLOCK:
        coords.get(name).setDefaultLocked(False)
    for name in THORAX_COORDINATES:
        coords.get(name).setDefaultLocked(True)
    state = model.initSystem()
    return model, state


def coordinate_names(model) -> list[str]:
    """Names of all coordinates, in the model's order."""
    cs = model.getCoordinateSet()
    return [cs.get(i).getName() for i in range(cs.getSize())]


def read_coordinates(model, state) -> dict[str, float]:
    """All coordinate values of ``state`` [rad; m for translations], in the model's order."""
    cs = model.getCoordinateSet()
    return {cs.get(i).getName(): float(cs.get(i).getValue(state)) for i in range(cs.getSize())}


def set_coordinates(model, state, q: dict[str, float]) -> None:
    """Write coordinate values into ``state`` without enforcing constraints (locked ones skipped)."""
    cs = model.getCoordinateSet()
    for name, value in q.items():
        c = cs.get(name)
        if not c.getLocked(state):
            c.setValue(state, value, False)


def sample_postures(default: dict[str, float], n: int, seed: int) -> list[dict[str, float]]:
    """Requested coordinate values [rad] for ``n`` postures; posture 0 is ``default`` itself.

    In the other postures each sampled coordinate is drawn uniformly from its interval
    (:data:`AROUND_DEFAULT` around its default value, or :data:`ABSOLUTE_RANGES`); all other
    coordinates (the thorax) keep their default value.
    """
    rng = np.random.default_rng(seed)
    postures = [dict(default)]
    for _ in range(n - 1):
        q = dict(default)
        for name, half in AROUND_DEFAULT.items():
            q[name] = float(default[name] + rng.uniform(-half, half))
        for name, (lo, hi) in ABSOLUTE_RANGES.items():
            q[name] = float(rng.uniform(lo, hi))
        postures.append(q)
    return postures


def ac_points_in_ground(model, state) -> tuple[np.ndarray, np.ndarray]:
    """The AC constraint points [m] of the clavicle and of the scapula, both in ground."""
    pc = osim.PointConstraint.safeDownCast(model.getConstraintSet().get("AC"))
    p1 = model.getBodySet().get("clavicle").findStationLocationInGround(state, pc.get_location_body_1())
    p2 = model.getBodySet().get("scapula").findStationLocationInGround(state, pc.get_location_body_2())
    return vec3(p1), vec3(p2)


def ac_error(model, state) -> float:
    """AC constraint error: distance [m] between the clavicle and scapula AC points."""
    p1, p2 = ac_points_in_ground(model, state)
    return float(np.linalg.norm(p1 - p2))


# --------------------------------------------------------------------------------------------
# recording one posture
# --------------------------------------------------------------------------------------------

def body_pose(model, state, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3, 3) and origin [m] (3,) of body ``name`` in ground."""
    x = model.getBodySet().get(name).getTransformInGround(state)
    return mat33(x.R()), vec3(x.p())


def path_of(muscle):
    """The muscle's ``GeometryPath``."""
    return muscle.getGeometryPath()


def current_path(state, muscle, to_thorax):
    """Points of the muscle's current path (thorax frame [m]), their labels and the wrap arc length.

    Labels are OpenSim's point names; a wrap tangent point is labelled ``wrap:<object>:<name>``.
    Returns ``(points, labels, wrap_arc_length, reconstructed_length)`` where the reconstructed
    length [m] is the sum of the chords between consecutive points, with the arc length replacing
    the chord between two points of the same wrap object (OpenSim's definition of path length).
    """
    cp = path_of(muscle).getCurrentPath(state)
    points, labels, wrap_objects, wrap_lengths = [], [], [], []
    for i in range(cp.getSize()):
        pp = cp.get(i)
        points.append(to_thorax(vec3(pp.getLocationInGround(state))))
        wp = osim.PathWrapPoint.safeDownCast(pp)
        if wp is not None and wp.getWrapObject() is not None:
            obj = wp.getWrapObject().getName()
            labels.append(f"wrap:{obj}:{pp.getName()}")
            wrap_objects.append(obj)
            wrap_lengths.append(float(wp.getWrapLength(state)))
        else:
            labels.append(pp.getName())
            wrap_objects.append(None)
            wrap_lengths.append(0.0)
    arc, length = 0.0, 0.0
    for i in range(1, len(points)):
        if wrap_objects[i] is not None and wrap_objects[i] == wrap_objects[i - 1]:
            arc += wrap_lengths[i]
            length += wrap_lengths[i]
        else:
            length += float(np.linalg.norm(points[i] - points[i - 1]))
    return points, labels, arc, length


def record_posture(
    model, state, requested: dict[str, float], sample_index: int, err: float
) -> tuple[dict, dict]:
    """Everything OpenSim reports for an assembled, position-realised ``state``.

    Returns ``(record, diagnostics)``: ``record`` goes to the JSON (thorax frame, SI units);
    ``diagnostics`` holds values only used by the convention checks.
    """
    r_t, o_t = body_pose(model, state, "thorax")

    def to_thorax(p_ground: np.ndarray) -> np.ndarray:
        return r_t.T @ (p_ground - o_t)

    bodies, rot = {}, {"thorax": np.eye(3)}
    for name in BODIES:
        r_b, p_b = body_pose(model, state, name)
        rot[name] = r_t.T @ r_b
        bodies[name] = {"R": as_list(rot[name]), "p": as_list(to_thorax(p_b))}

    relative = {
        "R_sc": as_list(rot["clavicle"]),
        "R_ac": as_list(rot["clavicle"].T @ rot["scapula"]),
        "R_gh": as_list(rot["scapula"].T @ rot["humerus"]),
    }

    markers = {}
    ms = model.getMarkerSet()
    for i in range(ms.getSize()):
        mk = ms.get(i)
        markers[mk.getName()] = as_list(to_thorax(vec3(mk.getLocationInGround(state))))

    lengths, path_points, path_labels, arcs = {}, {}, {}, {}
    muscle_length_vs_path, reconstruction = [], []
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        mu = muscles.get(i)
        name = mu.getName()
        length = float(path_of(mu).getLength(state))
        lengths[name] = length
        pts, labels, arc, rebuilt = current_path(state, mu, to_thorax)
        path_points[name] = [as_list(p) for p in pts]
        path_labels[name] = labels
        arcs[name] = arc
        muscle_length_vs_path.append(abs(float(mu.getLength(state)) - length))
        reconstruction.append(abs(rebuilt - length))

    record = {
        "sample_index": sample_index,
        "ac_error": err,
        "coordinates_requested": {k: float(v) for k, v in requested.items()},
        "coordinates": read_coordinates(model, state),
        "bodies": bodies,
        "relative": relative,
        "markers": markers,
        "muscle_lengths": lengths,
        "muscle_path_points": path_points,
        "muscle_path_point_names": path_labels,
        "muscle_wrap_arc_lengths": arcs,
    }
    diagnostics = {
        "rot": rot,
        "muscle_minus_path": max(muscle_length_vs_path),
        "path_minus_reconstruction": max(reconstruction),
        "moving_points": moving_point_locations(model, state, to_thorax),
    }
    return record, diagnostics


def moving_point_locations(model, state, to_thorax) -> dict[str, np.ndarray]:
    """Locations [m] in the thorax frame of every ``MovingPathPoint``, by point name."""
    out = {}
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        pps = path_of(muscles.get(i)).getPathPointSet()
        for j in range(pps.getSize()):
            pp = pps.get(j)
            if osim.MovingPathPoint.safeDownCast(pp) is not None:
                out[pp.getName()] = to_thorax(vec3(pp.getLocationInGround(state)))
    return out


# --------------------------------------------------------------------------------------------
# timing
# --------------------------------------------------------------------------------------------

def time_lengths(model, state, postures: list[dict[str, float]], expected: list[dict[str, float]]) -> dict:
    """Time OpenSim's muscle-length computation per posture [µs].

    For each posture the assembled coordinates are written into the state (not timed), then
    ``realizePosition`` plus one ``GeometryPath.getLength`` per muscle is timed with
    ``time.perf_counter``. Postures are visited in turn, :data:`TIMING_REPEATS` passes; a posture's
    time is its median over the passes, and the reported figure the median over postures. The
    time includes the Python-binding overhead of the calls, measured separately as the time of the
    same getLength calls on an already realised state (cached lengths).
    """
    muscles = model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    paths = [path_of(muscles.get(i)) for i in range(muscles.getSize())]
    per_posture = [[] for _ in postures]
    cached = []
    max_dev = 0.0
    for _ in range(TIMING_REPEATS):
        for k, q in enumerate(postures):
            set_coordinates(model, state, q)
            t0 = time.perf_counter()
            model.realizePosition(state)
            lengths = [p.getLength(state) for p in paths]
            t1 = time.perf_counter()
            _ = [p.getLength(state) for p in paths]
            t2 = time.perf_counter()
            per_posture[k].append((t1 - t0) * 1e6)
            cached.append((t2 - t1) * 1e6)
            ref = expected[k]
            max_dev = max(max_dev, max(abs(v - ref[n]) for n, v in zip(names, lengths)))
    medians = [statistics.median(t) for t in per_posture]
    return {
        "median_us_per_posture": statistics.median(medians),
        "min_us_per_posture": min(min(t) for t in per_posture),
        "max_of_posture_medians_us": max(medians),
        "cached_getLength_calls_median_us": statistics.median(cached),
        "repeats": TIMING_REPEATS,
        "n_muscles": len(paths),
        "max_length_deviation_from_record_m": max_dev,
        "what": (
            "time.perf_counter around model.realizePosition(state) + GeometryPath.getLength(state) "
            "for all muscles, after writing the posture's coordinates into the state with "
            "Coordinate.setValue(state, q, enforceConstraints=False); per posture the median of "
            "`repeats` passes, then the median over postures. cached_getLength_calls_median_us is "
            "the same getLength loop on the already realised state (binding overhead only)."
        ),
    }


# --------------------------------------------------------------------------------------------
# convention checks
# --------------------------------------------------------------------------------------------

def read_joint_axes(osim_path: Path, model) -> dict[str, list[tuple[str, np.ndarray]]]:
    """Rotation axes of the checked joints: joint -> [(coordinate name or '', axis)] x 3.

    Taken from ``tables/joint_axes.csv`` beside the model when present, else from the model.
    """
    table = osim_path.parent / "tables" / "joint_axes.csv"
    out: dict[str, list[tuple[str, np.ndarray]]] = {}
    if table.is_file():
        with open(table, newline="") as f:
            for row in csv.DictReader(f):
                if row["joint"] in CHECKED_JOINTS and row["transform_axis"].startswith("rotation"):
                    axis = np.array([float(v) for v in row["axis"].split()])
                    out.setdefault(row["joint"], []).append((row["coordinates"].strip(), axis))
        return out
    for joint in CHECKED_JOINTS:
        st = osim.CustomJoint.safeDownCast(model.getJointSet().get(joint)).getSpatialTransform()
        for i in range(3):
            ta = st.getTransformAxis(i)
            names = ta.getCoordinateNamesInArray()
            out.setdefault(joint, []).append((names.get(0) if names.getSize() else "", vec3(ta.getAxis())))
    return out


def offset_rotations(model, joint: str) -> tuple[np.ndarray, np.ndarray]:
    """Rotations of the joint's parent and child offset frames in their bodies."""
    j = model.getJointSet().get(joint)
    # keep the returned Transforms alive: R() is a reference into them
    x_p = j.getParentFrame().findTransformInBaseFrame()
    x_c = j.getChildFrame().findTransformInBaseFrame()
    return mat33(x_p.R()), mat33(x_c.R())


def check_joint(model, joint: str, axes, records, diags) -> dict:
    """Max deviation between OpenSim's and the composed ``Rot(a1,q1) Rot(a2,q2) Rot(a3,q3)``.

    A rotation without a coordinate has angle 0 (its function is ``Constant 0`` in the model).
    The child-in-parent body rotation is ``R_PO Rot1 Rot2 Rot3 R_CO^T`` with the offset frames.
    """
    parent, child = CHECKED_JOINTS[joint]
    r_po, r_co = offset_rotations(model, joint)
    worst_angle, worst_elem = 0.0, 0.0
    for rec, dg in zip(records, diags):
        q = rec["coordinates"]
        r = np.eye(3)
        for coord, axis in axes:
            r = r @ axis_rotation(axis, q[coord] if coord else 0.0)
        r = r_po @ r @ r_co.T
        osim_r = dg["rot"][parent].T @ dg["rot"][child]
        worst_angle = max(worst_angle, rotation_angle(r.T @ osim_r))
        worst_elem = max(worst_elem, float(np.max(np.abs(r - osim_r))))
    return {
        "formula": "R_PO * " + " * ".join(f"Rot({list(map(float, a))}, {c or '0'})" for c, a in axes) + " * R_CO^T",
        "offset_rotations_are_identity": bool(np.allclose(r_po, np.eye(3)) and np.allclose(r_co, np.eye(3))),
        "max_angle_error_rad": worst_angle,
        "max_abs_element_error": worst_elem,
    }


def parse_moving_points(osim_path: Path) -> dict[str, dict]:
    """``MovingPathPoint`` definitions from the .osim XML: name -> {axis: (coord, x, y, scale)}.

    Each location function is a ``SimmSpline`` (knots ``x``, values ``y``), possibly wrapped in a
    ``MultiplierFunction`` whose ``scale`` multiplies it.
    """
    root = ET.parse(osim_path).getroot()
    out = {}
    for mp in root.iter("MovingPathPoint"):
        entry = {"frame": mp.findtext("socket_parent_frame").strip()}
        for axis in "xyz":
            fn = mp.find(f"{axis}_location")
            coord = mp.findtext(f"socket_{axis}_coordinate").strip().rsplit("/", 1)[-1]
            scale = 1.0
            mult = fn.find("MultiplierFunction")
            if mult is not None:
                scale = float(mult.findtext("scale"))
                fn = mult.find("function")
            spline = fn.find("SimmSpline")
            xs = np.array([float(v) for v in spline.findtext("x").split()])
            ys = np.array([float(v) for v in spline.findtext("y").split()])
            entry[axis] = (coord, xs, ys, scale)
        out[mp.get("name")] = entry
    return out


def check_moving_points(model, osim_path: Path, records, diags) -> dict:
    """Compare OpenSim's MovingPathPoint locations with ``scale * linear-spline(q)`` (2 knots).

    Also probes OpenSim's own SimmSpline outside its knots (extrapolation) for the record.
    """
    defs = parse_moving_points(osim_path)
    worst, n_knots, example = 0.0, set(), None
    for rec, dg in zip(records, diags):
        for name, loc in dg["moving_points"].items():
            d = defs[name]
            pred = []
            for axis in "xyz":
                coord, xs, ys, scale = d[axis]
                n_knots.add(len(xs))
                if len(xs) != 2:
                    raise NotImplementedError(f"{name}: SimmSpline with {len(xs)} knots")
                pred.append(scale * np.interp(rec["coordinates"][coord], xs, ys))
            worst = max(worst, float(np.max(np.abs(np.array(pred) - loc))))
            if name == "LatissimusDorsi1-P3" and example is None and rec["sample_index"] != 0:
                example = {
                    "sample_index": rec["sample_index"],
                    "shoulder_elv": rec["coordinates"]["shoulder_elv"],
                    "opensim_thorax_frame": as_list(loc),
                    "scale_times_linear_spline": as_list(pred),
                }
    # OpenSim's SimmSpline evaluated beyond the knots, against linear extension of the end segment
    mp = osim.MovingPathPoint.safeDownCast(
        model.getMuscles().get("LatissimusDorsi_S").getGeometryPath().getPathPointSet().get("LatissimusDorsi1-P3"))
    _, xs, ys, scale = defs["LatissimusDorsi1-P3"]["x"]
    slope = (ys[1] - ys[0]) / (xs[1] - xs[0])
    extrap = {}
    for qv in (-0.5, 0.0, 1.0, 3.5):
        val = mp.get_x_location().calcValue(osim.Vector(1, qv))
        extrap[str(qv)] = {"opensim": float(val), "scale_times_linear": float(scale * (ys[0] + slope * (qv - xs[0])))}
    return {
        "points": sorted(defs),
        "frames": sorted({d["frame"] for d in defs.values()}),
        "knots_per_spline": sorted(n_knots),
        "max_abs_error_m": worst,
        "example": example,
        "LatissimusDorsi1-P3_x_function_outside_knots": extrap,
    }


def check_conventions(model, osim_path: Path, records, diags) -> dict:
    """Run checks (a)-(d) on the recorded postures and return their numbers."""
    axes = read_joint_axes(osim_path, model)
    gh = check_joint(model, "GlenoHumeral", axes["GlenoHumeral"], records, diags)
    sc = check_joint(model, "sternoclavicular", axes["sternoclavicular"], records, diags)
    # humerus origin in the scapula frame equals the GH centre (no joint translation)
    x_po = model.getJointSet().get("GlenoHumeral").getParentFrame().findTransformInBaseFrame()
    gh_centre = vec3(x_po.p())
    gh_pos = 0.0
    for rec in records:
        r_s = np.array(rec["bodies"]["scapula"]["R"])
        p = r_s.T @ (np.array(rec["bodies"]["humerus"]["p"]) - np.array(rec["bodies"]["scapula"]["p"]))
        gh_pos = max(gh_pos, float(np.max(np.abs(p - gh_centre))))
    gh["gh_centre_in_scapula_m"] = as_list(gh_centre)
    gh["max_humerus_origin_minus_gh_centre_m"] = gh_pos
    return {
        "a_glenohumeral": gh,
        "b_sternoclavicular": sc,
        "c_latissimus_moving_points": check_moving_points(model, osim_path, records, diags),
        "d_muscle_length": {
            "max_abs_muscle_getLength_minus_path_getLength_m": max(d["muscle_minus_path"] for d in diags),
            "max_abs_path_length_minus_chords_plus_wrap_arcs_m": max(d["path_minus_reconstruction"] for d in diags),
        },
    }


# --------------------------------------------------------------------------------------------
# output
# --------------------------------------------------------------------------------------------

def write_json_atomic(data: dict, out: Path) -> None:
    """Write ``data`` as JSON (indent=1, floats at full precision) via a temp file + os.replace."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.name + ".", suffix=".tmp", dir=out.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=1, allow_nan=False)
            f.write("\n")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates the file 0600
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def print_report(meta: dict) -> None:
    """Print the convention checks, the AC errors, the kept/dropped counts and the timing."""
    c = meta["conventions"]
    t = meta["timing"]
    print(f"OpenSim {meta['opensim_version']}; model {meta['model_file']} sha256 {meta['model_sha256']}")
    print(f"postures: requested {meta['n_postures_requested']}, kept {meta['n_postures_kept']}, "
          f"dropped {meta['n_postures_dropped']} (AC error > {AC_TOLERANCE:g} m or assembly failure)")
    ac = meta["ac_constraint"]
    print(f"AC error after assembly [m]: max {ac['max_error_m']:.3e}, median {ac['median_error_m']:.3e}")
    print("coordinate change made by assembly, max |q_assembled - q_requested| [rad]:")
    for name, v in meta["assembly_max_coordinate_change"].items():
        print(f"  {name:20s} {v:.3e}")
    for key in ("a_glenohumeral", "b_sternoclavicular"):
        r = c[key]
        print(f"({key[0]}) {key[2:]}: {r['formula']}")
        print(f"    max angle error {r['max_angle_error_rad']:.3e} rad, max |element| error "
              f"{r['max_abs_element_error']:.3e}; offsets identity: {r['offset_rotations_are_identity']}")
    gh = c["a_glenohumeral"]
    print(f"    humerus origin in scapula == GH centre {gh['gh_centre_in_scapula_m']}: "
          f"max error {gh['max_humerus_origin_minus_gh_centre_m']:.3e} m")
    mp = c["c_latissimus_moving_points"]
    print(f"(c) MovingPathPoints {mp['points']} in {mp['frames']}, knots/spline {mp['knots_per_spline']}:")
    print(f"    max |OpenSim - scale*linear(shoulder_elv)| = {mp['max_abs_error_m']:.3e} m")
    print(f"    example: {mp['example']}")
    print(f"    LatissimusDorsi1-P3 x(q) outside knots: {mp['LatissimusDorsi1-P3_x_function_outside_knots']}")
    d = c["d_muscle_length"]
    print(f"(d) max |Muscle.getLength - GeometryPath.getLength| = "
          f"{d['max_abs_muscle_getLength_minus_path_getLength_m']:.3e} m; max |path length - "
          f"(chords + wrap arcs)| = {d['max_abs_path_length_minus_chords_plus_wrap_arcs_m']:.3e} m")
    print(f"timing: median {t['median_us_per_posture']:.1f} us per posture for realizePosition + "
          f"{t['n_muscles']} getLength (min {t['min_us_per_posture']:.1f}, worst posture median "
          f"{t['max_of_posture_medians_us']:.1f}); cached getLength calls alone "
          f"{t['cached_getLength_calls_median_us']:.1f} us")


def parse_args(argv=None) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--osim", type=Path, default=DEFAULT_OSIM, help="OpenSim model file (default: %(default)s)")
    p.add_argument("--n-postures", type=int, default=40, help="postures to sample, incl. the default one")
    p.add_argument("--seed", type=int, default=0, help="seed of numpy's default_rng")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output JSON (default: %(default)s)")
    args = p.parse_args(argv)
    if args.n_postures < 1:
        p.error("--n-postures must be at least 1")
    return args


def main(argv=None) -> int:
    """Sample, assemble and record the postures, check the conventions, write the JSON."""
    args = parse_args(argv)
    osim_path = args.osim.resolve()
    osim.Logger.setLevelString("warn")
    model, state = load_model(osim_path)

    default = read_coordinates(model, state)
    requested_all = sample_postures(default, args.n_postures, args.seed)

    records, diags, dropped, errors, kept_q = [], [], [], [], []
    for k, requested in enumerate(requested_all):
        set_coordinates(model, state, requested)
        try:
            model.assemble(state)
        except Exception as exc:  # OpenSim raises a generic RuntimeError when assembly fails
            dropped.append({"sample_index": k, "reason": f"assembly failed: {exc}".strip()[:300]})
            continue
        model.realizePosition(state)
        err = ac_error(model, state)
        if not err <= AC_TOLERANCE:
            dropped.append({"sample_index": k, "reason": "AC error above tolerance", "ac_error": err})
            continue
        rec, dg = record_posture(model, state, requested, k, err)
        records.append(rec)
        diags.append(dg)
        errors.append(err)
        kept_q.append(rec["coordinates"])
    if not records:
        sys.exit("no posture could be assembled")

    timing = time_lengths(model, state, kept_q, [r["muscle_lengths"] for r in records])
    conventions = check_conventions(model, osim_path, records, diags)

    r_t, o_t = body_pose(model, state, "thorax")
    muscles = model.getMuscles()
    pc = osim.PointConstraint.safeDownCast(model.getConstraintSet().get("AC"))
    cnames = coordinate_names(model)
    meta = {
        "generator": "tools/opensim_reference.py",
        "opensim_version": osim.GetVersionAndDate(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "model_file": osim_path.name,
        "model_sha256": sha256_of(osim_path),
        "seed": args.seed,
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "n_postures_requested": args.n_postures,
        "n_postures_kept": len(records),
        "n_postures_dropped": len(dropped),
        "dropped": dropped,
        "units_and_frames": UNITS_AND_FRAMES,
        "coordinate_order": cnames,
        "body_order": list(BODIES),
        "marker_order": list(records[0]["markers"]),
        "muscle_order": [muscles.get(i).getName() for i in range(muscles.getSize())],
        "sampling": {
            "posture_0": "model default state (initSystem, then assemble)",
            "uniform_around_default_half_width_rad": AROUND_DEFAULT,
            "uniform_absolute_range_rad": {k: list(v) for k, v in ABSOLUTE_RANGES.items()},
            "unlocked": list(UNLOCK),
            "locked_at_default": list(THORAX_COORDINATES),
            "rng": "numpy.random.default_rng(seed).uniform, coordinates drawn in the order listed",
        },
        "ac_constraint": {
            "clavicle_point_m": as_list(vec3(pc.get_location_body_1())),
            "scapula_point_m": as_list(vec3(pc.get_location_body_2())),
            "tolerance_m": AC_TOLERANCE,
            "assembly_accuracy": model.get_assembly_accuracy(),
            "max_error_m": max(errors),
            "median_error_m": statistics.median(errors),
        },
        "assembly_max_coordinate_change": {
            n: max(abs(r["coordinates"][n] - r["coordinates_requested"][n]) for r in records) for n in cnames
        },
        "thorax_in_ground": {"R": as_list(r_t), "p": as_list(o_t)},
        "timing": timing,
        "conventions": conventions,
    }
    write_json_atomic({"meta": meta, "postures": records}, args.out)
    print_report(meta)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Live comparison with OpenSim 4.6 on postures drawn at test time (needs `pip install opensim`).

Skipped where opensim or ../shared/reference is missing (CI); developers run it with
``pytest -m opensim``. Unlike tests/data/opensim_reference.json, the postures here are new each seed.
"""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest

from conftest import REPO, SETH_OSIM

osim = pytest.importorskip("opensim")
pytestmark = [pytest.mark.opensim, pytest.mark.skipif(not SETH_OSIM.is_file(), reason="no reference model")]

#: issue 3: median ≤ 0.1 mm, p95 ≤ 0.5 mm, max ≤ 2 mm; issue 2: body origins and landmarks ≤ 0.5 mm
MEDIAN_TOL, P95_TOL, MAX_TOL, POSE_TOL = 1e-4, 5e-4, 2e-3, 5e-4


def _tool():
    spec = importlib.util.spec_from_file_location("opensim_reference", REPO / "tools" / "opensim_reference.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["opensim_reference"] = module
    spec.loader.exec_module(module)
    return module


def test_unseen_postures_match_opensim(model):
    tool = _tool()
    om, state = tool.load_model(SETH_OSIM)
    default = tool.read_coordinates(om, state)
    errors, pose_err = [], 0.0
    for q in tool.sample_postures(default, 12, seed=20261213)[1:]:
        tool.set_coordinates(om, state, q)
        om.assemble(state)
        om.realizePosition(state)
        R_t, p_t = tool.body_pose(om, state, "thorax")
        rot = {b: R_t.T @ tool.body_pose(om, state, b)[0] for b in ("clavicle", "scapula", "humerus")}
        c = tool.read_coordinates(om, state)
        posture = model.posture_from_rotations(rot["clavicle"], rot["clavicle"].T @ rot["scapula"],
                                               rot["scapula"].T @ rot["humerus"], c["elbow_flexion"], c["pro_sup"])
        for b in ("clavicle", "scapula", "humerus", "hand"):
            R_b, p_b = tool.body_pose(om, state, b)
            pose_err = max(pose_err, float(np.linalg.norm(model.body_pose(posture, b)[:3, 3] - R_t.T @ (p_b - p_t))))
        ours = model.muscle_lengths(posture)
        ms = om.getMuscles()
        theirs = np.array([ms.get(n).getLength(state) for n in model.muscle_names])
        errors.append(np.abs(ours - theirs))
    e = np.concatenate(errors)
    assert pose_err <= POSE_TOL, pose_err
    assert np.median(e) <= MEDIAN_TOL and np.percentile(e, 95) <= P95_TOL and e.max() <= MAX_TOL, \
        (np.median(e), np.percentile(e, 95), e.max())

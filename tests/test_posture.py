"""Postures: agreement with OpenSim body poses, conversions, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_points_close
from scipy.spatial.transform import Rotation

from shoulder_pin.errors import PostureError, UnknownNameError
from shoulder_pin.posture.pose import posture_from_q, posture_from_revolute

BODIES = ("clavicle", "scapula", "humerus", "ulna", "radius", "hand")


def _posture(model, rec):
    r, c = rec["relative"], rec["coordinates"]
    return model.posture_from_rotations(r["R_sc"], r["R_ac"], r["R_gh"], c["elbow_flexion"], c["pro_sup"])


def test_body_origins_and_landmarks_match_opensim(model, opensim_reference):
    # issue 2: within 0.5 mm of OpenSim 4.6 in the thorax frame; the chain is exact, so much tighter
    for rec in opensim_reference["postures"]:
        p = _posture(model, rec)
        for b in BODIES:
            T = model.body_pose(p, b)
            assert_points_close(T[:3, 3], rec["bodies"][b]["p"], 1e-9, f"origin of {b}")
            np.testing.assert_allclose(T[:3, :3], rec["bodies"][b]["R"], atol=1e-9)
        names = list(rec["markers"])
        assert_points_close([model.landmark(p, n) for n in names], [rec["markers"][n] for n in names], 1e-9,
                            "landmarks")


def _random_postures(model, n, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        rots = Rotation.random(3, random_state=rng.integers(1 << 31)).as_matrix()
        out.append(model.posture_from_rotations(*rots, elbow_flexion=rng.uniform(0, 2.2),
                                                pro_sup=rng.uniform(-1.5, 1.5)))
    return out


def _assert_same(p, q, tol=1e-9):
    for j in ("sc", "ac", "gh"):
        np.testing.assert_allclose(p.rotation(j), q.rotation(j), atol=tol)
    assert abs(p.elbow_flexion - q.elbow_flexion) < tol and abs(p.pro_sup - q.pro_sup) < tol


def test_round_trips(model):
    for p in _random_postures(model, 50):
        _assert_same(p, posture_from_q(p.q, model))
        _assert_same(p, posture_from_revolute(p.q_revolute, model))
        quats = p.quaternions()
        _assert_same(p, model.posture_from_rotations(quats["sc"], quats["ac"], quats["gh"], p.elbow_flexion, p.pro_sup))
        wq = p.quaternions(scalar_first=True)
        _assert_same(p, model.posture_from_rotations(wq["sc"], wq["ac"], wq["gh"], p.elbow_flexion, p.pro_sup,
                                                     scalar_first=True))
        ang = model.isb_angles(p)
        back = model.posture_from_isb(ang["clavicle"], ang["scapula"], ang["humerus"],
                                      np.rad2deg(p.elbow_flexion), np.rad2deg(p.pro_sup))
        _assert_same(p, back)


def test_revolute_model_matches_spherical(model):
    import pinocchio as pin

    data = model.pin_revolute.createData()
    for p in _random_postures(model, 10, seed=3):
        pin.framesForwardKinematics(model.pin_revolute, data, p.q_revolute)
        for b in BODIES:
            np.testing.assert_allclose(data.oMf[model.pin_revolute.getFrameId(b)].homogeneous,
                                       model.body_pose(p, b), atol=1e-12)


def test_isb_frames_are_anatomical(model):
    # at the rest posture the thorax ISB Y is up, the scapula ISB X points forward, the humerus Y up
    from shoulder_pin.posture.pose import anatomical_axes

    axes = anatomical_axes(model)
    assert axes["thorax"][:, 1] @ [0, 1, 0] > 0.98
    p = model.rest_posture
    R_s = p.sc @ p.ac
    assert (R_s @ axes["scapula"])[:, 0] @ [1, 0, 0] > 0.7
    ang = model.isb_angles(model.rhythm_posture(60, plane=0))
    np.testing.assert_allclose(ang["humerus"][1], -60.0, atol=1e-9)  # ISB: elevation is negative


@pytest.mark.parametrize("bad, match", [
    (np.full((3, 3), np.nan), "NaN"),
    (np.diag([1.0, 1.0, 1.1]), "orthonormal"),
    (np.diag([1.0, 1.0, -1.0]), "reflection"),
    (np.eye(2), "shape"),
    ([0.0, 0.0, 0.0, 2.0], "quaternion norm"),
])
def test_bad_rotations(model, bad, match):
    with pytest.raises(PostureError, match=match):
        model.posture_from_rotations(bad, np.eye(3), np.eye(3))


def test_bad_angles(model):
    with pytest.raises(PostureError, match="elbow_flexion"):
        model.posture_from_rotations(np.eye(3), np.eye(3), np.eye(3), elbow_flexion=float("nan"))
    with pytest.raises(PostureError, match="outside the model's range"):
        model.posture_from_rotations(np.eye(3), np.eye(3), np.eye(3), elbow_flexion=3.5)
    with pytest.raises(PostureError, match="14 numbers"):
        posture_from_q(np.zeros(5), model)
    with pytest.raises(UnknownNameError):
        model.landmark(model.rest_posture, "nose")
    with pytest.raises(UnknownNameError):
        model.body_pose(model.rest_posture, "femur")

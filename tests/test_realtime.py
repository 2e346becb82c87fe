"""Real-time API: equals solve(), bad input never breaks the next tick, OLO command, batch = serial."""

from __future__ import annotations

import numpy as np
import pytest

from shoulder_pin.realtime.solver import RealtimeSolver, solve_batch
from shoulder_pin.statics import solve
from shoulder_pin.statics.loads import HandLoad

#: both paths solve the same strictly convex QP to eps_abs = 1e-9 (warm vs cold start)
SAME_TOL = 1e-6


@pytest.fixture(scope="module")
def postures(model):
    return [model.rhythm_posture(e, 30) for e in np.linspace(20, 110, 10)]


def test_ticks_equal_solve_and_reuse_buffers(model, postures):
    rt = RealtimeSolver(model)
    buffers = id(rt.result.activations)
    forms = [lambda p: p, lambda p: p.q, lambda p: p.q_revolute,
             lambda p: {"sc": p.sc, "ac": p.ac, "gh": p.gh}, lambda p: p.quaternions()]
    for i, p in enumerate(postures + postures[::-1]):
        pose = forms[i % len(forms)](p)
        if isinstance(pose, dict) and "sc" in pose and np.shape(pose["sc"]) == (4,):
            pose = {**pose}  # quaternions (x, y, z, w), as an IMU gives them
        r = rt.solve(pose, [HandLoad(1.0)])
        ref = solve(model, p, [HandLoad(1.0)])
        assert r.status == ref.status == "optimal"
        np.testing.assert_allclose(r.activations, ref.activations, atol=SAME_TOL)
        np.testing.assert_allclose(r.gh_force, ref.reactions["gh"]["thorax"], atol=1e-3)
        assert id(r.activations) == buffers and r is rt.result


def test_bad_input_reports_and_next_tick_is_clean(model, postures):
    rt = RealtimeSolver(model)
    rt.solve(postures[2], [HandLoad(1.0)])
    for bad in (np.full(14, np.nan), np.zeros(5), {"sc": np.eye(3) * 2, "ac": np.eye(3), "gh": np.eye(3)}):
        r = rt.solve(bad)
        assert r.status == "bad_input" and r.message
    r = rt.solve(postures[3], [HandLoad(1.0)])
    assert r.status == "optimal"
    np.testing.assert_allclose(r.activations, solve(model, postures[3], [HandLoad(1.0)]).activations, atol=SAME_TOL)


def test_olo_command_is_a_force_normal_to_the_humerus(model, postures):
    rt = RealtimeSolver(model)
    rt.solve(postures[3])
    out = rt.olo("DLTa", 2.0, step_deg=5)
    assert out["valid"]
    f = out["force_thorax"]
    assert np.linalg.norm(f) == pytest.approx(2.0 * 9.80665)
    p = postures[3]
    axis = model.landmark(p, "centelbow") - model.body_pose(p, "humerus")[:3, 3]
    assert abs(f @ axis) < 1e-9
    R_h = p.sc @ p.ac @ p.gh
    np.testing.assert_allclose(R_h @ out["force_humerus"], f)


def test_batch_equals_serial(model, postures):
    batch = solve_batch(model, postures[:4], [HandLoad(1.0)], workers=2)
    for b, p in zip(batch, postures[:4]):
        s = solve(model, p, [HandLoad(1.0)])
        assert b.status == s.status
        np.testing.assert_allclose(b.activations, s.activations, rtol=0, atol=1e-12)  # same QP, same solver

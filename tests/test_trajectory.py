"""Trajectories: warm-started solves equal cold solves; CSV written atomically."""

from __future__ import annotations

import numpy as np

from shoulder_pin.loads import HandLoad
from shoulder_pin.statics import solve
from shoulder_pin.trajectory import solve_trajectory

#: ProxSuite eps_abs = 1e-9 on the equilibrium rows; activations of a strictly convex QP then agree to
#: about eps / (smallest curvature · moment arm) — 1e-6 leaves room for changes of the active set
ACTIVATION_TOL = 1e-6


def test_warm_started_trajectory_equals_cold_solves(model, tmp_path):
    els = np.arange(20.0, 81.0, 20.0)
    postures = [model.rhythm_posture(e, 30) for e in els]
    tr = solve_trajectory(model, postures, [HandLoad(1.0)], labels=[{"elevation_deg": e} for e in els])
    for s, p in zip(tr.solutions, postures):
        cold = solve(model, p, [HandLoad(1.0)])
        assert s.status == cold.status == "optimal"
        np.testing.assert_allclose(s.activations, cold.activations, atol=ACTIVATION_TOL)
        assert s.residual < 1e-6
    path = tmp_path / "t.csv"
    text = tr.to_csv(path)
    assert path.read_text() == text and text.count("\n") == len(els) + 1
    assert list(tr.table()["elevation_deg"]) == list(els)


def test_per_pose_loads(model):
    postures = [model.rhythm_posture(60, 30)] * 2
    tr = solve_trajectory(model, postures, [[HandLoad(0.0)], [HandLoad(2.0)]])
    assert tr.solutions[1].gh_force_bw > tr.solutions[0].gh_force_bw

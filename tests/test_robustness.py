"""Any posture, even far outside the physiological range: finite paths, moment arms and solutions."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from shoulder_pin.statics import solve


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), elbow=st.floats(0.0, 2.2))
def test_random_rotations_never_give_nan(model, seed, elbow):
    rotations = Rotation.random(3, random_state=seed).as_matrix()
    posture = model.posture_from_rotations(*rotations, elbow_flexion=elbow)
    assert np.all(np.isfinite(model.muscle_lengths(posture)))
    assert np.all(np.isfinite(model.moment_arms(posture, include_forearm=True)))
    sol = solve(model, posture)
    assert sol.status in ("optimal", "infeasible")
    for values in (sol.activations, sol.forces, sol.contact_forces, sol.reactions["gh"]["thorax"]):
        assert np.all(np.isfinite(values))
    if sol.status == "optimal":
        assert sol.residual < 1e-6
    else:
        assert sol.message

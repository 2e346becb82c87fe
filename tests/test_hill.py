"""Hill curves (De Groote 2016) and capacities."""

from __future__ import annotations

import numpy as np
import pytest

from shoulder_pin.errors import UnknownNameError
from shoulder_pin.muscles.hill import (
    SPECIFIC_TENSION_PA,
    active_force_length,
    fibre_state,
    hill_parameters,
    muscle_capacity,
    passive_force_length,
    tendon_force_length,
)


def test_curve_values():
    # De Groote 2016: f_L peaks ≈ 1 near l̃ = 1; f_P(1) = 0, f_P(1.6) = 1 (e0 = 0.6); f_T(1) ≈ 0
    x = np.linspace(0.4, 1.8, 1401)
    f = active_force_length(x)
    assert abs(x[np.argmax(f)] - 1.0) < 0.1 and 0.95 < f.max() < 1.05
    assert passive_force_length(1.0) == 0.0 and passive_force_length(0.8) == 0.0
    assert passive_force_length(1.6) == pytest.approx(1.0, rel=1e-12)
    assert tendon_force_length(1.0) == pytest.approx(0.0, abs=1e-12)  # clipped: 0.2 e^{0.175} − 0.25 < 0
    assert tendon_force_length(1.04) == pytest.approx(0.2 * np.exp(35 * 0.045) - 0.25, rel=1e-12)


def test_pcsa_and_volume(model):
    p = hill_parameters(model)
    np.testing.assert_allclose(p.pcsa, p.max_isometric_force / SPECIFIC_TENSION_PA)
    np.testing.assert_allclose(p.volume, p.pcsa * p.optimal_fiber_length)


def test_rigid_tendon_capacity_by_hand(model):
    # at L = l_slack + l_opt cos α0 the fibre is at optimal length: F_act = F0 f_L(1) cos α0
    p = hill_parameters(model)
    lengths = p.tendon_slack_length + p.optimal_fiber_length * np.cos(p.pennation_angle)
    f_act, f_pas = muscle_capacity(model, lengths, passive="rigid")
    np.testing.assert_allclose(f_act, p.max_isometric_force * active_force_length(1.0) * np.cos(p.pennation_angle), rtol=1e-12)
    np.testing.assert_allclose(f_pas, 0.0, atol=1e-9)


def test_equilibrium_fibre_balances_tendon(model):
    p = hill_parameters(model)
    lengths = p.tendon_slack_length + 1.5 * p.optimal_fiber_length  # stretched: passive force is on
    st = fibre_state(model, lengths, "equilibrium")
    c = p.compliant
    fibre = passive_force_length(st.passive_length / p.optimal_fiber_length) * st.passive_cos
    tendon = tendon_force_length((lengths - st.passive_length * st.passive_cos) / p.tendon_slack_length)
    np.testing.assert_allclose(fibre[c], tendon[c], atol=1e-9)
    _, f_rigid = muscle_capacity(model, lengths, "rigid")
    _, f_eq = muscle_capacity(model, lengths, "equilibrium")
    assert np.all(f_eq[c] < f_rigid[c])  # a compliant tendon relieves the fibre


def test_off_and_unknown_mode(model):
    lengths = compute = hill_parameters(model).tendon_slack_length + 0.2
    del compute
    assert np.all(muscle_capacity(model, lengths, "off")[1] == 0.0)
    with pytest.raises(UnknownNameError, match="equilibrium"):
        muscle_capacity(model, lengths, "stiff")

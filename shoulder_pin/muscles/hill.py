"""Hill-type muscle capacity: force = a·F_act(q) + F_pas(q), vectorised over muscles.

Curves: the closed forms of De Groote et al. 2016 (Ann Biomed Eng 44:2922, supplement):

* active force–length ``f_L(l̃) = Σ_i b1i exp(−½ (l̃ − b2i)² / (b3i + b4i l̃)²)`` (three Gaussians),
* passive force–length ``f_P(l̃) = (exp(k_PE (l̃ − 1)/e0) − 1) / (exp(k_PE) − 1)``, k_PE = 4, e0 = 0.6,
  clipped at 0 below the optimal length,
* tendon force–length ``f_T(l̃_T) = c1 exp(k_T (l̃_T − c2)) − c3``, c1 = 0.2, c2 = 0.995, c3 = 0.25, k_T = 35,

with l̃ = l_fibre / l_opt and l̃_T = l_tendon / l_slack. Pennation with constant thickness:
``h = l_opt sin α_opt``, ``l_fibre = √(h² + (l_fibre cos α)²)``, forces along the tendon × cos α.

Fibre length: the **active** capacity uses the rigid-tendon fibre length ``l_fibre cos α = L − l_slack``.
The **passive** force has three modes (``passive=``):

* ``"equilibrium"`` (the default of :func:`muscle_capacity`; the statics default to ``"off"``, see
  below): for muscles the source gives a compliant tendon, the fibre length at zero
  activation from the fibre–tendon force equilibrium ``f_P(l̃) cos α = f_T(l̃_T)`` (safeguarded Newton);
  the source's parameters assume a compliant tendon, and with a rigid one the passive forces explode at
  high elevation (DESIGN.md). Muscles the source marks rigid keep the rigid fibre length;
* ``"rigid"``: the rigid-tendon fibre length for all;
* ``"off"``: no passive force — the statics' default. Measured on the default model: even with the
  equilibrium fibre length, the source's passive parameters give the middle deltoid 230 N of passive
  force with the arm hanging (0° elevation), which pushes the GH force to 0.86 BW at rest and breaks its
  rise with elevation (VALIDATION V2); with passive force off the GH force rises from 0.10 BW at 0° to
  0.63 BW at 90°.

Specific tension σ = 0.7 MPa (the maximum muscle stress k of paper 001, Karlsson & Peterson 1992), so
PCSA = F0 / σ and volume = PCSA · l_opt. The stress criterion's solution does not depend on σ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoulder_pin.errors import UnknownNameError
from shoulder_pin.model.frozen import Model

__all__ = [
    "PASSIVE_MODES",
    "SPECIFIC_TENSION_PA",
    "HillParameters",
    "active_force_length",
    "fibre_state",
    "hill_parameters",
    "muscle_capacity",
    "passive_force_length",
    "tendon_force_length",
]

SPECIFIC_TENSION_PA = 0.7e6
PASSIVE_MODES = ("equilibrium", "rigid", "off")

_B1 = np.array([0.814483478343008, 0.433004984392647, 0.100])
_B2 = np.array([1.055033428970575, 0.716775413397760, 1.000])
_B3 = np.array([0.162384573599574, -0.029947116970696, 0.5 * np.sqrt(0.5)])
_B4 = np.array([0.063303448465465, 0.200356847296188, 0.000])
_KPE, _E0 = 4.0, 0.6
_C1, _C2, _C3, _KT = 0.2, 0.995, 0.25, 35.0
_NEWTON_STEPS = 60  # safeguarded: Newton where it stays in the bracket, else bisection (2^-60)


@dataclass(frozen=True)
class HillParameters:
    """Per-muscle parameters as arrays (m,), SI units."""

    max_isometric_force: np.ndarray  # F0 [N]
    optimal_fiber_length: np.ndarray  # [m]
    tendon_slack_length: np.ndarray  # [m]
    pennation_angle: np.ndarray  # at optimal fibre length [rad]
    compliant: np.ndarray  # bool: the source gives this muscle a compliant tendon
    pcsa: np.ndarray  # F0 / σ [m²]
    volume: np.ndarray  # PCSA · l_opt [m³]
    thickness: np.ndarray  # l_opt sin α_opt [m]


def hill_parameters(model: Model) -> HillParameters:
    """Arrays of the model's Hill parameters (computed once per model, read-only)."""
    return model.derived("hill_parameters", lambda: _hill_parameters(model))


def _hill_parameters(model: Model) -> HillParameters:
    f0 = np.array([m.max_isometric_force for m in model.muscles])
    lopt = np.array([m.optimal_fiber_length for m in model.muscles])
    lts = np.array([m.tendon_slack_length for m in model.muscles])
    alpha = np.array([m.pennation_angle for m in model.muscles])
    compliant = np.array([(not m.rigid_tendon_in_source) and m.tendon_slack_length > 1e-6 for m in model.muscles])
    pcsa = f0 / SPECIFIC_TENSION_PA
    params = HillParameters(f0, lopt, lts, alpha, compliant, pcsa, pcsa * lopt, lopt * np.sin(alpha))
    for value in vars(params).values():
        value.setflags(write=False)
    return params


def active_force_length(l_norm: np.ndarray) -> np.ndarray:
    """De Groote 2016 active force–length multiplier of the normalised fibre length (≥ 0)."""
    x = np.asarray(l_norm, dtype=float)[..., None]
    return np.sum(_B1 * np.exp(-0.5 * (x - _B2) ** 2 / (_B3 + _B4 * x) ** 2), axis=-1)


def passive_force_length(l_norm: np.ndarray) -> np.ndarray:
    """De Groote 2016 passive force–length multiplier (0 below the optimal length)."""
    x = np.asarray(l_norm, dtype=float)
    return np.maximum((np.exp(_KPE * (x - 1.0) / _E0) - 1.0) / (np.exp(_KPE) - 1.0), 0.0)


def _passive_slope(l_norm: np.ndarray) -> np.ndarray:
    return np.where(l_norm > 1.0, _KPE / _E0 * np.exp(_KPE * (l_norm - 1.0) / _E0) / (np.exp(_KPE) - 1.0), 0.0)


def tendon_force_length(lt_norm: np.ndarray) -> np.ndarray:
    """De Groote 2016 tendon force–length multiplier (clipped at 0 for a slack tendon)."""
    return np.maximum(_C1 * np.exp(_KT * (np.asarray(lt_norm, dtype=float) - _C2)) - _C3, 0.0)


def _rigid_fibre(lengths: np.ndarray, p: HillParameters) -> tuple[np.ndarray, np.ndarray]:
    """Fibre length [m] and cos(pennation) for a rigid tendon."""
    along = np.maximum(lengths - p.tendon_slack_length, 1e-6)
    lf = np.sqrt(p.thickness**2 + along**2)
    return lf, along / lf


def _equilibrium_fibre(lengths: np.ndarray, p: HillParameters, lf0: np.ndarray) -> np.ndarray:
    """Fibre length [m] at zero activation from f_P(l̃) cos α = f_T(l̃_T) (vectorised, safeguarded Newton).

    Unknown: the fibre's projection x = l_f cos α ∈ (0, L); the residual is increasing in x.
    """
    lopt, lts, h = p.optimal_fiber_length, np.maximum(p.tendon_slack_length, 1e-9), p.thickness
    lo = np.full_like(lengths, 1e-6)
    hi = np.maximum(lengths - 1e-9, 2e-6)
    x = np.clip(np.sqrt(np.maximum(lf0**2 - h**2, 0.0)), lo, hi)
    for _ in range(_NEWTON_STEPS):
        lf = np.sqrt(h**2 + x**2)
        cos = x / lf
        ln = lf / lopt
        lt = (lengths - x) / lts
        fp = passive_force_length(ln)
        expo = np.exp(np.minimum(_KT * (lt - _C2), 50.0))  # capped: far iterates only steer the bracket
        ft = _C1 * expo - _C3
        r = fp * cos - np.maximum(ft, 0.0)
        dfp = _passive_slope(ln) * (x / lf) / lopt * cos + fp * (h**2 / lf**3)
        dft = np.where(ft > 0, _C1 * _KT * expo / lts, 0.0)
        slope = dfp + dft
        lo = np.where(r > 0, lo, x)
        hi = np.where(r > 0, x, hi)
        step = np.where(slope > 0, x - r / np.where(slope > 0, slope, 1.0), 0.5 * (lo + hi))
        x = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
    return np.sqrt(h**2 + x**2)


@dataclass(frozen=True)
class FibreState:
    """Fibre lengths [m] (active: rigid tendon; passive: per mode) and cos(pennation) of each."""

    active_length: np.ndarray
    active_cos: np.ndarray
    passive_length: np.ndarray
    passive_cos: np.ndarray


def fibre_state(model: Model, lengths: np.ndarray, passive: str = "equilibrium") -> FibreState:
    """Fibre lengths for the given muscle–tendon lengths [m] (see the module docstring)."""
    if passive not in PASSIVE_MODES:
        raise UnknownNameError("passive mode", passive, PASSIVE_MODES)
    p = hill_parameters(model)
    lengths = np.asarray(lengths, dtype=float)
    lf, cos = _rigid_fibre(lengths, p)
    if passive == "equilibrium" and np.any(p.compliant):
        lf_eq = np.where(p.compliant, _equilibrium_fibre(lengths, p, lf), lf)
        along = np.sqrt(np.maximum(lf_eq**2 - p.thickness**2, 0.0))
        return FibreState(lf, cos, lf_eq, along / lf_eq)
    return FibreState(lf, cos, lf, cos)


def muscle_capacity(model: Model, lengths: np.ndarray, passive: str = "equilibrium") -> tuple[np.ndarray, np.ndarray]:
    """Active capacity ``F_act`` and passive force ``F_pas`` [N] (m,), along the tendon.

    The muscle force is ``F = a · F_act + F_pas`` for activation ``a ∈ [0, 1]``.
    """
    p = hill_parameters(model)
    st = fibre_state(model, lengths, passive)
    f_act = p.max_isometric_force * active_force_length(st.active_length / p.optimal_fiber_length) * st.active_cos
    if passive == "off":
        return f_act, np.zeros_like(f_act)
    f_pas = p.max_isometric_force * passive_force_length(st.passive_length / p.optimal_fiber_length) * st.passive_cos
    return f_act, f_pas

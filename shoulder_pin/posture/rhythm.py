"""Shoulder rhythm: clavicle and scapula from the humerus (de Groot & Brand 2001), closed on the thorax.

The regression of de Groot & Brand (2001, Clin Biomech 16:735), with the coefficients used in DAS3 and
AnyBody, gives clavicle and scapula orientation from the humerothoracic angles. All angles are degrees
in the DSEM convention: thorax frame X lateral, Y up, Z posterior (the ISB anatomical frame with axes
renamed: X_dsem = Z_isb, Y_dsem = Y_isb, Z_dsem = −X_isb, for every segment); clavicle and scapula as
intrinsic Y–Z–X Euler angles relative to the thorax, humerus as Y–Z–Y with Hy = plane of elevation
(0 coronal, 90 sagittal forward), Hz = elevation, third angle = axial rotation::

    Cy = −4.983 + 0.120 Hy − 0.242 Hz + 0.851 C0y      Cz = 3.917 − 0.046 Hy + 0.123 Hz + 0.493 C0z
    Sy = −1.203 + 0.140 Hy − 0.049 Hz + 0.901 S0y      Sz = 3.095 − 0.079 Hy + 0.396 Hz + 0.414 S0z
    Sx =  0.659 − 0.028 Hy + 0.184 Hz + 0.886 S0x

with the rest posture C0 = (Cy, Cz, Cx) = (−28.57, 11.68, 7.48), S0 = (Sy, Sz, Sx) = (32.05, 10.67, −10.32).

Clavicle axial rotation Cx is not regressed. The chain is closed instead: TS and AI must each stay on
a copy of the source's scapulothoracic ellipsoid scaled (about its centre) through the landmark's
position in the rest posture (C0, S0). The closure is the smallest correction, in the least-squares
sense over (Cy, Cz, Cx, Sy, Sz, Sx) in degrees, of the regression (Cx starting from C0x) that puts
both landmarks on their ellipsoids — a Gauss–Newton iteration on the two constraints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoulder_pin._input import real_number
from shoulder_pin.errors import PostureError
from shoulder_pin.model.frozen import Model
from shoulder_pin.posture.pose import Posture, anatomical_axes, posture_from_rotations
from shoulder_pin.posture.rotations import matrix_from_euler

__all__ = [
    "CLAVICLE_REST_DEG",
    "MAX_ANGLE_DEG",
    "SCAPULA_REST_DEG",
    "RhythmResult",
    "contact_ellipsoid_scales",
    "landmark_ellipsoid_residuals",
    "regression_angles",
    "rhythm_posture",
]

#: Rest orientation (Cy, Cz, Cx) of the clavicle and (Sy, Sz, Sx) of the scapula [deg], DSEM.
CLAVICLE_REST_DEG = np.array([-28.57, 11.68, 7.48])
SCAPULA_REST_DEG = np.array([32.05, 10.67, -10.32])
#: ISB → DSEM axes (columns: DSEM X, Y, Z in ISB coordinates).
_DSEM = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
#: Closure stops when both landmarks are within this distance of their ellipsoids [m].
CLOSURE_TOL_M = 1e-7


@dataclass(frozen=True)
class RhythmResult:
    """A rhythm posture with the angles behind it (DSEM, degrees) and the closure's residual [m]."""

    posture: Posture
    clavicle_deg: np.ndarray  # (Cy, Cz, Cx)
    scapula_deg: np.ndarray  # (Sy, Sz, Sx)
    humerus_deg: np.ndarray  # (Hy, Hz, axial)
    regression_clavicle_deg: np.ndarray
    regression_scapula_deg: np.ndarray
    residual_m: np.ndarray  # distance of (TS, AI) from their ellipsoids
    iterations: int


def regression_angles(plane: float, elevation: float) -> tuple[np.ndarray, np.ndarray]:
    """De Groot & Brand clavicle (Cy, Cz, Cx=C0x) and scapula (Sy, Sz, Sx) angles [deg] for Hy, Hz [deg]."""
    hy, hz = plane, elevation
    c0, s0 = CLAVICLE_REST_DEG, SCAPULA_REST_DEG
    cy = -4.983 + 0.120 * hy - 0.242 * hz + 0.851 * c0[0]
    cz = 3.917 - 0.046 * hy + 0.123 * hz + 0.493 * c0[1]
    sy = -1.203 + 0.140 * hy - 0.049 * hz + 0.901 * s0[0]
    sz = 3.095 - 0.079 * hy + 0.396 * hz + 0.414 * s0[1]
    sx = 0.659 - 0.028 * hy + 0.184 * hz + 0.886 * s0[2]
    return np.array([cy, cz, c0[2]]), np.array([sy, sz, sx])


def _body_rotation(model: Model, segment: str, sequence: str, angles_deg: np.ndarray) -> np.ndarray:
    """Body-frame rotation in the thorax of a segment whose DSEM angles relative to the thorax are given."""
    axes = anatomical_axes(model)
    d = matrix_from_euler(sequence, angles_deg, degrees=True)
    return axes["thorax"] @ _DSEM @ d @ _DSEM.T @ axes[segment].T


def _chain(model: Model, clav: np.ndarray, scap: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clavicle and scapula body rotations and the scapula origin [m, thorax] for DSEM angles."""
    R_c = _body_rotation(model, "clavicle", "YZX", clav)
    R_s = _body_rotation(model, "scapula", "YZX", scap)
    sc, ac = model.joints["sc"], model.joints["ac"]
    o_c = sc.centre_in_parent - R_c @ sc.centre_in_child
    o_s = o_c + R_c @ ac.centre_in_parent - R_s @ ac.centre_in_child
    return R_c, R_s, o_s


def _ellipsoid_scale(model: Model, points: np.ndarray) -> np.ndarray:
    """Scale s of the concentric copy of the thoracic ellipsoid through each point (n, 3) [thorax]."""
    e = model.thoracic_ellipsoid
    u = (points - e.centre) @ e.rotation / e.radii
    return np.linalg.norm(u, axis=1)


def _landmarks_in_thorax(model: Model, R_s: np.ndarray, o_s: np.ndarray) -> np.ndarray:
    locs = np.array([model.landmark_location(n)[1] for n in model.thoracic_ellipsoid.landmarks])
    return o_s + locs @ R_s.T


def contact_ellipsoid_scales(model: Model) -> np.ndarray:
    """Scale of each contact landmark's ellipsoid (TS, AI): through its position in the rest posture."""
    return model.derived("contact_ellipsoid_scales", lambda: _contact_ellipsoid_scales(model))


def _contact_ellipsoid_scales(model: Model) -> np.ndarray:
    _, R_s, o_s = _chain(model, CLAVICLE_REST_DEG, SCAPULA_REST_DEG)
    scales = np.array(_ellipsoid_scale(model, _landmarks_in_thorax(model, R_s, o_s)), dtype=float)
    scales.setflags(write=False)
    return scales


def landmark_ellipsoid_residuals(model: Model, posture: Posture) -> np.ndarray:
    """Signed radial distance [m] of TS and AI from their contact ellipsoids (+ outside, − inside)."""
    R_s = posture.sc @ posture.ac
    sc, ac = model.joints["sc"], model.joints["ac"]
    o_c = sc.centre_in_parent - posture.sc @ sc.centre_in_child
    o_s = o_c + posture.sc @ ac.centre_in_parent - R_s @ ac.centre_in_child
    pts = _landmarks_in_thorax(model, R_s, o_s)
    s = _ellipsoid_scale(model, pts)
    dist = np.linalg.norm(pts - model.thoracic_ellipsoid.centre, axis=1)
    return dist * (1.0 - contact_ellipsoid_scales(model) / s)


#: Largest |plane| or |axial| [deg] accepted: beyond it a double cannot hold the angle to 1e-10°.
MAX_ANGLE_DEG = 1e6


def _direction_deg(value: object, name: str) -> float:
    """A direction angle [deg] reduced to (−180, 180]; values in [−180, 180] are returned unchanged."""
    v = real_number(value, name, "deg")
    if -180.0 <= v <= 180.0:
        return v
    if abs(v) > MAX_ANGLE_DEG:
        raise PostureError(f"{name} = {v:g}° is too large to be an angle precisely; expected |{name}| ≤ "
                           f"{MAX_ANGLE_DEG:g}° (it is taken modulo 360°)")
    r = float(np.fmod(v, 360.0))  # exact
    r = r - 360.0 if r > 180.0 else (r + 360.0 if r <= -180.0 else r)
    return r + 0.0  # no −0.0


def rhythm_posture(model: Model, elevation: float, plane: float = 0.0, axial: float = 0.0, *,
                   elbow_flexion: float = 0.0, max_iter: int = 30) -> RhythmResult:
    """Posture of the shoulder for humerothoracic angles [deg], girdle from the closed rhythm.

    Args:
        elevation: humerothoracic elevation Hz [deg] (0 = arm along the trunk).
        plane: plane of elevation Hy [deg] (0 coronal = abduction, 90 sagittal = forward flexion).
        axial: humerus axial rotation [deg], the third angle of the Y–Z–Y sequence.
        elbow_flexion: [deg].

    ``plane`` and ``axial`` are directions, reduced modulo 360° to (−180, 180] (values in [−180, 180] are
    used as given); ``elevation`` and ``elbow_flexion`` have ranges and are not reduced.

    Raises:
        PostureError: an angle is not a finite real number, ``plane`` or ``axial`` is beyond ±1e6° (too
            large to be an angle precisely), elevation is outside [−10, 180]°, or the closure does not
            converge.
    """
    elevation = real_number(elevation, "elevation", "deg")
    plane = _direction_deg(plane, "plane")
    axial = _direction_deg(axial, "axial")
    elbow_flexion = real_number(elbow_flexion, "elbow_flexion", "deg")
    if not -10.0 <= elevation <= 180.0:
        raise PostureError(f"elevation = {elevation}° is outside the rhythm's range [-10, 180]°")
    clav0, scap0 = regression_angles(plane, elevation)
    z_prior = np.concatenate([clav0, scap0])
    target = contact_ellipsoid_scales(model)
    landmark_names = model.thoracic_ellipsoid.landmarks

    def constraint(z: np.ndarray) -> np.ndarray:
        _, R_s, o_s = _chain(model, z[:3], z[3:])
        return _ellipsoid_scale(model, _landmarks_in_thorax(model, R_s, o_s)) - target

    z = z_prior.copy()
    step = 1e-5
    for it in range(1, max_iter + 1):
        g = constraint(z)
        J = np.column_stack([(constraint(z + step * e) - constraint(z - step * e)) / (2 * step) for e in np.eye(6)])
        # minimum-norm correction of z_prior subject to the linearised constraints g + J (z_new - z) = 0
        rhs = g + J @ (z_prior - z)
        try:
            z = z_prior - J.T @ np.linalg.solve(J @ J.T, rhs)
        except np.linalg.LinAlgError:
            raise PostureError(f"rhythm closure failed at elevation {elevation}°, plane {plane}°: the landmark "
                               "constraints are degenerate there") from None
        R_c, R_s, o_s = _chain(model, z[:3], z[3:])
        pts = _landmarks_in_thorax(model, R_s, o_s)
        s = _ellipsoid_scale(model, pts)
        resid = np.linalg.norm(pts - model.thoracic_ellipsoid.centre, axis=1) * (1.0 - target / s)
        if np.all(np.abs(resid) < CLOSURE_TOL_M):
            break
    else:
        raise PostureError(f"rhythm closure did not converge at elevation {elevation}°, plane {plane}° "
                           f"(landmarks {landmark_names} off their ellipsoids by {resid} m)")
    humerus = np.array([plane, elevation, axial])
    R_h = _body_rotation(model, "humerus", "YZY", humerus)
    posture = posture_from_rotations(R_c, R_c.T @ R_s, R_s.T @ R_h, np.deg2rad(elbow_flexion), model=model)
    return RhythmResult(posture, z[:3], z[3:], humerus, clav0, scap0, resid, it)

"""The user-facing model: :class:`ShoulderModel` = frozen :class:`~shoulder_pin.model.Model` + methods.

The methods are thin: each calls the function of its stage (posture, rhythm, paths, …) with ``self``,
so scripts can use either form, ``model.rhythm_posture(90)`` or ``rhythm_posture(model, 90)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from shoulder_pin import posture as _posture
from shoulder_pin import rhythm as _rhythm
from shoulder_pin.model import DEFAULT_BODY_MASS_KG, Model
from shoulder_pin.posture import Posture

__all__ = ["ShoulderModel", "load_model"]


class ShoulderModel(Model):
    """The shoulder model with its posture and kinematics methods (see :class:`Model` for the data)."""

    # -- postures --------------------------------------------------------------------------------
    def posture_from_rotations(self, sc: Any, ac: Any, gh: Any, elbow_flexion: float = 0.0,
                               pro_sup: float | None = None, *, scalar_first: bool = False) -> Posture:
        """Posture from relative body rotations (3×3 or quaternion (x, y, z, w)); angles [rad].

        ``sc``: clavicle in thorax, ``ac``: scapula in clavicle, ``gh``: humerus in scapula.
        """
        return _posture.posture_from_rotations(sc, ac, gh, elbow_flexion, pro_sup, model=self,
                                               scalar_first=scalar_first)

    def posture_from_isb(self, clavicle: Any, scapula: Any, humerus: Any, elbow_flexion: float = 0.0,
                         pro_sup: float | None = None, *, degrees: bool = True) -> Posture:
        """Posture from thorax-relative ISB angles (clavicle YXZ, scapula YXZ, humerus YXY)."""
        return _posture.posture_from_isb(self, clavicle, scapula, humerus, elbow_flexion, pro_sup, degrees=degrees)

    def posture_from_q(self, q: Any) -> Posture:
        """Posture from a spherical Pinocchio configuration (14,)."""
        return _posture.posture_from_q(q, self)

    def rhythm_posture(self, elevation: float, plane: float = 0.0, axial: float = 0.0, *,
                       elbow_flexion: float = 0.0) -> Posture:
        """Posture from humerothoracic angles [deg] with the girdle from the closed de Groot & Brand rhythm."""
        return _rhythm.rhythm_posture(self, elevation, plane, axial, elbow_flexion=elbow_flexion).posture

    def isb_angles(self, posture: Posture, *, degrees: bool = True) -> dict[str, np.ndarray]:
        """ISB angles of clavicle, scapula, humerus relative to the thorax, and AC / GH joint angles."""
        return _posture.isb_angles(self, posture, degrees=degrees)

    @property
    def rest_posture(self) -> Posture:
        """Arm hanging along the trunk (rhythm at elevation 0, plane 0, axial 0)."""
        return self.rhythm_posture(0.0)

    # -- kinematics ------------------------------------------------------------------------------
    def body_pose(self, posture: Posture, body: str) -> np.ndarray:
        """4×4 pose of ``body`` in the thorax frame [m]."""
        return _posture.body_pose(self, posture, body)

    def landmark(self, posture: Posture, name: str) -> np.ndarray:
        """Position of landmark ``name`` in the thorax frame [m]."""
        return _posture.landmark_position(self, posture, name)

    def contact_residuals(self, posture: Posture) -> np.ndarray:
        """Signed distance [m] of TS and AI from their scapulothoracic contact ellipsoids."""
        return _rhythm.landmark_ellipsoid_residuals(self, posture)


def load_model(path: str | Path | None = None, *, muscles: str | Path | None = None,
               body_mass: float = DEFAULT_BODY_MASS_KG) -> ShoulderModel:
    """Load a shoulder model.

    Args:
        path: a ``shoulder.urdf`` (its ``muscles.yaml`` is read from the same folder) or a folder
            holding both; ``None`` loads the packaged default model (Seth et al. 2019).
        muscles: another muscle-and-obstacle file to use with the URDF.
        body_mass: the subject's body mass [kg] for % body-weight outputs (default 70 kg).

    Raises:
        ModelFileError: a file is missing or malformed.
    """
    if path is not None and Path(path).is_dir():
        path = Path(path) / "shoulder.urdf"
    return ShoulderModel(path, muscles, body_mass=body_mass)

"""Rotation helpers: validation, Euler sequences, quaternions (thin wrappers over scipy).

Conventions: a rotation matrix ``R`` maps child-frame coordinates to parent-frame coordinates.
Euler sequences are intrinsic (each rotation about the axis of the frame produced by the previous
ones): ``"YXZ"`` means ``R = Ry(a) @ Rx(b) @ Rz(c)``. Quaternions are ``(x, y, z, w)`` like Pinocchio,
scipy and ROS unless ``scalar_first=True``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from shoulder_pin._input import real_array
from shoulder_pin.errors import PostureError

__all__ = ["as_rotation_matrix", "check_rotation", "euler_from_matrix", "matrix_from_euler", "quaternion_from_matrix"]

#: Largest accepted deviation of RᵀR from I (and of |q| from 1) for user input.
ORTHONORMAL_TOL = 1e-6


def check_rotation(R: object, what: str = "rotation") -> np.ndarray:
    """Return ``R`` as a float (3, 3) array after checking it is a finite proper rotation.

    Raises:
        PostureError: not 3×3, not finite, not orthonormal within 1e-6, or a reflection.
    """
    M = real_array(R, what, "a 3×3 rotation matrix")
    if M.shape != (3, 3):
        raise PostureError(f"{what}: expected a 3×3 rotation matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise PostureError(f"{what}: contains NaN or infinity")
    err = np.abs(M.T @ M - np.eye(3)).max()
    if err > ORTHONORMAL_TOL:
        raise PostureError(f"{what}: not orthonormal (max |RᵀR − I| = {err:.2e} > {ORTHONORMAL_TOL:g})")
    if np.linalg.det(M) < 0:
        raise PostureError(f"{what}: is a reflection (det = −1), not a rotation")
    return M


def as_rotation_matrix(value: object, what: str = "rotation", *, scalar_first: bool = False) -> np.ndarray:
    """Accept a 3×3 rotation matrix or a unit quaternion (4,) and return the matrix.

    A quaternion is ``(x, y, z, w)`` (``scalar_first=False``) or ``(w, x, y, z)``; its norm must be 1
    within 1e-6 (IMU output is), and it is then normalised exactly.
    """
    if isinstance(value, Rotation):
        arr = value.as_matrix()
        if arr.shape != (3, 3):
            raise PostureError(f"{what}: expected one rotation, got a scipy Rotation holding {len(value)} rotations")
    else:
        arr = real_array(value, what, "a 3×3 rotation matrix or a unit quaternion (4,)")
    if arr.shape not in ((4,), (3, 3)):
        raise PostureError(f"{what}: expected a 3×3 rotation matrix or a unit quaternion (4,), got shape {arr.shape}")
    if arr.shape == (4,):
        if not np.all(np.isfinite(arr)):
            raise PostureError(f"{what}: quaternion contains NaN or infinity")
        norm = float(np.linalg.norm(arr))
        if abs(norm - 1.0) > ORTHONORMAL_TOL:
            raise PostureError(f"{what}: quaternion norm is {norm:.9f}, expected 1 (±{ORTHONORMAL_TOL:g})")
        q = arr / norm
        if scalar_first:
            q = np.array([q[1], q[2], q[3], q[0]])
        return Rotation.from_quat(q).as_matrix()
    return check_rotation(arr, what)


def matrix_from_euler(sequence: str, angles: object, *, degrees: bool = False) -> np.ndarray:
    """Rotation matrix of an intrinsic Euler ``sequence`` (e.g. ``"YXZ"``, ``"YXY"``)."""
    a = real_array(angles, f"Euler angles for {sequence}", "3 finite numbers")
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise PostureError(f"Euler angles for {sequence}: expected 3 finite numbers, got {angles!r}")
    seq = sequence.upper()
    if len(seq) != 3 or any(c not in "XYZ" for c in seq):
        raise PostureError(f"Euler sequence {sequence!r}: expected three of X, Y, Z (e.g. 'YXZ', 'YXY')")
    if degrees:
        a = np.deg2rad(a)
    # scipy's own arithmetic (elementary quaternions composed intrinsically, then its quaternion → matrix
    # formula) in plain floats: the same bits as Rotation.from_euler(seq, a).as_matrix() (tested), ~10× faster
    q = _elementary_quaternion(seq[0], float(a[0]))
    q = _compose(q, _elementary_quaternion(seq[1], float(a[1])))
    x, y, z, w = _compose(q, _elementary_quaternion(seq[2], float(a[2])))
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.array([[x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)],
                     [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)],
                     [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2]])


_AXIS = {"X": 0, "Y": 1, "Z": 2}


def _elementary_quaternion(axis: str, angle: float) -> list[float]:
    """(x, y, z, w) of a rotation by ``angle`` [rad] about the coordinate ``axis``."""
    q = [0.0, 0.0, 0.0, math.cos(angle / 2)]
    q[_AXIS[axis]] = math.sin(angle / 2)
    return q


def _compose(p: list[float], q: list[float]) -> list[float]:
    """Quaternion product p·q, (x, y, z, w), in scipy's order of operations."""
    c0 = p[1] * q[2] - p[2] * q[1]
    c1 = p[2] * q[0] - p[0] * q[2]
    c2 = p[0] * q[1] - p[1] * q[0]
    return [p[3] * q[0] + q[3] * p[0] + c0, p[3] * q[1] + q[3] * p[1] + c1, p[3] * q[2] + q[3] * p[2] + c2,
            p[3] * q[3] - p[0] * q[0] - p[1] * q[1] - p[2] * q[2]]


def euler_from_matrix(sequence: str, R: np.ndarray, *, degrees: bool = False) -> np.ndarray:
    """Intrinsic Euler angles of ``R`` for ``sequence``; at gimbal lock the third angle is set to 0."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy warns at gimbal lock
        return Rotation.from_matrix(R).as_euler(sequence.upper(), degrees=degrees)


def quaternion_from_matrix(R: np.ndarray, *, scalar_first: bool = False) -> np.ndarray:
    """Unit quaternion of ``R`` (``(x, y, z, w)`` unless ``scalar_first``), with w ≥ 0 (Eigen, via Pinocchio)."""
    q = np.array(pin.Quaternion(np.asarray(R, dtype=float)).coeffs())
    q /= np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return np.array([q[3], q[0], q[1], q[2]]) if scalar_first else q

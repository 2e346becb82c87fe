"""Euler matrices of :mod:`shoulder_pin.posture.rotations` against scipy's intrinsic (upper-case) sequences."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shoulder_pin.errors import PostureError
from shoulder_pin.posture.rotations import euler_from_matrix, matrix_from_euler


@pytest.mark.parametrize("sequence", ["YXZ", "YXY", "XYZ", "ZXY", "ZYX", "XZX", "yxz"])
def test_matrix_from_euler_equals_scipy_intrinsic_to_the_bit(sequence):
    """The rhythms' bit-for-bit results rest on it (tests/test_rhythm_ludewig.py, degroot-brand unchanged)."""
    rng = np.random.default_rng(7)
    for angles in rng.uniform(-4.0, 4.0, (300, 3)):
        want = Rotation.from_euler(sequence.upper(), angles).as_matrix()
        assert np.array_equal(matrix_from_euler(sequence, angles), want)
        degrees = np.degrees(angles)
        assert np.array_equal(matrix_from_euler(sequence, degrees, degrees=True),
                              Rotation.from_euler(sequence.upper(), degrees, degrees=True).as_matrix())


def test_matrix_from_euler_round_trip_and_order():
    R = matrix_from_euler("YXZ", [0.3, -0.2, 0.5])
    np.testing.assert_allclose(euler_from_matrix("YXZ", R), [0.3, -0.2, 0.5], atol=1e-14)
    # intrinsic YXZ = Ry(a) Rx(b) Rz(c): the first angle turns about the parent Y axis
    np.testing.assert_allclose(matrix_from_euler("YXZ", [np.pi / 2, 0, 0]) @ [1, 0, 0], [0, 0, -1], atol=1e-15)


@pytest.mark.parametrize("sequence", ["YX", "ABC", "YXZY"])
def test_matrix_from_euler_rejects_unknown_sequences(sequence):
    with pytest.raises(PostureError, match="expected three of X, Y, Z"):
        matrix_from_euler(sequence, [0.0, 0.0, 0.0])

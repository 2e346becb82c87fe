"""Conversion of user input to float arrays, refusing what numpy would silently turn into numbers.

``np.asarray(x, dtype=float)`` raises a bare ``ValueError``/``TypeError`` on junk, turns ``"1.5"`` and
``b"2"`` into numbers, ``None`` into NaN, and drops the imaginary part of numpy complex values with
only a warning. These helpers raise the caller's :class:`~shoulder_pin.errors.ShoulderPinError`
subclass instead, with a message saying what was expected.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from shoulder_pin.errors import PostureError, ShoulderPinError

__all__ = ["real_array", "real_number"]

_ComplexWarning = getattr(np, "exceptions", np).ComplexWarning  # np.exceptions from numpy 1.25


def _shown(value: Any) -> str:
    text = " ".join(repr(value).split())  # one line
    return text if len(text) <= 80 else text[:77] + "..."


def real_array(value: Any, what: str, expected: str, error: type[ShoulderPinError] = PostureError) -> np.ndarray:
    """``value`` as a float array; strings, bytes, complex numbers and non-numeric objects are refused.

    Finiteness and shape are the caller's to check (with its own message).

    Raises:
        error: "{what}: expected {expected}, got …".
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value.astype(float, copy=False)
    if isinstance(value, (float, int)) and not isinstance(value, bool):
        return np.array(float(value))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", _ComplexWarning)
            raw = np.asarray(value)
            kind = raw.dtype.kind
            if kind == "O":  # mixed objects (None, strings inside lists, …): each must be a real number
                if any(isinstance(v, (str, bytes, complex, np.complexfloating)) or v is None for v in raw.flat):
                    raise TypeError
            elif kind not in "biuf":  # strings, bytes, complex, datetimes, structured
                raise TypeError
            return np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError, _ComplexWarning):
        raise error(f"{what}: expected {expected}, got {_shown(value)} ({type(value).__name__})") from None


def real_number(value: Any, what: str, unit: str, error: type[ShoulderPinError] = PostureError) -> float:
    """``value`` as one finite float (a real number or a 0-d array).

    Raises:
        error: not a real number, or not finite.
    """
    expected = f"a finite number [{unit}]"
    a = real_array(value, what, expected, error)
    if a.shape != ():
        raise error(f"{what}: expected {expected}, got an array of shape {a.shape}")
    v = float(a)
    if not np.isfinite(v):
        raise error(f"{what}: expected {expected}, got {v}")
    return v

"""Shared fixtures: the packaged model, the OpenSim reference data, the reference folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from shoulder_pin import load_model

TESTS = Path(__file__).parent
REPO = TESTS.parent
#: The shared reference data beside the checkout (present on developer machines and in CI).
REFERENCE = REPO.parent / "shared" / "reference"
SETH_OSIM = REFERENCE / "seth2019-thoracoscapular" / "ThoracoscapularShoulderModel.osim"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Tests marked ``slow`` (long fuzz draws, heavy sweeps) run only when selected: ``pytest -m slow``."""
    if "slow" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="slow: run with -m slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def model():
    return load_model()


@pytest.fixture(scope="session")
def opensim_reference() -> dict:
    """Postures assembled by OpenSim 4.6 on the source model (tools/opensim_reference.py)."""
    return json.loads((TESTS / "data" / "opensim_reference.json").read_text())


def assert_points_close(actual, expected, atol, what="points"):
    """Assert two (…, 3) arrays of points agree within ``atol`` [m], printing the worst mismatch."""
    a, e = np.asarray(actual, float), np.asarray(expected, float)
    err = np.linalg.norm(a - e, axis=-1)
    worst = int(np.argmax(err)) if err.ndim else 0
    assert np.all(err <= atol), f"{what}: worst error {np.max(err):.3e} m at index {worst} > {atol:.1e} m"

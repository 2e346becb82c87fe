"""Worker processes that each load the model once (for batch solves and long studies).

Workers receive postures as Pinocchio configurations (plain arrays) and load the model from the same
files as the parent, so their results are those of a serial run.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable

from shoulder_pin.model import Model

__all__ = ["model_pool", "worker_model"]

_WORKER_MODEL: Model | None = None


def _init(urdf: str, muscles: str, body_mass: float) -> None:
    global _WORKER_MODEL
    from shoulder_pin.shoulder import load_model

    _WORKER_MODEL = load_model(urdf, muscles=muscles, body_mass=body_mass)


def worker_model() -> Model:
    """The model loaded in this worker process (inside a task of :func:`model_pool`)."""
    if _WORKER_MODEL is None:
        raise RuntimeError("worker_model() is only valid inside a model_pool worker")
    return _WORKER_MODEL


def model_pool(model: Model, workers: int | None = None) -> ProcessPoolExecutor:
    """A process pool whose workers each hold a copy of ``model`` (use as a context manager)."""
    n = workers if workers is not None else (os.cpu_count() or 1)
    return ProcessPoolExecutor(max_workers=max(1, n), initializer=_init,
                               initargs=(str(model.urdf_path), str(model.muscles_path), model.body_mass))


def chunk_size(n_jobs: int, workers: int) -> int:
    """A chunk size that keeps every worker busy with a few chunks."""
    return max(1, n_jobs // (4 * max(1, workers)))


Task = Callable[[Any], Any]

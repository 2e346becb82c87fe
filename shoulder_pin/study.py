"""Long OLO studies with checkpoints: every finished posture is saved atomically and can be resumed.

A study is the orientation sweeps of a trajectory (postures × magnitudes × orientations × muscles).
Each posture's activations go to ``<out>/checkpoints/posture_<i>.npz`` (numpy ``savez``, read back with
``allow_pickle=False``) through a temporary file and ``os.replace``, together with the study's key
(masses, step, posture rotations), so ``resume=True`` reuses exactly the postures already done and
refuses checkpoints of another study.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from shoulder_pin.errors import ShoulderPinError
from shoulder_pin.fileio import atomic_target
from shoulder_pin.model import Model
from shoulder_pin.olo import OrientationSweep, load_directions, load_frame, sweep_many
from shoulder_pin.parallel import model_pool, worker_model
from shoulder_pin.posture import Posture, posture_from_q

__all__ = ["StudyError", "StudyResult", "run_olo_study"]


class StudyError(ShoulderPinError):
    """A checkpoint folder belongs to another study, or a checkpoint is unreadable."""


@dataclass(frozen=True)
class StudyResult:
    """Activations (n_postures, n_masses, n_phi, n_muscles) and the sweeps they came from."""

    activations: np.ndarray
    phi_deg: np.ndarray
    masses: tuple[float, ...]
    sweeps: tuple[tuple[OrientationSweep, ...], ...]  # [posture][mass]
    resumed: int  # postures read from checkpoints


def _key(postures: Sequence[Posture], masses: Sequence[float], step_deg: float, options: dict[str, Any]) -> str:
    payload = {"masses": [float(m) for m in masses], "step_deg": float(step_deg),
               "options": {k: str(v) for k, v in sorted(options.items())},
               "q": [np.round(p.q, 12).tolist() for p in postures]}
    return json.dumps(payload, sort_keys=True)


def _save_atomic(path: Path, **arrays: np.ndarray) -> None:
    with atomic_target(path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)


def _sweep_task(args: tuple[np.ndarray, list[float], float, dict[str, Any]]) -> tuple[np.ndarray, list[list[str]]]:
    q, masses, step_deg, options = args
    model = worker_model()
    sweeps = sweep_many(model, posture_from_q(q, model), masses, step_deg=step_deg, **options)
    return np.array([s.activations for s in sweeps]), [list(s.status) for s in sweeps]


def run_olo_study(model: Model, postures: Sequence[Posture], masses: Sequence[float], *, step_deg: float = 1.0,
                  out_dir: str | Path | None = None, resume: bool = False, workers: int = 1,
                  progress: Callable[[int], None] | None = None, **options: Any) -> StudyResult:
    """Orientation sweeps of every posture and magnitude, checkpointed into ``out_dir`` when given.

    ``workers > 1`` computes postures in worker processes (same results); finished postures are
    checkpointed by this process as they arrive, in order.
    """
    key = _key(postures, masses, step_deg, options)
    ckpt = Path(out_dir) / "checkpoints" if out_dir is not None else None
    if ckpt is not None:
        ckpt.mkdir(parents=True, exist_ok=True)
        key_file = ckpt / "study.json"
        if key_file.exists() and resume and key_file.read_text() != key:
            raise StudyError(f"{ckpt} holds checkpoints of another study (other postures, masses, step or "
                             f"options); use another --out folder or drop --resume")
        if not resume:
            for old in ckpt.glob("posture_*.npz"):
                old.unlink()
        key_file.write_text(key)
    pool = model_pool(model, workers) if workers > 1 else None
    pending: dict[int, Any] = {}
    if pool is not None:
        for i, posture in enumerate(postures):
            done = ckpt is not None and resume and (ckpt / f"posture_{i:04d}.npz").exists()
            if not done:
                pending[i] = pool.submit(_sweep_task, (posture.q, [float(m) for m in masses], step_deg, dict(options)))
    try:
        return _collect(model, postures, masses, step_deg, options, ckpt, resume, pending, progress)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)


def _sweeps(model: Model, posture: Posture, phi: np.ndarray, activations: np.ndarray, status: Any,
            masses: Sequence[float]) -> tuple[OrientationSweep, ...]:
    """Sweeps of one posture rebuilt from stored arrays (a checkpoint or a worker's result)."""
    elbow, u, e_ref = load_frame(model, posture)
    dirs = load_directions(u, e_ref, phi)
    return tuple(OrientationSweep(phi, activations[j], tuple(str(x) for x in status[j]), float(m), dirs, elbow, u,
                                  e_ref, float("nan"), model.muscle_names) for j, m in enumerate(masses))


def _collect(model: Model, postures: Sequence[Posture], masses: Sequence[float], step_deg: float,
             options: dict[str, Any], ckpt: Path | None, resume: bool, pending: dict[int, Any],
             progress: Callable[[int], None] | None) -> StudyResult:
    all_sweeps, acts, resumed = [], [], 0
    phi = np.arange(0.0, 360.0, step_deg)
    for i, posture in enumerate(postures):
        path = ckpt / f"posture_{i:04d}.npz" if ckpt is not None else None
        if path is not None and resume and path.exists() and i not in pending:
            try:
                with np.load(path, allow_pickle=False) as z:
                    sweeps = _sweeps(model, posture, z["phi_deg"], z["activations"], z["status"], masses)
            except Exception as exc:  # a damaged file: say which, the user deletes it to recompute
                raise StudyError(f"checkpoint {path} is unreadable ({exc}); delete it to recompute") from None
            resumed += 1
        else:
            if i in pending:
                a, status = pending[i].result()
                sweeps = _sweeps(model, posture, phi, a, status, masses)
            else:
                sweeps = tuple(sweep_many(model, posture, masses, step_deg=step_deg, **options))
            if path is not None:
                _save_atomic(path, activations=np.array([s.activations for s in sweeps]),
                             phi_deg=sweeps[0].phi_deg, status=np.array([list(s.status) for s in sweeps]))
        all_sweeps.append(sweeps)
        acts.append([s.activations for s in sweeps])
        if progress is not None:
            progress(i + 1)
    return StudyResult(np.array(acts), all_sweeps[0][0].phi_deg, tuple(float(m) for m in masses),
                       tuple(all_sweeps), resumed)

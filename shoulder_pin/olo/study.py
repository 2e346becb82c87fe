"""Long OLO studies with checkpoints: every finished posture is saved atomically and can be resumed.

A study is the orientation sweeps of a trajectory (postures × magnitudes × orientations × muscles).
Each posture's activations go to ``<out>/checkpoints/posture_<i>.npz`` (numpy ``savez``, read back with
``allow_pickle=False``) through a temporary file and ``os.replace``. ``<out>/checkpoints/study.json``
holds the study's key (postures, masses, step, options), and every checkpoint carries the key's
SHA-256, its posture index, the posture's q and the shape of its activations. ``resume=True`` reuses a
checkpoint only when all of those match this study and its arrays have the expected shapes, dtypes,
finite values and known statuses; any other checkpoint is named in a :class:`CheckpointWarning` and
recomputed. Temporary files a killed run left behind are removed when the next run starts.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Sequence, cast

import numpy as np

from shoulder_pin.errors import ShoulderPinWarning, StudyError
from shoulder_pin.fileio import atomic_target, remove_stale_temporaries, write_text_atomic
from shoulder_pin.model.frozen import Model
from shoulder_pin.olo.sweeps import OrientationSweep, load_directions, load_frame, orientations, sweep_many
from shoulder_pin.parallel import worker_model
from shoulder_pin.posture.pose import Posture, posture_from_q

__all__ = ["CheckpointWarning", "StudyError", "StudyResult", "run_olo_study"]

#: statuses a sweep point can have (shoulder_pin.solvers' QP statuses)
_STATUSES = frozenset({"optimal", "infeasible", "unbounded", "max_iter", "error"})
#: |q - stored q| allowed (the study key rounds q to 12 decimals)
_Q_TOL = 1e-11


class CheckpointWarning(ShoulderPinWarning):
    """A checkpoint does not belong to this study or posture, or is damaged: it is recomputed."""


@dataclass(frozen=True)
class StudyResult:
    """Activations (n_postures, n_masses, n_phi, n_muscles) and the sweeps they came from."""

    activations: np.ndarray
    phi_deg: np.ndarray
    masses: tuple[float, ...]
    sweeps: tuple[tuple[OrientationSweep, ...], ...]  # [posture][mass]
    resumed: int  # postures read from checkpoints
    rejected: tuple[tuple[str, str], ...] = field(default=())  # (checkpoint path, why) recomputed on resume


def _key(postures: Sequence[Posture], masses: Sequence[float] | np.ndarray, step_deg: float, options: dict[str, Any]) -> str:
    payload = {"masses": [float(m) for m in masses], "step_deg": float(step_deg),
               "options": {k: str(v) for k, v in sorted(options.items())},
               "q": [np.round(p.q, 12).tolist() for p in postures]}
    if not all(p.upright for p in postures):  # a tilted thorax (keeps the upright studies' hashes as they were)
        payload["gravity"] = [list(p.gravity) for p in postures]
    return json.dumps(payload, sort_keys=True)


def _save_atomic(path: Path, **arrays: np.ndarray) -> None:
    with atomic_target(path, suffix=".npz") as tmp:
        # numpy's stub refuses **dict[str, ndarray] since a key could be "allow_pickle" (numpy >= 2.1's flag);
        # the keys here are the checkpoint's array names (_save_atomic's one caller)
        np.savez(tmp, **cast("dict[str, Any]", arrays))


def _check_study_file(key_file: Path, key: str) -> None:
    """On resume: refuse a corrupt ``study.json`` and one of another study."""
    try:
        text = key_file.read_text(encoding="utf-8")
        stored = json.loads(text)
        if not isinstance(stored, dict) or not {"masses", "step_deg", "options", "q"} <= stored.keys():
            raise ValueError("not a study key")
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise StudyError(f"{key_file} is corrupt ({type(exc).__name__}: {exc}), so its checkpoints cannot be "
                         f"checked against this study; delete {key_file.parent} to start over, or drop "
                         f"--resume to recompute every posture") from None
    if text != key:
        raise StudyError(f"{key_file.parent} holds checkpoints of another study (other postures, masses, step or "
                         f"options); use another --out folder or drop --resume")


def _read_checkpoint(path: Path, index: int, q: np.ndarray, study_hash: str, phi: np.ndarray,
                     shape: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray] | str:
    """``(activations, status)`` of a checkpoint that belongs to posture ``index`` of this study, or why not."""
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = sorted({"study_sha256", "index", "q", "shape", "activations", "phi_deg", "status"} - set(z.files))
            if missing:
                return f"it lacks {', '.join(missing)} (written by another version or program)"
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - a truncated or foreign file: any reader error means unreadable
        return f"it is unreadable ({type(exc).__name__}: {exc})"
    h, i, qs, sh = arrays["study_sha256"], arrays["index"], arrays["q"], arrays["shape"]
    if h.shape != () or h.dtype.kind != "U" or str(h) != study_hash:
        return "it belongs to another study (its study hash differs)"
    if i.shape != () or i.dtype.kind not in "iu":
        return f"its posture index is malformed ({i.dtype}, shape {i.shape})"
    if int(i) != index:
        return f"it holds posture {int(i)}, not posture {index} (copied or renamed?)"
    if qs.dtype != np.float64 or qs.shape != q.shape or not np.all(np.abs(qs - q) <= _Q_TOL):
        return f"its posture q differs from posture {index}'s"
    if sh.dtype.kind not in "iu" or tuple(sh.tolist()) != shape:
        return f"it records shape {tuple(np.atleast_1d(sh).tolist())}, this study needs {shape}"
    a, p, s = arrays["activations"], arrays["phi_deg"], arrays["status"]
    if a.dtype != np.float64 or a.shape != shape:
        return f"its activations are {a.dtype} of shape {a.shape}, expected float64 of shape {shape}"
    if p.dtype != np.float64 or not np.array_equal(p, phi):
        return "its orientations differ from this study's"
    if s.dtype.kind != "U" or s.shape != shape[:2]:
        return f"its status array is {s.dtype} of shape {s.shape}, expected strings of shape {shape[:2]}"
    unknown = sorted(set(s.ravel().tolist()) - _STATUSES)
    if unknown:
        return f"its status array holds unknown statuses {unknown[:3]}"
    optimal = s == "optimal"
    if not np.all(np.isfinite(a[optimal])):
        return "its activations hold NaN or infinite values at solved orientations"
    finite = a[np.isfinite(a)]
    if finite.size and (finite.min() < 0.0 or finite.max() > 1.0):
        return "its activations leave [0, 1]"
    return a, s


def _sweep_task(args: tuple[np.ndarray, tuple[float, float, float], list[float], float, dict[str, Any]]
                ) -> tuple[np.ndarray, list[list[str]]]:
    q, gravity, masses, step_deg, options = args
    model = worker_model()
    posture = replace(posture_from_q(q, model), gravity=gravity)
    sweeps = sweep_many(model, posture, masses, step_deg=step_deg, **options)
    return np.array([s.activations for s in sweeps]), [list(s.status) for s in sweeps]


def _sweep_chunk(model: Model, chunk: tuple[list[tuple[np.ndarray, tuple[float, float, float]]], list[float], float,
                                              dict[str, Any]]) -> list[tuple[np.ndarray, list[list[str]]]]:
    """A Dask task: the sweeps of a chunk of postures (given as (q, gravity in the thorax frame)) on the
    worker's model."""
    poses, masses, step_deg, options = chunk
    out = []
    for q, gravity in poses:
        posture = replace(posture_from_q(q, model), gravity=gravity)
        sweeps = sweep_many(model, posture, masses, step_deg=step_deg, **options)
        out.append((np.array([s.activations for s in sweeps]), [list(s.status) for s in sweeps]))
    return out


#: rough cost of one orientation in a sweep [s] (the active-set walk; for sizing tasks, not for results)
SECONDS_PER_ORIENTATION = 1e-5


def run_olo_study(model: Model, postures: Sequence[Posture], masses: Sequence[float] | np.ndarray, *, step_deg: float = 1.0,
                  out_dir: str | Path | None = None, resume: bool = False, workers: int = 1,
                  progress: Callable[[int], None] | None = None, scheduler: str | None = None,
                  engine: Any = None, chunk_postures: int | None = None,
                  on_posture: Callable[[int, np.ndarray], None] | None = None, **options: Any) -> StudyResult:
    """Orientation sweeps of every posture and magnitude, checkpointed into ``out_dir`` when given.

    Where the postures are computed (:mod:`shoulder_pin.olo.engine`): ``scheduler`` = a Dask scheduler address
    (or ``DASK_SCHEDULER_ADDRESS``), ``"local"`` (a LocalCluster of ``workers`` processes, the default for
    ``workers > 1`` with Dask installed), ``"processes"`` (the local process pool, the default without Dask)
    or ``"serial"`` (the default for ``workers == 1``); or an open :class:`~shoulder_pin.olo.engine.Engine`.
    On Dask, tasks are chunks of ``chunk_postures`` postures (default: a few seconds of work each, at least
    three tasks per worker). Results equal the serial run's. Finished postures are checkpointed by this
    process as they arrive. With ``resume=True`` a checkpoint that fails any check is named in a
    :class:`CheckpointWarning` and recomputed; a corrupt ``study.json`` or one of another study raises
    :class:`StudyError`. ``progress(k)``: k postures are done (resumed ones included). ``on_posture(i, a)``
    is called once per posture with its activations (n_masses, n_phi, n_muscles) as soon as they are known
    (an analysis can then run while the workers compute).
    """
    key = _key(postures, masses, step_deg, options)
    study_hash = hashlib.sha256(key.encode("utf-8")).hexdigest()
    phi = orientations(step_deg, options.get("phi_deg"))
    shape = (len(masses), len(phi), model.n_muscles)
    ckpt = Path(out_dir) / "checkpoints" if out_dir is not None else None
    loaded: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    rejected: list[tuple[str, str]] = []
    if ckpt is not None:
        ckpt.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(ckpt, r"posture_\d{4,}", ".npz")  # left by a killed run
        remove_stale_temporaries(ckpt, "study", ".json")
        key_file = ckpt / "study.json"
        if resume and key_file.exists():
            _check_study_file(key_file, key)
        if not resume:
            for old in ckpt.glob("posture_*.npz"):
                old.unlink()
        write_text_atomic(key_file, key)
        if resume:
            for i, posture in enumerate(postures):
                path = ckpt / f"posture_{i:04d}.npz"
                if not path.exists():
                    continue
                got = _read_checkpoint(path, i, np.asarray(posture.q, dtype=float), study_hash, phi, shape)
                if isinstance(got, str):
                    rejected.append((str(path), got))
                    warnings.warn(CheckpointWarning(f"checkpoint {path} is not used: {got}; recomputing "
                                                    f"posture {i}"), stacklevel=2)
                else:
                    loaded[i] = got
    n_resumed = len(loaded)
    announced: set[int] = set()
    if on_posture is not None:
        user_hook = on_posture

        def on_posture(i: int, a: np.ndarray) -> None:
            if i not in announced:
                announced.add(i)
                user_hook(i, a)
    from shoulder_pin.olo.engine import Engine, chunk_items

    own = engine is None
    eng = engine if engine is not None else Engine(model, scheduler=scheduler, workers=workers)
    if own and eng.kind == "serial":
        return _collect(model, postures, masses, step_deg, options, ckpt, study_hash, phi, shape, loaded, {},
                        progress, tuple(rejected), n_resumed, on_posture)
    pending: dict[int, Any] = {}
    if own:
        eng.__enter__()
    try:
        todo = [i for i in range(len(postures)) if i not in loaded]
        job = ([float(m) for m in masses], step_deg, dict(options))
        if eng.kind == "processes" and model is eng.model:  # one posture a task (the pool's workers take turns)
            for i in todo:
                pending[i] = eng._pool.submit(_sweep_task, (postures[i].q, tuple(postures[i].gravity), *job))
        elif eng.kind != "serial" and todo:
            per = chunk_postures or chunk_items(len(todo), eng.n_workers,
                                                1e-3 + len(masses) * len(phi) * SECONDS_PER_ORIENTATION)
            groups = [todo[a:a + per] for a in range(0, len(todo), per)]
            done = len(loaded)
            if progress is not None and done:
                progress(done)
            chunks = [(c, ([(np.asarray(postures[i].q), tuple(postures[i].gravity)) for i in g], *job))
                      for c, g in enumerate(groups)]
            for c, results in eng.run(_sweep_chunk, chunks, key_prefix="olo-study", model=model):
                for i, (a, status) in zip(groups[c], results):
                    if ckpt is not None:
                        _write_checkpoint(ckpt, i, postures[i], a, np.array(status), phi, study_hash, shape)
                    loaded[i] = (a, np.array(status))
                    if on_posture is not None:
                        on_posture(i, a)
                done += len(groups[c])
                if progress is not None:
                    progress(done)
            progress = None  # reported above
        return _collect(model, postures, masses, step_deg, options, ckpt, study_hash, phi, shape, loaded, pending,
                        progress, tuple(rejected), n_resumed, on_posture)
    finally:  # an exception or Ctrl-C here: drop the queued postures, wait only for the running ones
        for fut in pending.values():
            fut.cancel()
        if own:
            eng.__exit__(None, None, None)


def _write_checkpoint(ckpt: Path, i: int, posture: Posture, activations: np.ndarray, status: np.ndarray,
                      phi: np.ndarray, study_hash: str, shape: tuple[int, int, int]) -> None:
    _save_atomic(ckpt / f"posture_{i:04d}.npz", activations=np.asarray(activations, dtype=np.float64),
                 phi_deg=np.asarray(phi, dtype=np.float64), status=np.asarray(status),
                 study_sha256=np.array(study_hash), index=np.array(i, dtype=np.int64),
                 q=np.asarray(posture.q, dtype=np.float64), shape=np.array(shape, dtype=np.int64))


def _sweeps(model: Model, posture: Posture, phi: np.ndarray, activations: np.ndarray, status: Any,
            masses: Sequence[float] | np.ndarray) -> tuple[OrientationSweep, ...]:
    """Sweeps of one posture rebuilt from stored arrays (a checkpoint or a worker's result)."""
    elbow, u, e_ref = load_frame(model, posture)
    dirs = load_directions(u, e_ref, phi)
    return tuple(OrientationSweep(phi, activations[j], tuple(map(str, np.asarray(status[j]).tolist())), float(m), dirs, elbow, u,
                                  e_ref, float("nan"), model.muscle_names) for j, m in enumerate(masses))


def _collect(model: Model, postures: Sequence[Posture], masses: Sequence[float] | np.ndarray, step_deg: float,
             options: dict[str, Any], ckpt: Path | None, study_hash: str, phi: np.ndarray,
             shape: tuple[int, int, int],
             loaded: dict[int, tuple[np.ndarray, np.ndarray]], pending: dict[int, Any],
             progress: Callable[[int], None] | None, rejected: tuple[tuple[str, str], ...],
             n_resumed: int, on_posture: Callable[[int, np.ndarray], None] | None = None) -> StudyResult:
    all_sweeps, acts = [], []
    for i, posture in enumerate(postures):
        if i in loaded:
            a, status = loaded[i]
            sweeps = _sweeps(model, posture, phi, a, status, masses)
        else:
            if i in pending:
                a, status = pending[i].result()
                sweeps = _sweeps(model, posture, phi, a, status, masses)
            else:
                sweeps = tuple(sweep_many(model, posture, masses, step_deg=step_deg, **options))
            if ckpt is not None:
                _write_checkpoint(ckpt, i, posture, np.array([s.activations for s in sweeps]),
                                  np.array([list(s.status) for s in sweeps]), sweeps[0].phi_deg, study_hash, shape)
        all_sweeps.append(sweeps)
        acts.append([s.activations for s in sweeps])
        if on_posture is not None:
            on_posture(i, np.array(acts[-1]))
        if progress is not None:
            progress(i + 1)
    return StudyResult(np.array(acts), all_sweeps[0][0].phi_deg, tuple(float(m) for m in masses),
                       tuple(all_sweeps), n_resumed, rejected)

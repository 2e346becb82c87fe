"""The study engine: chunks of work as Dask tasks, or the local process pool when Dask is not installed.

Where the work runs (:func:`resolve_scheduler`):

* ``scheduler="tcp://HOST:PORT"`` (or the environment variable ``DASK_SCHEDULER_ADDRESS``): an existing Dask
  cluster (``dask scheduler`` + ``dask worker tcp://HOST:PORT`` on the machines, each with shoulder_pin
  installed);
* ``scheduler="local"`` — the default with ``workers > 1`` when ``dask`` and ``distributed`` are installed
  (extra ``shoulder_pin[distributed]``): a :class:`distributed.LocalCluster` of ``workers`` processes (one
  thread each) whose scheduler listens on 127.0.0.1 only, dashboard off;
* ``scheduler="processes"`` — the default without Dask: the local process pool of :mod:`shoulder_pin.parallel`;
* ``workers == 1`` and no scheduler: in this process (``"serial"``).

The model goes to each worker once: its two files' bytes and SHA-256 are scattered to every worker
(``Client.scatter(..., broadcast=True)``) and every task receives that one future; a worker rebuilds the model
from the bytes on first use and keeps it per hash (:func:`shoulder_pin.parallel.model_from_spec`). Tasks return
plain arrays; the caller's ``on_result`` stores each chunk as it completes (``as_completed``), so a result is on
disk as soon as it exists. A worker that dies loses only the task it was running: the Dask scheduler runs it
again elsewhere (up to ``distributed.scheduler.allowed-failures`` times).

LocalCluster workers die with the process that started them, a SIGKILL included (Linux ``PR_SET_PDEATHSIG``
in each worker, like the process pool's workers; a LocalCluster's nannies live in that process), and ignore
SIGINT (Ctrl-C is the parent's).
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import sys
import time
from concurrent.futures import as_completed as futures_as_completed
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from shoulder_pin.errors import MissingExtraError, OptionError
from shoulder_pin.model.frozen import Model
from shoulder_pin.parallel import model_from_spec, model_pool, register_model, worker_model

__all__ = ["Engine", "ModelSpec", "chunk_items", "dask_available", "model_spec", "resolve_scheduler"]

#: the words ``--scheduler`` takes besides an address
SCHEDULER_WORDS = ("local", "processes", "serial")
#: environment variable naming an existing scheduler (Dask's own name for it)
ENV_SCHEDULER = "DASK_SCHEDULER_ADDRESS"


def dask_available() -> bool:
    """Whether ``dask`` and ``distributed`` are importable (the ``[distributed]`` extra)."""
    return importlib.util.find_spec("distributed") is not None and importlib.util.find_spec("dask") is not None


@dataclass(frozen=True)
class ModelSpec:
    """A model as its files' bytes (what is scattered to the workers) and their SHA-256."""

    urdf: bytes
    muscles: bytes
    body_mass: float
    sha256: str
    supplement: bytes = b""  # supplement.yaml (elbow muscles, ligaments); empty when the model has none


def spec_hash(urdf: bytes, muscles: bytes, body_mass: float, supplement: bytes) -> str:
    """SHA-256 of a model's files and body mass (what a worker checks the bytes it received against)."""
    h = hashlib.sha256()
    for part in (urdf, b"\0", muscles, b"\0", repr(float(body_mass)).encode(), b"\0", supplement):
        h.update(part)
    return h.hexdigest()


def model_spec(model: Model) -> ModelSpec:
    """The :class:`ModelSpec` of a loaded model (reads its two files; registers the model under its hash so a
    worker thread in this process reuses it instead of rebuilding it)."""
    urdf, muscles = model.urdf_path.read_bytes(), model.muscles_path.read_bytes()
    supplement = model.supplement_path.read_bytes() if model.supplement_path is not None else b""
    spec = ModelSpec(urdf, muscles, float(model.body_mass), spec_hash(urdf, muscles, model.body_mass, supplement),
                     supplement)
    register_model(spec.sha256, model)
    return spec


def resolve_scheduler(scheduler: str | None, workers: int) -> str:
    """Where a study runs: an address, ``"local"``, ``"processes"`` or ``"serial"`` (module docstring)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise OptionError(f"workers must be a positive integer, got {workers!r}")
    chosen = scheduler if scheduler not in (None, "") else os.environ.get(ENV_SCHEDULER) or None
    if chosen is None:
        if workers == 1:
            return "serial"
        return "local" if dask_available() else "processes"
    chosen = str(chosen).strip()
    if chosen in SCHEDULER_WORDS:
        if chosen == "local" and not dask_available():
            raise MissingExtraError("scheduler 'local' needs dask and distributed: pip install 'shoulder_pin[distributed]'")
        return chosen
    if "://" not in chosen and ":" not in chosen:
        raise OptionError(f"scheduler {chosen!r}: give an address such as tcp://127.0.0.1:8786, or one of "
                          f"{', '.join(SCHEDULER_WORDS)}")
    if not dask_available():
        raise MissingExtraError(f"scheduler {chosen}: a Dask cluster needs dask and distributed: "
                                "pip install 'shoulder_pin[distributed]'")
    return chosen if "://" in chosen else f"tcp://{chosen}"


def chunk_items(n_items: int, workers: int, seconds_per_item: float, *, target_s: float = 3.0,
                per_worker: int = 3) -> int:
    """Items per task: about ``target_s`` seconds of work (few tasks, little overhead), but at least
    ``per_worker`` tasks per worker when there are enough items (so the workers stay balanced)."""
    by_time = max(1, int(target_s / max(seconds_per_item, 1e-9)))
    by_balance = max(1, math.ceil(n_items / (per_worker * max(1, workers))))
    return max(1, min(by_time, by_balance))


def _dask_chunk(spec: ModelSpec, fn: Callable[[Model, Any], Any], chunk: Any) -> Any:
    """A task on a Dask worker: the model rebuilt once per worker from the scattered bytes, then ``fn``."""
    return fn(model_from_spec(spec), chunk)


def _warm(spec: ModelSpec) -> None:
    model_from_spec(spec)


def _pool_chunk(args: tuple[Callable[[Model, Any], Any], Any, ModelSpec | None]) -> Any:
    fn, chunk, spec = args
    return fn(worker_model() if spec is None else model_from_spec(spec), chunk)


class Engine:
    """Runs ``fn(model, chunk)`` for many chunks on the chosen scheduler (use as a context manager).

    ``kind`` is ``"dask"`` (a LocalCluster or an existing cluster), ``"processes"`` or ``"serial"``;
    ``address`` the scheduler's address for Dask. ``processes=False`` runs a LocalCluster's workers as
    threads of this process (tests; the model is shared, read-only).
    """

    def __init__(self, model: Model, *, scheduler: str | None = None, workers: int = 1, processes: bool = True,
                 client: Any = None):
        self.model = model
        self.workers = workers
        self.client = client
        self._own_client = False
        self._cluster: Any = None
        self._pool: Any = None
        self._spec_futures: dict[str, Any] = {}
        self._config: Any = None
        self._warm: list[Any] = []
        self.where = "dask" if client is not None else resolve_scheduler(scheduler, workers)
        self.kind = "dask" if self.where not in ("processes", "serial") else self.where
        self.processes = processes
        self.address = ""
        self.startup_s = 0.0

    def __enter__(self) -> Engine:
        t0 = time.perf_counter()
        # made (and the model registered) before a LocalCluster forks its workers: a forked worker inherits the
        # built model (copy-on-write) and finds it under its hash instead of rebuilding it from the bytes (~1.5 s)
        own_spec = model_spec(self.model) if self.kind == "dask" else None
        if self.kind == "dask" and self.client is None:
            from distributed import Client, LocalCluster

            if self.where == "local":
                if self.processes and sys.platform.startswith("linux"):
                    # workers forked from this process (imports and numba caches already loaded): ~1 s to start
                    # two on this machine instead of ~10 s spawned; a forked worker runs the path kernel
                    # serially (shoulder_pin.kernels.workspace), as the process pool's do
                    import dask

                    self._config = dask.config.set({"distributed.worker.multiprocessing-method": "fork"})
                    self._config.__enter__()
                # processes: TCP on 127.0.0.1 only; threads: Dask's in-process transport (no socket at all)
                where = {"host": "127.0.0.1"} if self.processes else {}
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=self.processes,
                                             dashboard_address=None, silence_logs=40, **where)
                self.client = Client(self._cluster)
                if self.processes:
                    from shoulder_pin.olo.dask_plugins import install_local_plugins

                    install_local_plugins(self.client)
            else:
                self.client = Client(self.where, timeout="20s")
            self._own_client = True
        if self.kind == "dask":
            self.address = str(self.client.scheduler.address)
            # every worker builds the model now, while this process goes on (not waited for)
            self._on_every_worker(_warm, self._spec_of(self.model, own_spec))
        elif self.kind == "processes":
            self._pool = model_pool(self.model, self.workers)
        self.startup_s = time.perf_counter() - t0
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._own_client and self.client is not None:
            try:
                self.client.close()
            finally:
                if self._cluster is not None:
                    self._cluster.close()
                if self._config is not None:
                    self._config.__exit__(None, None, None)
            self.client = self._cluster = self._config = None
            self._warm = []

    @property
    def n_workers(self) -> int:
        """Workers that run tasks (1 for serial)."""
        if self.kind == "dask" and self.client is not None:
            return max(1, len(self.client.scheduler_info(n_workers=-1)["workers"]))
        return 1 if self.kind == "serial" else self.workers

    def _spec_of(self, model: Model, spec: ModelSpec | None = None) -> Any:
        """The scattered :class:`ModelSpec` future of ``model`` (sent to every worker once, on first use);
        ``spec``: its spec if already made."""
        spec = spec if spec is not None else model_spec(model)
        fut = self._spec_futures.get(spec.sha256)
        if fut is None:
            fut = self._spec_futures[spec.sha256] = self.client.scatter(spec, broadcast=True, hash=False)
        return fut

    def run(self, fn: Callable[[Model, Any], Any], chunks: Sequence[tuple[int, Any]], *,
            key_prefix: str = "shoulder-pin", model: Model | None = None) -> Iterator[tuple[int, Any]]:
        """``(chunk id, fn(model, chunk))`` for every ``(chunk id, chunk)``, as each completes.

        ``model``: another model than the engine's (e.g. a scaled subject's; sent to the workers once).
        ``fn`` must be a module-level function (sent by reference). Stopping the iteration (an exception,
        Ctrl-C) cancels the chunks not yet finished.
        """
        model = self.model if model is None else model
        if self.kind == "serial":
            for cid, chunk in chunks:
                yield cid, fn(model, chunk)
            return
        if self.kind == "processes":
            spec = None if model is self.model else model_spec(model)
            futures = {self._pool.submit(_pool_chunk, (fn, chunk, spec)): cid for cid, chunk in chunks}
            try:
                for fut in futures_as_completed(futures):
                    yield futures[fut], fut.result()
            finally:
                for fut in futures:
                    fut.cancel()
            return
        from distributed import as_completed

        token = hashlib.sha256(f"{time.time_ns()}-{os.getpid()}-{id(self)}".encode()).hexdigest()[:10]
        dfutures = {}
        spec_future = self._spec_of(model)
        for cid, chunk in chunks:
            f = self.client.submit(_dask_chunk, spec_future, fn, chunk, key=f"{key_prefix}-{token}-{cid}",
                                   pure=False, retries=2)
            dfutures[f.key] = (cid, f)
        try:
            for fut, value in as_completed([f for _c, f in dfutures.values()], with_results=True):
                yield dfutures[fut.key][0], value
        finally:
            self.client.cancel([f for _c, f in dfutures.values()])

    def preload(self, fn: Callable[[], Any]) -> None:
        """Run ``fn()`` once on every Dask worker when it has nothing else queued (lowest priority: e.g. an
        import that later tasks need, done while the other workers finish the last chunks); nothing for the
        process pool or serially. Not waited for."""
        if self.kind == "dask" and self.client is not None:
            self._on_every_worker(fn, priority=-1000)

    def _on_every_worker(self, fn: Callable[..., Any], *args: Any, priority: int = 0) -> None:
        """One task ``fn(*args)`` pinned to each Dask worker; the futures are kept (a dropped one is cancelled)."""
        for addr in self.client.scheduler_info(n_workers=-1)["workers"]:
            self._warm.append(self.client.submit(fn, *args, workers=[addr], pure=False, priority=priority,
                                                 key=f"{getattr(fn, '__name__', 'task')}-{addr}-{id(self)}"))

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        """A plain task (no model) on a Dask worker or the pool; a finished stand-in when serial."""
        if self.kind == "dask":
            return self.client.submit(fn, *args, pure=False)
        if self.kind == "processes":
            return self._pool.submit(fn, *args)
        return _Done(fn(*args))


class _Done:
    """The result of a task run at once, with a future's ``result()``."""

    def __init__(self, value: Any):
        self.value = value

    def result(self) -> Any:
        return self.value

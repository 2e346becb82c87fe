"""Studies on Dask (issue 17): a killed worker loses only its chunk, an interrupted build resumes to the same
result, the OLO study on a cluster equals the serial one, an external ``dask scheduler`` + ``dask worker``
(slow) equals the local result, the engine's choice of scheduler, and populations of scaled models.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shoulder_pin.errors import MissingExtraError, OptionError
from shoulder_pin.olo.atlas import build_atlas
from shoulder_pin.olo.engine import Engine, chunk_items, resolve_scheduler
from shoulder_pin.olo.report import olo_report

distributed = pytest.importorskip("distributed")

MUSCLES = ["DLTa", "INFR"]
PLANES, ELEVATIONS, AXIALS, MASSES = [0.0, 30.0], [40.0, 50.0, 60.0], [0.0], [1.0, 2.0]
STEP = 10.0
OPTIONS = {"gh_stability": "kian2019"}


class Stop(Exception):
    pass


def _build(model, out, **kw):
    return build_atlas(model, MUSCLES, PLANES, ELEVATIONS, AXIALS, MASSES, out, step_deg=STEP, **OPTIONS, **kw)


def _arrays(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "atlas.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _assert_same(a: Path, b: Path) -> None:
    A, B = _arrays(a), _arrays(b)
    for k in A:
        assert np.array_equal(A[k], B[k], equal_nan=True), k


@pytest.fixture(scope="module")
def serial(model, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    _build(model, out, chunk_postures=1)
    return out


def test_a_killed_worker_loses_only_its_chunk_and_an_interrupted_build_resumes(model, serial, tmp_path):
    """A LocalCluster of two worker processes: SIGKILL one when the first chunk is in; the scheduler reruns
    what it held on the other (or the restarted) worker, and the atlas equals the serial one. Then a build
    stopped after two chunks resumes from its store to the same atlas."""
    killed: list[int] = []
    with Engine(model, scheduler="local", workers=2) as engine:
        before = set(engine.client.run(os.getpid).values())
        assert len(before) == 2 and os.getpid() not in before

        def kill_one(done, _total):
            if done >= 1 and not killed:
                pid = sorted(before)[0]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        summary = _build(model, tmp_path / "killed", engine=engine, chunk_postures=1, progress=kill_one)
        assert killed and summary["postures_ok"] == 6
        deadline = time.monotonic() + 30
        while len(engine.client.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)  # the nanny restarts the killed worker
        after = set(engine.client.run(os.getpid).values())
    assert killed[0] not in after
    _assert_same(serial, tmp_path / "killed")

    def stop_after_two(done, _total):
        if done >= 2:
            raise Stop

    part = tmp_path / "part"
    with pytest.raises(Stop):
        _build(model, part, chunk_postures=1, progress=stop_after_two)
    assert not (part / "atlas.npz").exists() and len(list((part / "chunks").glob("chunk_*.npz"))) == 2
    summary = _build(model, part, chunk_postures=1, resume=True)
    assert summary["resumed_chunks"] == 2
    _assert_same(serial, part)


def test_olo_study_on_a_cluster_equals_serial(model, tmp_path):
    postures = [model.rhythm_posture(e, 0.0) for e in (30.0, 40.0, 50.0)]
    args = (model, postures, [30, 40, 50], ["SUPR"], [1.0, 2.0])
    ref = olo_report(*args, tmp_path / "serial", step_deg=STEP, plots=False, **OPTIONS)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as c, \
            distributed.Client(c) as client, Engine(model, client=client) as engine:
        got = olo_report(*args, tmp_path / "dask", step_deg=STEP, plots=True, engine=engine, **OPTIONS)
    got.pop("plots"), ref.pop("plots")
    # equal up to round-off: a worker thread's ShoulderData has its own history (the path kernel's muscle
    # schedule), which may change the last bit of a sum; worker processes gave the same bytes (README)
    _assert_close(got, ref, 1e-10)
    assert sorted(p.name for p in (tmp_path / "dask").glob("*.png")) == ["olo_SUPR.png", "olo_overview.png", "polar_SUPR.png"]
    assert (tmp_path / "dask" / "olo_SUPR.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _assert_close(a, b, tol, where="report"):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_close(a[k], b[k], tol, f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_close(x, y, tol, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert abs(a - b) <= tol * max(1.0, abs(b)), (where, a, b)
    else:
        assert a == b, (where, a, b)


def test_scheduler_choice_and_bad_values(monkeypatch):
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    assert resolve_scheduler(None, 1) == "serial"
    assert resolve_scheduler(None, 2) == "local"
    assert resolve_scheduler("127.0.0.1:8786", 2) == "tcp://127.0.0.1:8786"
    assert resolve_scheduler("processes", 2) == "processes"
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:9999")
    assert resolve_scheduler(None, 1) == "tcp://127.0.0.1:9999"
    with pytest.raises(OptionError, match="give an address such as tcp://127.0.0.1:8786"):
        resolve_scheduler("nowhere", 2)
    with pytest.raises(OptionError, match="positive integer"):
        resolve_scheduler(None, 0)
    monkeypatch.setattr("shoulder_pin.olo.engine.dask_available", lambda: False)
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
    assert resolve_scheduler(None, 2) == "processes"  # without Dask the local pool stays
    with pytest.raises(MissingExtraError, match=r"shoulder_pin\[distributed\]"):
        resolve_scheduler("tcp://127.0.0.1:8786", 2)


def test_chunks_are_a_few_seconds_but_several_per_worker():
    assert chunk_items(61, 2, 0.05) == 11  # the paper's study: balance wins (3 tasks a worker)
    assert chunk_items(100000, 4, 0.01) == 300  # a big grid: about 3 s of work a task
    assert chunk_items(3, 8, 10.0) == 1


def test_population_of_scaled_models(model, tmp_path):
    from shoulder_pin import load_model
    from shoulder_pin.population import load_subjects, population_olo, segment_lengths

    f = tmp_path / "subjects.yaml"
    f.write_text("- {name: big, body_mass_kg: 93.17, scale: {thorax: 1.1, clavicle: 1.1, scapula: 1.1, humerus: 1.1, "
                 "ulna: 1.1, radius: 1.1, hand: 1.1}, force_scaling: mass^(2/3)}\n"
                 "- {name: long_arm, segment_lengths_m: {humerus: 0.31}}\n"
                 "- sample: {n: 2, seed: 3, body_mass_kg: [60, 80], scale_sd: 0.04}\n")
    subjects = load_subjects(f)
    assert [s.name for s in subjects] == ["big", "long_arm", "sample000", "sample001"]
    assert load_subjects(f)[2] == subjects[2]  # sampled subjects are reproducible
    with pytest.raises(OptionError, match="unknown keys"):
        bad = tmp_path / "bad.yaml"
        bad.write_text("- {name: x, heigth: 1.8}\n")
        load_subjects(bad)
    summary = population_olo(model, subjects[:1], [40.0, 50.0], ["DLTa"], [1.0], tmp_path / "pop", step_deg=30.0,
                             plots=False, **OPTIONS)
    assert json.loads((tmp_path / "pop" / "big" / "olo.json").read_text())["muscles"]["DLTa"]
    assert (tmp_path / "pop" / "population.csv").read_text().startswith("subject,body_mass_kg,muscle,")
    big = load_model(tmp_path / "pop" / "big" / "model", body_mass=93.17)
    base = segment_lengths(model)
    for body, length in summary["subjects"]["big"]["segment_lengths_m"].items():
        assert length == pytest.approx(1.1 * base[body], rel=1e-12)
    p0, p1 = model.rhythm_posture(60, 30), big.rhythm_posture(60, 30)
    assert np.max(np.abs(p1.q - p0.q)) < 1e-8  # a uniformly scaled shoulder moves the same way
    # lengths scale by 1.1 up to the wrapping's absolute tolerances (~1e-5 relative), except Subscapularis_M,
    # whose two-wrap path (OpenSim's tangent points kept from the first pass) is 0.13 % off at this posture
    ratio = big.muscle_lengths(p1) / (1.1 * model.muscle_lengths(p0))
    two_wrap = model.muscle_index("Subscapularis_M")
    np.testing.assert_allclose(np.delete(ratio, two_wrap), 1.0, rtol=1e-4)
    assert abs(ratio[two_wrap] - 1.0) < 2e-3
    lopt = np.array([[m.optimal_fiber_length, m.tendon_slack_length, m.max_isometric_force] for m in big.muscles])
    lopt0 = np.array([[m.optimal_fiber_length, m.tendon_slack_length, m.max_isometric_force] for m in model.muscles])
    np.testing.assert_allclose(lopt[:, :2], 1.1 * lopt0[:, :2], rtol=1e-4)
    np.testing.assert_allclose(lopt[:, 2], (93.17 / 70.0) ** (2 / 3) * lopt0[:, 2], rtol=1e-12)
    assert big.arm_mass == pytest.approx(model.arm_mass * 93.17 / 70.0, rel=1e-12)
    factor = 0.31 / base["humerus"]
    assert subjects[1].segment_lengths_m == {"humerus": 0.31} and factor > 1


# -- a separately started cluster ------------------------------------------------------------------------

@pytest.mark.slow
def test_atlas_on_a_separately_started_dask_scheduler_and_worker_equals_local(model, serial, tmp_path):
    """``dask scheduler`` and ``dask worker`` as subprocesses on 127.0.0.1, as on a real cluster."""
    dask_cli = Path(sys.executable).with_name("dask")
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen([str(dask_cli), "worker", address, "--nthreads", "1", "--nworkers", "2",
                                       "--host", "127.0.0.1", "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        summary = _build(model, tmp_path / "remote", scheduler=address, chunk_postures=1)
        assert summary["scheduler"] == address and summary["workers"] == 2
        _assert_same(serial, tmp_path / "remote")
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGINT)
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.slow
def test_issue_atlas_check_on_a_local_cluster(tmp_path):
    """The issue's check (benchmarks/atlas_accuracy.py): plane 0–90° × elevation 20–120° × axial −30–30°, 3
    muscles × 3 masses on a LocalCluster equals the serial build; off-grid queries agree with direct OLOs
    within each query's uncertainty_deg + 2°."""
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "atlas_accuracy.py"
    run = subprocess.run([sys.executable, str(script), "--queries", "20", "--out", str(tmp_path)], capture_output=True,
                         text=True, timeout=1800)
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got["local_equals_serial"] is True
    assert got["within_uncertainty_plus_2deg"] >= 0.95 and got["median_deg"] < 3.0


KILLED_PARENT = """
import os, sys, time
import shoulder_pin as sp
from shoulder_pin.olo.engine import Engine
if __name__ == "__main__":
    with Engine(sp.load_model(), scheduler="local", workers=2) as engine:
        pids = sorted(set(engine.client.run(os.getpid).values()))
        nannies = set(engine.client.run(os.getpid, nanny=True).values())
        assert nannies == {os.getpid()}  # a LocalCluster's nannies live in this process
        print(" ".join(map(str, pids)), flush=True)
        time.sleep(120)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux only")
def test_local_cluster_dies_with_its_sigkilled_parent(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(KILLED_PARENT)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert len(pids) == 2 and proc.pid not in pids
    finally:
        proc.kill()
        proc.wait(timeout=30)
    deadline = time.monotonic() + 15
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [p for p in pids if Path(f"/proc/{p}").exists() and "Z" not in Path(f"/proc/{p}/stat").read_text().split()[2]]
    for p in alive:
        os.kill(p, signal.SIGKILL)
    assert not alive, "LocalCluster workers outlived their SIGKILLed parent"


def test_model_spec_carries_the_supplement(model):
    """A worker rebuilds the model from the files' bytes: the supplement (elbow muscles, ligaments) travels too,
    and damaged bytes are refused."""
    import dataclasses

    from shoulder_pin import parallel
    from shoulder_pin.errors import ModelFileError
    from shoulder_pin.olo.engine import model_spec

    spec = model_spec(model)
    assert spec.supplement
    parallel._SPEC_MODELS.pop(spec.sha256, None)  # as in a fresh worker process
    rebuilt = parallel.model_from_spec(spec)
    assert rebuilt is not model and rebuilt.muscle_names == model.muscle_names
    assert [g.name for g in rebuilt.ligaments] == [g.name for g in model.ligaments]
    parallel._SPEC_MODELS.pop(spec.sha256, None)
    with pytest.raises(ModelFileError, match="SHA-256"):
        parallel.model_from_spec(dataclasses.replace(spec, supplement=spec.supplement + b"\n# changed"))
    parallel.register_model(spec.sha256, model)

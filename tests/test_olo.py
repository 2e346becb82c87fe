"""Optimal load orientation: sweeps equal cold solves, load frame, training (V7), resumable studies."""

from __future__ import annotations

import numpy as np
import pytest

from shoulder_pin.olo.report import olo_report
from shoulder_pin.olo.study import StudyError, run_olo_study
from shoulder_pin.olo.sweeps import load_frame, optimal_load_orientation, orientation_sweep, training_comparison
from shoulder_pin.statics import solve
from shoulder_pin.statics.loads import PointForce

#: sweep solves warm-started with eps_abs = 1e-9 against cold solves of the same QP (strictly convex)
SWEEP_TOL = 1e-6


@pytest.fixture(scope="module")
def posture(model):
    return model.rhythm_posture(50, 0)


def test_load_frame_is_orthonormal_and_right_handed(model, posture):
    sw = orientation_sweep(model, posture, 2.0, step_deg=90)
    elbow, u, e_ref = load_frame(model, posture)
    np.testing.assert_allclose(sw.directions @ u, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(sw.directions, axis=1), 1.0)
    np.testing.assert_allclose(sw.directions[0], e_ref)
    np.testing.assert_allclose(sw.directions[1], np.cross(u, e_ref), atol=1e-12)  # φ = 90°
    np.testing.assert_allclose(elbow, model.landmark(posture, "centelbow"))


def test_sweep_equals_independent_cold_solves(model, posture):
    sw = orientation_sweep(model, posture, 3.0, step_deg=45)
    local = model.landmark_location("centelbow")[1]
    g = np.linalg.norm(model.gravity)
    for k, d in enumerate(sw.directions):
        cold = solve(model, posture, [PointForce(("humerus", local), 3.0 * g * d)])
        assert cold.status == sw.status[k] == "optimal"
        np.testing.assert_allclose(sw.activations[k], cold.activations, atol=SWEEP_TOL)
    assert sw.max_residual < 1e-6


def test_olo_of_a_sweep_is_inside_its_region(model, posture):
    sw = orientation_sweep(model, posture, 3.0, step_deg=2)
    res = optimal_load_orientation(sw, "DLTa", model)
    assert res.valid and res.olo_deg is not None
    start, end = res.regions[0]
    span = (end - start) % 360
    assert (res.olo_deg - start) % 360 <= span + 1e-9
    group = optimal_load_orientation(sw, "SUPR", model)  # a group alias works too
    assert group.max_activation > 0.02


def test_v7_olo_loading_beats_weight_lifting(model):
    trajectory = [model.rhythm_posture(e, 0) for e in (20, 50, 80)]
    comp = training_comparison(model, trajectory, 3.0, step_deg=5)
    v = comp.valid
    assert v.sum() >= 15
    assert np.all(comp.olo[v] >= comp.weight_lifting[v] - 1e-6), \
        [(n, w, o) for n, w, o, ok in zip(comp.muscles, comp.weight_lifting, comp.olo, v) if ok and o < w]
    inc = comp.increase_pct[v & np.isfinite(comp.increase_pct)]
    assert inc.mean() > 50.0, inc.mean()


def test_study_resumes_after_interruption(model, tmp_path):
    postures = [model.rhythm_posture(e, 0) for e in (30, 40, 50)]
    kwargs = dict(step_deg=30, plots=False)
    full = tmp_path / "full"
    olo_report(model, postures, [30, 40, 50], ["DLTa"], [1.0, 2.0], full, **kwargs)

    class Stop(Exception):
        pass

    def stop_after_two(k):
        if k == 2:
            raise Stop

    part = tmp_path / "part"
    with pytest.raises(Stop):
        olo_report(model, postures, [30, 40, 50], ["DLTa"], [1.0, 2.0], part, progress=stop_after_two, **kwargs)
    assert len(list((part / "checkpoints").glob("posture_*.npz"))) == 2
    report = olo_report(model, postures, [30, 40, 50], ["DLTa"], [1.0, 2.0], part, resume=True, **kwargs)
    assert report["resumed_postures"] == 2
    a, b = (d / "olo.json" for d in (full, part))
    full_json, part_json = a.read_text(), b.read_text().replace('"resumed_postures": 2', '"resumed_postures": 0')
    assert full_json == part_json
    assert (full / "olo_table.csv").read_text() == (part / "olo_table.csv").read_text()


def test_many_muscles_get_the_overview_page_and_their_own_plots_on_request(model, tmp_path):
    """plots="auto": above AUTO_PLOT_MUSCLES muscles one overview PNG (their mean OLO and max activation as heat
    maps), the per-muscle PNGs with plots="all", later from the checkpoints (no QP recomputed)."""
    from PIL import Image

    from shoulder_pin.olo.report import AUTO_PLOT_MUSCLES

    postures = [model.rhythm_posture(e, 0) for e in (30, 60)]
    muscles = list(model.muscle_names[: AUTO_PLOT_MUSCLES + 1])
    report = olo_report(model, postures, [30, 60], muscles, [1.0], tmp_path, step_deg=30, plots="auto")
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["olo_overview.png"]
    assert "skipped" in report["plots"] and "--all-plots" in report["plots"]
    with Image.open(tmp_path / "olo_overview.png") as png:
        assert png.size[0] > 800 and png.size[1] > 300
    again = olo_report(model, postures, [30, 60], muscles, [1.0], tmp_path, step_deg=30, resume=True, plots="all")
    assert again["resumed_postures"] == 2
    assert len(list(tmp_path.glob("*.png"))) == 1 + 2 * len(muscles)


def test_resume_refuses_another_study(model, tmp_path):
    postures = [model.rhythm_posture(e, 0) for e in (30, 40)]
    run_olo_study(model, postures, [1.0], step_deg=90, out_dir=tmp_path)
    with pytest.raises(StudyError, match="another study"):
        run_olo_study(model, postures, [2.0], step_deg=90, out_dir=tmp_path, resume=True)


def test_study_with_workers_equals_serial(model, tmp_path):
    postures = [model.rhythm_posture(e, 0) for e in (30, 45, 60)]
    serial = run_olo_study(model, postures, [1.0, 2.0], step_deg=30)
    parallel = run_olo_study(model, postures, [1.0, 2.0], step_deg=30, workers=2, out_dir=tmp_path)
    # separate processes can round differently (e.g. BLAS summation order), and a warm-started chain
    # then converges to a slightly different point within the solver tolerance: SWEEP_TOL as above
    np.testing.assert_allclose(parallel.activations, serial.activations, rtol=0, atol=SWEEP_TOL)
    assert len(list((tmp_path / "checkpoints").glob("posture_*.npz"))) == 3

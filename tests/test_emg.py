"""EMG comparison (paper 002's validation): regression per muscle on synthetic tables, errors, CLI, plot."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys

import numpy as np
import pytest
from scipy import stats

from shoulder_pin.emg import EMGDataError, MissingExtraError, add_cli, compare_emg
from shoulder_pin.errors import ShoulderPinError, UnknownNameError

ANGLES = np.arange(0.0, 121.0, 10.0)
MUSCLES = ("DeltoideusScapula_M", "Supraspinatus_A", "Supraspinatus_P", "TeresMinor", "Infraspinatus_S")


def _curves(angles: np.ndarray) -> dict[str, np.ndarray]:
    """Smooth, distinct activation curves in [0, 1]."""
    t = angles / 120.0
    return {
        "DeltoideusScapula_M": 0.1 + 0.6 * np.sin(np.pi * t * 0.9),
        "Supraspinatus_A": 0.3 + 0.2 * t**2,
        "Supraspinatus_P": 0.05 + 0.4 * t,
        "TeresMinor": 0.2 * np.exp(-3 * t) + 0.1 * t**3,
        "Infraspinatus_S": 0.5 - 0.3 * t + 0.2 * t**2,
    }


F_MAX = {"DeltoideusScapula_M": 1100.0, "Supraspinatus_A": 300.0, "Supraspinatus_P": 200.0,
         "TeresMinor": 350.0, "Infraspinatus_S": 600.0}


def _write(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def _prediction(tmp_path, angles=ANGLES, status=None, name="sweep.csv"):
    """A sweep-like table: elevation_deg, status, a_<m>, F_<m> (F = a F_max) for MUSCLES."""
    a = _curves(angles)
    header = ["elevation_deg", "status"] + [f"a_{m}" for m in MUSCLES] + [f"F_{m}" for m in MUSCLES]
    rows = []
    for k, e in enumerate(angles):
        s = "optimal" if status is None else status[k]
        rows.append([repr(float(e)), s] + [repr(float(a[m][k])) for m in MUSCLES]
                    + [repr(float(a[m][k] * F_MAX[m])) for m in MUSCLES])
    return _write(tmp_path / name, header, rows)


def _emg(tmp_path, angles, columns: dict[str, np.ndarray], name="emg.csv"):
    header = ["elevation_deg", *columns]
    rows = [[repr(float(e))] + [repr(float(v[k])) for v in columns.values()] for k, e in enumerate(angles)]
    return _write(tmp_path / name, header, rows)


# -- exact linear transforms -------------------------------------------------------------------------------

def test_exact_linear_transform_gives_slope_intercept_and_r_1(tmp_path, model):
    """EMG = α·prediction + β ⇒ prediction = (1/α)·EMG − β/α exactly, r = 1."""
    a = _curves(ANGLES)
    supr = 0.5 * (a["Supraspinatus_A"] + a["Supraspinatus_P"])  # SUPR = the mean of its two bundles
    transforms = {"DLTa": (2.5, 0.1, a["DeltoideusScapula_M"]), "SUPR": (40.0, -3.0, supr),
                  "TeresMinor": (0.7, 0.02, a["TeresMinor"])}
    emg = _emg(tmp_path, ANGLES, {m: al * y + be for m, (al, be, y) in transforms.items()})
    out = compare_emg(_prediction(tmp_path), emg, model=model)
    assert out["quantity"] == "activation" and list(out["muscles"]) == list(transforms)
    for m, (al, be, _y) in transforms.items():
        r = out["muscles"][m]
        assert r["n"] == ANGLES.size
        assert r["slope"] == pytest.approx(1 / al, rel=1e-10), m
        assert r["intercept"] == pytest.approx(-be / al, rel=1e-9, abs=1e-12), m
        assert r["r"] == pytest.approx(1.0, abs=1e-12), m
        assert r["p"] < 1e-12, m
    assert sorted(out["muscles"]["SUPR"]["columns"]) == ["a_Supraspinatus_A", "a_Supraspinatus_P"]
    assert out["muscles"]["SUPR"]["combine"] == "mean"
    assert out["plot"] is None


def test_force_quantity_sums_a_group(tmp_path, model):
    a = _curves(ANGLES)
    supr_force = a["Supraspinatus_A"] * F_MAX["Supraspinatus_A"] + a["Supraspinatus_P"] * F_MAX["Supraspinatus_P"]
    emg = _emg(tmp_path, ANGLES, {"SUPR": 0.01 * supr_force + 1.0, "DeltoideusScapula_M":
                                  -0.002 * a["DeltoideusScapula_M"] * F_MAX["DeltoideusScapula_M"] + 5.0})
    out = compare_emg(_prediction(tmp_path), emg, quantity="force", model=model)
    s = out["muscles"]["SUPR"]
    assert s["combine"] == "sum" and s["slope"] == pytest.approx(100.0, rel=1e-10)
    assert s["intercept"] == pytest.approx(-100.0, rel=1e-9) and s["r"] == pytest.approx(1.0, abs=1e-12)
    d = out["muscles"]["DeltoideusScapula_M"]
    assert d["slope"] == pytest.approx(-500.0, rel=1e-10) and d["r"] == pytest.approx(-1.0, abs=1e-12)


def test_emg_angles_between_the_predicted_ones_are_interpolated(tmp_path, model):
    """Prediction every 10°, EMG at 5°, 15°, … and in unsorted order: linear interpolation of the sweep."""
    emg_angles = np.array([35.0, 5.0, 15.0, 25.0, 118.0, 60.0, 0.0, 120.0])
    a = _curves(ANGLES)
    interp = np.interp(emg_angles, ANGLES, a["TeresMinor"])
    emg = _emg(tmp_path, emg_angles, {"TMN": 3.0 * interp - 0.5})
    r = compare_emg(_prediction(tmp_path), emg, model=model)["muscles"]["TMN"]
    assert r["n"] == emg_angles.size
    assert r["elevation_deg"] == sorted(emg_angles.tolist())
    np.testing.assert_allclose(r["prediction"], np.interp(np.sort(emg_angles), ANGLES, a["TeresMinor"]), rtol=1e-14)
    assert r["slope"] == pytest.approx(1 / 3, rel=1e-10) and r["intercept"] == pytest.approx(0.5 / 3, rel=1e-9)
    assert r["r"] == pytest.approx(1.0, abs=1e-12)


# -- noise --------------------------------------------------------------------------------------------------

def test_noisy_emg_gives_r_in_the_expected_range(tmp_path, model):
    """EMG = pred + N(0, σ²): the population correlation is ρ = s_p / √(s_p² + σ²); Fisher's z,
    atanh(r) ~ N(atanh ρ, 1/(n − 3)), puts r within 4 standard errors of ρ. Slope, intercept and p are
    checked against numpy's least squares and the t distribution, t = r √((n − 2)/(1 − r²))."""
    angles = np.arange(0.0, 150.5, 2.0)
    n = angles.size
    pred = _prediction(tmp_path, angles)
    rng = np.random.default_rng(20240607)
    y = _curves(angles)["DeltoideusScapula_M"]
    for sigma in (0.05, 0.2, 0.6):
        x = y + rng.normal(0.0, sigma, n)
        emg = _emg(tmp_path, angles, {"DLTa": x}, name=f"emg_{sigma}.csv")
        res = compare_emg(pred, emg, model=model)["muscles"]["DLTa"]
        rho = y.std() / math.sqrt(y.var() + sigma**2)
        assert abs(math.atanh(res["r"]) - math.atanh(rho)) <= 4 / math.sqrt(n - 3), (sigma, res["r"], rho)
        slope, intercept = np.polyfit(x, y, 1)
        assert res["slope"] == pytest.approx(slope, rel=1e-9) and res["intercept"] == pytest.approx(intercept, rel=1e-9)
        assert res["r"] == pytest.approx(np.corrcoef(x, y)[0, 1], rel=1e-12)
        t = res["r"] * math.sqrt((n - 2) / (1 - res["r"] ** 2))
        assert res["p"] == pytest.approx(2 * stats.t.sf(abs(t), n - 2), rel=1e-6, abs=1e-300)
    # with noise far above the signal, no significant correlation is expected for pure noise
    x = rng.normal(0.0, 1.0, n)
    emg = _emg(tmp_path, angles, {"DLTa": x}, name="emg_noise.csv")
    res = compare_emg(pred, emg, model=model)["muscles"]["DLTa"]
    assert abs(res["r"]) <= 4 / math.sqrt(n - 3) and res["p"] > 1e-4


# -- errors ---------------------------------------------------------------------------------------------------

def test_emg_angle_outside_the_predicted_range_is_refused(tmp_path, model):
    emg = _emg(tmp_path, np.array([10.0, 50.0, 130.0]), {"DLTa": np.array([1.0, 2.0, 3.0])})
    with pytest.raises(EMGDataError, match=r"130.*outside the predicted range \[0, 120\]"):
        compare_emg(_prediction(tmp_path), emg, model=model)


def test_unknown_muscle_lists_valid_names(tmp_path, model):
    emg = _emg(tmp_path, ANGLES, {"DLTq": ANGLES})
    with pytest.raises(UnknownNameError, match="DLTq") as info:
        compare_emg(_prediction(tmp_path), emg, model=model)
    assert "DLTa" in str(info.value) and "DeltoideusScapula_M" in str(info.value)
    assert isinstance(info.value, ShoulderPinError)


def test_muscle_absent_from_the_prediction(tmp_path, model):
    emg = _emg(tmp_path, ANGLES, {"TMJ": ANGLES})
    with pytest.raises(EMGDataError, match="a_TeresMajor"):
        compare_emg(_prediction(tmp_path), emg, model=model)


def test_fewer_than_three_angles(tmp_path, model):
    emg = _emg(tmp_path, np.array([10.0, 20.0]), {"DLTa": np.array([1.0, 2.0])})
    with pytest.raises(EMGDataError, match="at least 3"):
        compare_emg(_prediction(tmp_path), emg, model=model)


def test_non_numeric_cells(tmp_path, model):
    pred = _prediction(tmp_path)
    emg = _write(tmp_path / "bad.csv", ["elevation_deg", "DLTa"], [["0", "1"], ["10", "abc"], ["20", "3"]])
    with pytest.raises(EMGDataError, match=r"row 3, column 'DLTa': 'abc' is not a number"):
        compare_emg(pred, emg, model=model)
    emg = _write(tmp_path / "empty_cell.csv", ["elevation_deg", "DLTa"], [["0", "1"], ["10", ""], ["20", "3"]])
    with pytest.raises(EMGDataError, match="row 3"):
        compare_emg(pred, emg, model=model)
    emg = _write(tmp_path / "nan.csv", ["elevation_deg", "DLTa"], [["0", "1"], ["nan", "2"], ["20", "3"]])
    with pytest.raises(EMGDataError, match="not a finite number"):
        compare_emg(pred, emg, model=model)
    # a non-numeric cell in a prediction column that is used
    rows = list(csv.reader(open(pred)))
    col = rows[0].index("a_DeltoideusScapula_M")
    rows[4][col] = "x"
    bad_pred = _write(tmp_path / "bad_pred.csv", rows[0], rows[1:])
    good_emg = _emg(tmp_path, ANGLES, {"DLTa": ANGLES})
    with pytest.raises(EMGDataError, match=r"bad_pred.csv: row 5, column 'a_DeltoideusScapula_M'"):
        compare_emg(bad_pred, good_emg, model=model)


def test_malformed_tables(tmp_path, model):
    pred = _prediction(tmp_path)
    with pytest.raises(EMGDataError, match="no 'elevation_deg' column"):
        compare_emg(pred, _write(tmp_path / "e1.csv", ["angle", "DLTa"], [["0", "1"]]), model=model)
    with pytest.raises(EMGDataError, match="more than once"):
        compare_emg(pred, _write(tmp_path / "e2.csv", ["elevation_deg", "DLTa"],
                                 [["0", "1"], ["10", "2"], ["10", "3"], ["20", "4"]]), model=model)
    with pytest.raises(EMGDataError, match="cannot read"):
        compare_emg(pred, tmp_path / "missing.csv", model=model)
    with pytest.raises(EMGDataError, match="row 2 has 3 cells"):
        compare_emg(pred, _write(tmp_path / "e3.csv", ["elevation_deg", "DLTa"], [["0", "1", "2"]]), model=model)
    with pytest.raises(UnknownNameError, match="quantity"):
        compare_emg(pred, _emg(tmp_path, ANGLES, {"DLTa": ANGLES}), quantity="torque", model=model)


def test_non_optimal_sweep_rows_are_not_used(tmp_path, model):
    """A sweep row whose status is not "optimal" holds no solution: it is left out, and an EMG angle
    that would be interpolated across it is refused."""
    status = ["optimal"] * ANGLES.size
    status[6] = "infeasible"  # 60°
    rows_pred = _prediction(tmp_path, status=status)
    rows = list(csv.reader(open(rows_pred)))
    rows[7][2] = "nan"  # the infeasible row's values need not even be numbers
    pred = _write(tmp_path / "sweep_gap.csv", rows[0], rows[1:])
    ok_angles = np.array([0.0, 20.0, 40.0, 50.0, 70.0, 90.0])
    y = np.interp(ok_angles, ANGLES, _curves(ANGLES)["DeltoideusScapula_M"])
    r = compare_emg(pred, _emg(tmp_path, ok_angles, {"DLTa": 2 * y}), model=model)["muscles"]["DLTa"]
    assert r["slope"] == pytest.approx(0.5, rel=1e-10)
    with pytest.raises(EMGDataError, match=r"\[55.0\].*\[60.0\]"):
        compare_emg(pred, _emg(tmp_path, np.array([0.0, 20.0, 55.0]), {"DLTa": np.ones(3) * [1, 2, 3]},
                               name="gap.csv"), model=model)


def test_constant_emg_reports_no_regression(tmp_path, model):
    out = compare_emg(_prediction(tmp_path), _emg(tmp_path, ANGLES, {"DLTa": np.full(ANGLES.size, 0.3),
                                                                      "TMN": ANGLES}), model=model)
    r = out["muscles"]["DLTa"]
    assert math.isnan(r["slope"]) and math.isnan(r["r"]) and "constant" in r["note"]
    assert out["muscles"]["TMN"]["n"] == ANGLES.size and not math.isnan(out["muscles"]["TMN"]["r"])


# -- plot and CLI ---------------------------------------------------------------------------------------------

def test_png_is_written(tmp_path, model):
    a = _curves(ANGLES)
    emg = _emg(tmp_path, ANGLES, {"DLTa": 2 * a["DeltoideusScapula_M"], "SUPR": a["Supraspinatus_A"],
                                  "TMN": a["TeresMinor"] + 0.1, "INFRs": np.full(ANGLES.size, 1.0)})
    png = tmp_path / "plots" / "emg.png"
    out = compare_emg(_prediction(tmp_path), emg, out_png=png, model=model)
    assert out["plot"] == str(png)
    data = png.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 5000
    assert not [p for p in png.parent.iterdir() if p.name != "emg.png"]  # no temporary file left


def test_missing_matplotlib_names_the_extra(tmp_path, model, monkeypatch):
    for name in ("matplotlib.figure", "matplotlib.backends.backend_agg"):
        monkeypatch.setitem(sys.modules, name, None)  # import now raises ImportError
    emg = _emg(tmp_path, ANGLES, {"DLTa": ANGLES})
    with pytest.raises(MissingExtraError, match=r"pip install shoulder_pin\[plots\]"):
        compare_emg(_prediction(tmp_path), emg, out_png=tmp_path / "x.png", model=model)


def _run_cli(argv):
    parser = argparse.ArgumentParser(prog="shoulder-pin")
    sub = parser.add_subparsers(dest="command", required=True)
    add_cli(sub)
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_table_json_plot_and_errors(tmp_path, capsys):
    a = _curves(ANGLES)
    pred = _prediction(tmp_path)
    emg = _emg(tmp_path, ANGLES, {"DLTa": 2 * a["DeltoideusScapula_M"] + 1, "SUPR": np.sin(ANGLES / 50)})
    assert _run_cli(["compare-emg", str(pred), str(emg)]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("DLTa"))
    n, slope, intercept, r = line.split()[1:5]
    assert int(n) == ANGLES.size and float(slope) == pytest.approx(0.5) and float(intercept) == pytest.approx(-0.5)
    assert float(r) == pytest.approx(1.0)
    assert "SUPR" in out and "slope" in out and "intercept" in out

    png = tmp_path / "cli.png"
    assert _run_cli(["compare-emg", str(pred), str(emg), "--quantity", "force", "--plot", str(png), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert js["quantity"] == "force" and set(js["muscles"]) == {"DLTa", "SUPR"} and js["plot"] == str(png)
    assert js["muscles"]["DLTa"]["slope"] == pytest.approx(0.5 * F_MAX["DeltoideusScapula_M"], rel=1e-10)
    assert png.stat().st_size > 0

    flat = _emg(tmp_path, ANGLES, {"DLTa": np.ones(ANGLES.size)}, name="flat.csv")
    assert _run_cli(["compare-emg", str(pred), str(flat), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["muscles"]["DLTa"]["r"] is None  # NaN → null, valid JSON

    bad = _emg(tmp_path, np.array([0.0, 50.0, 200.0]), {"DLTa": np.ones(3)}, name="bad.csv")
    assert _run_cli(["compare-emg", str(pred), str(bad)]) == 1
    captured = capsys.readouterr()
    assert "compare-emg: error:" in captured.err and "200.0" in captured.err and captured.out == ""

"""The command line: JSON contracts and exit codes."""

from __future__ import annotations

import json

from shoulder_pin.cli import main


def test_info_json_lists_33_muscles(capsys):
    assert main(["info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["n_muscles"] == 33 and len(info["muscles"]) == 33
    assert 4.5 <= info["arm_mass_pct_body_mass"] <= 5.5
    assert {o["type"] for o in info["obstacles"]} == {"sphere", "cylinder", "ellipsoid"}


def test_info_table(capsys):
    assert main(["info"]) == 0
    assert "DeltoideusScapula_M" in capsys.readouterr().out


def test_posture_json(capsys):
    assert main(["posture", "--elevation", "90", "--plane", "30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["isb_deg"]["humerus"][1] + 90) < 1e-9
    assert set(out["landmarks_m"]) >= {"ts", "ai", "aa", "centelbow"}
    assert max(abs(v) for v in out["contact_residual_m"].values()) < 1e-4


def test_bad_input_exit_1(capsys):
    assert main(["posture", "--elevation", "nan"]) == 1
    assert "finite" in capsys.readouterr().err
    assert main(["info", "--model", "/nonexistent"]) == 1

"""The runnable examples run (short versions)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_control_loop_example(capsys):
    assert _load("control_loop").main(["--rate", "100", "--ticks", "5"]) == 0
    out = capsys.readouterr().out
    assert "5 ticks at 100 Hz" in out and "missed deadlines" in out and "'optimal': 5" in out

"""Compare predicted muscle activations (or forces) with a user's EMG, as paper 002 validates its model.

Paper 002 (Numerical analysis of cooperative abduction muscle force) recorded integrated EMG every 10°
of scapular-plane abduction and ran, per muscle, a simple linear regression between the computed muscle
force and the EMG, calling it significant for p < .05. :func:`compare_emg` does the same for a sweep
written by ``shoulder-pin sweep`` and an EMG table of the user's:

* prediction CSV: a column ``elevation_deg`` and, per muscle, ``a_<muscle>`` (activation) and
  ``F_<muscle>`` (force [N]); other columns (``status``, …) are ignored;
* EMG CSV: a column ``elevation_deg`` and one column per muscle, named by its source name
  (``DeltoideusScapula_M``) or a Garner & Pandy alias (``DLTa``, ``SUPR``, …). An alias that stands for
  several bundles compares with the group: the mean of their activations, or the sum of their forces.

The prediction is interpolated linearly onto the EMG's angles (both tables sorted by angle; EMG angles
outside the predicted range are refused, not extrapolated). Per muscle, ``scipy.stats.linregress`` fits
**prediction = slope · EMG + intercept** (x = the EMG, y = the prediction) and reports Pearson's r and the
two-sided p-value of the slope (H0: slope = 0), with n the number of angles. Where the EMG is constant
the regression is undefined: slope, intercept, r and p are NaN and ``note`` says why.

Errors are :class:`EMGDataError` (a :class:`~shoulder_pin.errors.ShoulderPinError`) for unreadable or
inconsistent tables, and :class:`~shoulder_pin.errors.UnknownNameError` for a column that names no
muscle of the model (the message lists the valid names).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shoulder_pin.errors import EMGDataError, MissingExtraError, ShoulderPinError, UnknownNameError
from shoulder_pin.fileio import atomic_target

__all__ = ["QUANTITIES", "EMGDataError", "MissingExtraError", "add_cli", "compare_emg", "read_table"]

QUANTITIES = ("activation", "force")
_PREFIX = {"activation": "a_", "force": "F_"}
_ANGLE = "elevation_deg"
_MIN_ANGLES = 3
_ANGLE_TOL = 1e-9  # [deg] an EMG angle this close to the end of the predicted range counts as inside


@dataclass(frozen=True)
class Table:
    """A numeric CSV table: the angle column and the other columns by name (rows sorted by angle).

    ``dropped_angles``: angles of rows left out because their ``status`` was not "optimal".
    """

    path: str
    angles: np.ndarray
    columns: dict[str, np.ndarray]
    dropped_angles: np.ndarray


def _number(text: str, path: str, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise EMGDataError(f"{path}: row {row}, column {column!r}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise EMGDataError(f"{path}: row {row}, column {column!r}: {text!r} is not a finite number")
    return value


def read_table(path: str | Path, columns: list[str] | None = None, *, optimal_only: bool = False) -> Table:
    """Read a CSV with a header row and an ``elevation_deg`` column.

    Only the angle column and ``columns`` (all other columns when None) are parsed as numbers; each
    cell of those must be a finite number. Rows are sorted by angle; repeated angles are refused.
    With ``optimal_only`` and a ``status`` column (a sweep), rows whose status is not "optimal" are left
    out (their values are not solutions) and their angles reported in ``dropped_angles``.
    """
    name = str(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = [r for r in csv.reader(fh) if r and any(cell.strip() for cell in r)]
    except OSError as exc:
        raise EMGDataError(f"cannot read {name}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise EMGDataError(f"{name} is not a UTF-8 text CSV file ({exc.reason})") from None
    if not rows:
        raise EMGDataError(f"{name} is empty; expected a header row with {_ANGLE!r} and data rows")
    header = [h.strip() for h in rows[0]]
    if _ANGLE not in header:
        raise EMGDataError(f"{name}: no {_ANGLE!r} column; the header is {header}")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise EMGDataError(f"{name}: repeated column name(s) {dup}")
    wanted = [h for h in header if h != _ANGLE] if columns is None else list(columns)
    index = {h: i for i, h in enumerate(header)}
    missing = [c for c in wanted if c not in index]
    if missing:
        raise EMGDataError(f"{name}: missing column(s) {missing}")
    data: dict[str, list[float]] = {c: [] for c in [_ANGLE, *wanted]}
    dropped: list[float] = []
    status = index.get("status") if optimal_only else None
    for k, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise EMGDataError(f"{name}: row {k} has {len(row)} cells, the header has {len(header)}")
        if status is not None and row[status].strip() != "optimal":
            dropped.append(_number(row[index[_ANGLE]].strip(), name, k, _ANGLE))
            continue
        for c in data:
            data[c].append(_number(row[index[c]].strip(), name, k, c))
    if not data[_ANGLE]:
        why = f" ({len(dropped)} row(s) whose status is not 'optimal' left out)" if dropped else ""
        raise EMGDataError(f"{name}: no data rows below the header{why}")
    angles = np.array(data[_ANGLE])
    order = np.argsort(angles, kind="stable")
    angles = angles[order]
    repeated = np.unique(angles[1:][np.diff(angles) == 0])
    if repeated.size:
        raise EMGDataError(f"{name}: angle(s) {repeated.tolist()} appear more than once in {_ANGLE!r}")
    return Table(name, angles, {c: np.array(v)[order] for c, v in data.items() if c != _ANGLE},
                 np.array(sorted(dropped)))


def _load_model(model: Any):  # noqa: ANN202 - a ShoulderModel
    if model is not None:
        return model
    from shoulder_pin.shoulder import load_model

    return load_model()


def _prediction_series(model: Any, muscle: str, quantity: str, header: list[str], path: str) -> tuple[list[str], str]:
    """The prediction columns a muscle name stands for, and how to combine them ("mean"/"sum"/"one")."""
    prefix = _PREFIX[quantity]
    if prefix + muscle in header:  # the prediction has this exact name (e.g. an alias column)
        return [prefix + muscle], "one"
    try:
        group = model.muscle_group(muscle)
    except UnknownNameError as exc:
        raise UnknownNameError("muscle (EMG column)", muscle, exc.valid) from None
    cols = [prefix + model.muscle_names[i] for i in group]
    absent = [c for c in cols if c not in header]
    if absent:
        raise EMGDataError(f"{path}: no prediction column(s) {absent} for EMG muscle {muscle!r} "
                           f"(quantity {quantity!r} reads columns {prefix}<muscle>)")
    if len(cols) == 1:
        return cols, "one"
    return cols, "mean" if quantity == "activation" else "sum"


def compare_emg(prediction_csv: str | Path, emg_csv: str | Path, *, quantity: str = "activation",
                out_png: str | Path | None = None, model: Any = None) -> dict[str, Any]:
    """Regress the predicted activation (or force) against EMG, per muscle (see the module docstring).

    Args:
        prediction_csv: a sweep table (``elevation_deg``, ``a_<muscle>``, ``F_<muscle>``, …).
        emg_csv: ``elevation_deg`` and one column per muscle (source names or aliases).
        quantity: "activation" (``a_`` columns) or "force" (``F_`` columns, N).
        out_png: if given, write a plot there (needs matplotlib: ``pip install shoulder_pin[plots]``).
        model: the model whose names resolve the EMG columns (default: the packaged model).

    Returns:
        ``{"quantity", "regression": "prediction = slope * emg + intercept", "muscles": {name: {"n",
        "slope", "intercept", "r", "p", "columns", "combine", "elevation_deg", "emg", "prediction",
        "note"}}, "plot"}`` with the muscles in the EMG table's column order.

    Raises:
        EMGDataError: unreadable/non-numeric tables, EMG angles outside the predicted range, fewer than
            3 angles, a muscle missing from the prediction.
        UnknownNameError: an EMG column that is no muscle or alias of the model.
        MissingExtraError: ``out_png`` given but matplotlib is not installed.
    """
    from scipy import stats

    if quantity not in QUANTITIES:
        raise UnknownNameError("quantity", quantity, QUANTITIES)
    model = _load_model(model)
    emg = read_table(emg_csv)
    if not emg.columns:
        raise EMGDataError(f"{emg.path}: no muscle columns besides {_ANGLE!r}")
    if emg.angles.size < _MIN_ANGLES:
        raise EMGDataError(f"{emg.path}: {emg.angles.size} angle(s); a regression needs at least {_MIN_ANGLES}")
    header = _header(prediction_csv)
    plan = {m: _prediction_series(model, m, quantity, header, str(prediction_csv)) for m in emg.columns}
    needed = sorted({c for cols, _ in plan.values() for c in cols})
    pred = read_table(prediction_csv, needed, optimal_only=True)
    if pred.angles.size < 2:
        raise EMGDataError(f"{pred.path}: {pred.angles.size} predicted angle(s) with status 'optimal'; "
                           "interpolation needs at least 2")
    lo, hi = pred.angles[0], pred.angles[-1]
    outside = emg.angles[(emg.angles < lo - _ANGLE_TOL) | (emg.angles > hi + _ANGLE_TOL)]
    if outside.size:
        raise EMGDataError(f"{emg.path}: EMG angle(s) {outside.tolist()} deg lie outside the predicted range "
                           f"[{lo:g}, {hi:g}] deg of {pred.path}; predict those angles too or drop them")
    x_angles = np.clip(emg.angles, lo, hi)
    if pred.dropped_angles.size:  # no interpolation across a pose the sweep could not solve
        k = np.clip(np.searchsorted(pred.angles, x_angles, side="right"), 1, pred.angles.size - 1)
        left, right = pred.angles[k - 1], pred.angles[k]
        gap = [float(x) for x, a, b in zip(x_angles, left, right)
               if np.any((pred.dropped_angles > a) & (pred.dropped_angles < b)) and x not in (a, b)]
        if gap:
            raise EMGDataError(f"{emg.path}: EMG angle(s) {gap} deg would be interpolated across pose(s) "
                               f"{pred.dropped_angles.tolist()} deg that {pred.path} could not solve (status not "
                               "'optimal')")
    results: dict[str, dict[str, Any]] = {}
    for muscle, (cols, combine) in plan.items():
        series = np.array([np.interp(x_angles, pred.angles, pred.columns[c]) for c in cols])
        y = series.mean(axis=0) if combine == "mean" else series.sum(axis=0)
        x = emg.columns[muscle]
        entry: dict[str, Any] = {"n": int(x.size), "columns": cols, "combine": combine,
                                 "elevation_deg": emg.angles.tolist(), "emg": x.tolist(), "prediction": y.tolist(),
                                 "note": ""}
        if np.ptp(x) == 0.0:
            entry.update(slope=math.nan, intercept=math.nan, r=math.nan, p=math.nan,
                         note="EMG is constant over the angles: no regression")
        else:
            fit = stats.linregress(x, y)
            entry.update(slope=float(fit.slope), intercept=float(fit.intercept), r=float(fit.rvalue),
                         p=float(fit.pvalue))
            if np.ptp(y) == 0.0:
                entry["note"] = "prediction is constant over the angles"
        results[muscle] = entry
    out: dict[str, Any] = {"quantity": quantity, "regression": "prediction = slope * emg + intercept",
                           "prediction_csv": str(prediction_csv), "emg_csv": str(emg_csv), "muscles": results,
                           "plot": None}
    if out_png is not None:
        out["plot"] = str(_plot(results, quantity, Path(out_png)))
    return out


def _header(path: str | Path) -> list[str]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            for row in csv.reader(fh):
                if row and any(cell.strip() for cell in row):
                    return [h.strip() for h in row]
    except OSError as exc:
        raise EMGDataError(f"cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise EMGDataError(f"{path} is not a UTF-8 text CSV file ({exc.reason})") from None
    raise EMGDataError(f"{path} is empty; expected a header row with {_ANGLE!r} and data rows")


def _plot(results: dict[str, dict[str, Any]], quantity: str, path: Path) -> Path:
    """One subplot per muscle: EMG (left axis) and prediction (right axis) against elevation."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise MissingExtraError("plots need matplotlib, which is not installed: "
                                "`pip install shoulder_pin[plots]`") from None
    n = len(results)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(4.2 * cols, 3.0 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    unit = "activation [-]" if quantity == "activation" else "force [N]"
    for k, (muscle, r) in enumerate(results.items()):
        ax = fig.add_subplot(rows, cols, k + 1)
        ax.plot(r["elevation_deg"], r["emg"], "o-", color="tab:blue", label="EMG")
        ax.set_xlabel("elevation [deg]")
        ax.set_ylabel("EMG", color="tab:blue")
        ax2 = ax.twinx()
        ax2.plot(r["elevation_deg"], r["prediction"], "s--", color="tab:red", label="prediction")
        ax2.set_ylabel(f"predicted {unit}", color="tab:red")
        stat = "no regression" if math.isnan(r["r"]) else f"r = {r['r']:.2f}, p = {r['p']:.2g}, n = {r['n']}"
        ax.set_title(f"{muscle}: {stat}", fontsize=9)
    with atomic_target(path, suffix=".png") as tmp:  # a Figure without pyplot needs no closing
        fig.savefig(tmp, format="png", dpi=110)
    return path


# -- command line ------------------------------------------------------------------------------------

def _cmd_compare_emg(args: argparse.Namespace) -> int:
    try:
        model = None
        if getattr(args, "model", None):
            from shoulder_pin.shoulder import load_model

            model = load_model(args.model)
        out = compare_emg(args.sweep, args.emg, quantity=args.quantity, out_png=args.plot, model=model)
    except ShoulderPinError as exc:
        print(f"shoulder-pin compare-emg: error: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(_json_ready(out), indent=1, allow_nan=False))
        return 0
    print(f"{out['quantity']} from {out['prediction_csv']} against EMG from {out['emg_csv']} "
          f"({out['regression']})")
    print(f"{'muscle':<28}{'n':>4}{'slope':>12}{'intercept':>12}{'r':>8}{'p':>10}")
    for muscle, r in out["muscles"].items():
        print(f"{muscle:<28}{r['n']:>4}{r['slope']:>12.4g}{r['intercept']:>12.4g}{r['r']:>8.3f}{r['p']:>10.2g}"
              + (f"  ({r['note']})" if r["note"] else ""))
    if out["plot"]:
        print(f"plot written to {out['plot']}")
    return 0


def _json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_ready(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def add_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``compare-emg SWEEP.csv EMG.csv [--quantity activation|force] [--plot FILE.png] [--json]``.

    The handler is set as ``func`` (returns the exit status: 0, or 1 with the message on stderr).
    """
    help_text = "regress predicted activations (or forces) of a sweep against EMG, per muscle"
    p = subparsers.add_parser("compare-emg", help=help_text, description=help_text)
    p.add_argument("sweep", metavar="SWEEP.csv", help="prediction table (elevation_deg, a_<muscle>, F_<muscle>)")
    p.add_argument("emg", metavar="EMG.csv", help="EMG table (elevation_deg, one column per muscle or alias)")
    p.add_argument("--quantity", choices=QUANTITIES, default="activation", help="compare activations or forces")
    p.add_argument("--plot", metavar="FILE.png", default=None, help="write EMG and prediction per muscle as a PNG")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--model", default=None, help="shoulder.urdf or its folder, for muscle names (default: packaged)")
    p.set_defaults(func=_cmd_compare_emg)
    return p

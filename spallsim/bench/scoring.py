"""Scoring predictions of a benchmark task: file checks, the task's metrics, and its metric-vs-condition curves.

A predictions file (Parquet or CSV) has one row per test window: ``sample_id`` and the task's columns
(:data:`spallsim.bench.tasks.PREDICTION_COLUMNS`):

- ``detect``: ``fault`` (``healthy`` or ``outer_race``), optionally ``score`` (larger = more likely faulty) for
  the AUROC;
- ``fault-type``: ``fault`` (``healthy``, ``outer_race``, ``inner_race`` or ``ball``; scored: macro-F1 over the
  four, accuracy, per-class precision, recall and F1, the confusion matrix);
- ``size``: ``defect_length_mm`` [mm], optionally ``lower_mm`` and ``upper_mm``, a 90 % prediction interval
  (scored: MAE, also over the test lengths between the training sizes and beyond them, bias, coverage);
- ``events``: ``t_entry`` and ``t_exit_impact``, each the list of detected times [s from the window's start]
  (Parquet: list columns; CSV: JSON arrays such as ``[0.0061, 0.0162]``; ``[]`` when none);
- ``sim2real``: ``score`` (larger = more likely outer race);
- ``sim2real-type``: ``fault`` of each real window, as for ``fault-type`` (scored the same way, and per record).

Every test window needs a finite prediction; missing, duplicate or unknown ids, and missing, misspelt or unknown
columns are refused with one line naming them. The ground truth is the frozen manifest's, so scoring needs no
corpus.
"""

from __future__ import annotations

import difflib
import json
import math
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from spallsim.bench import manifest as mf
from spallsim.bench.tasks import Task, load_task
from spallsim.gen.spec import MAX_DEFECT_LENGTH_MM
from spallsim.models import metrics

#: The fault classes of the detect task.
CLASSES = ("healthy", "outer_race")
#: The fault classes of the fault-type task (macro-F1 averages over all four).
FAULT_TYPE_CLASSES = ("healthy", "outer_race", "inner_race", "ball")
#: The classes a task's ``fault`` predictions may name.
TASK_CLASSES = {"detect": CLASSES, "fault-type": FAULT_TYPE_CLASSES, "sim2real-type": FAULT_TYPE_CLASSES}
#: Per task, the metrics of the leaderboard (the headline first) and the metric of its curves.
LEADERBOARD = {
    "detect": ("macro_f1", "auroc", "accuracy"),
    "fault-type": ("macro_f1", "accuracy", *(f"f1_{c}" for c in FAULT_TYPE_CLASSES)),
    "size": ("mae_mm", "mae_between_mm", "mae_beyond_mm", "bias_mm", "coverage"),
    "events": ("f1", "precision", "recall", "median_abs_error_ms"),
    "sim2real": ("auroc_mean",),
    "sim2real-type": ("macro_f1", "accuracy", *(f"f1_{c}" for c in FAULT_TYPE_CLASSES)),
}
CURVE_METRIC = {"detect": "accuracy", "fault-type": "accuracy", "size": "mae_mm", "events": "f1",
                "sim2real": "auroc", "sim2real-type": "accuracy"}
#: Valid predicted lengths and interval ends [mm]: no defect (0) up to the longest a spec may draw.
SIZE_RANGE_MM = (0.0, MAX_DEFECT_LENGTH_MM)
#: Metrics where smaller is better (for "best baseline").
LOWER_IS_BETTER = {"mae_mm", "mae_between_mm", "mae_beyond_mm", "mape_pct", "median_abs_error_ms"}


# --------------------------------------------------------------------------------------------------------------
# Reading and checking a predictions file
# --------------------------------------------------------------------------------------------------------------

def read_predictions(source: str | os.PathLike[str] | pd.DataFrame, task: str | Task) -> pd.DataFrame:
    """A predictions table, its columns and values checked for ``task`` (ids are checked by :func:`align`).

    Parameters
    ----------
    source : str, os.PathLike or pandas.DataFrame
        A ``.parquet`` or ``.csv`` file, or the table itself.
    task : str or Task

    Returns
    -------
    pandas.DataFrame
        ``sample_id`` (int64) and the task's columns present; event columns as lists of float.
    """
    task = load_task(task)
    task.check_available()
    frame = _read(source) if not isinstance(source, pd.DataFrame) else source.reset_index(drop=True)
    _check_columns(frame, task)
    frame = frame.copy()
    frame["sample_id"] = _integer_ids(frame["sample_id"])
    _CHECKS[task.name](frame, task)
    return frame


def _read(path: str | os.PathLike[str]) -> pd.DataFrame:
    path = Path(path)
    if path.suffix.lower() not in (".parquet", ".csv"):
        raise ValueError(f"predictions={str(path)!r} must end in .parquet or .csv")
    if not path.is_file():
        raise ValueError(f"predictions={str(path)!r} does not exist")
    try:
        return pd.read_parquet(path) if path.suffix.lower() == ".parquet" else pd.read_csv(path)
    except Exception as exc:  # pyarrow and pandas raise many types for a malformed file
        raise ValueError(f"predictions={str(path)!r} is not a readable {path.suffix[1:]} file: {exc}") from None


def _check_columns(frame: pd.DataFrame, task: Task) -> None:
    required, optional = task.prediction_columns
    valid = ["sample_id", *required, *optional]
    unknown = [c for c in frame.columns if c not in valid]
    missing = [c for c in ["sample_id", *required] if c not in frame.columns]
    need = f"task {task.name} takes sample_id, {', '.join(required)}" + (
        f" and optionally {', '.join(optional)}" if optional else "")
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), [c for c in valid if c not in frame.columns], n=1,
                                          cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"predictions hold the unknown column {unknown[0]!r}{hint} ({need})")
    if missing:
        raise ValueError(f"predictions lack the column {missing[0]!r} ({need})")
    if frame.columns.duplicated().any():
        raise ValueError(f"predictions hold the column {frame.columns[frame.columns.duplicated()][0]!r} twice")


def _integer_ids(ids: pd.Series) -> pd.Series:
    values = pd.to_numeric(ids, errors="coerce").to_numpy(float)
    bad = ~np.isfinite(values) | (values != np.round(values))
    if bad.any():
        raise ValueError(f"predictions' sample_id holds {int(bad.sum())} value(s) that are not integers (first "
                         f"{ids[bad].iloc[0]!r})")
    return pd.Series(values.astype(np.int64), index=ids.index)


def _finite(frame: pd.DataFrame, column: str, valid: tuple[float, float] = (-math.inf, math.inf),
            unit: str = "") -> None:
    """``frame[column]`` as floats, or one line naming the column, the bad rows' sample ids, the first bad value
    and the valid range (closed; finite numbers only)."""
    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(float)
    rng = f"finite numbers in [{valid[0]:g}, {valid[1]:g}]{unit}" if np.isfinite(valid).any() else "finite numbers"
    for bad, what in ((~np.isfinite(values), "missing or non-numeric"), ((values < valid[0]) | (values > valid[1]),
                                                                          "out-of-range")):
        if bad.any():
            first = _scalar(frame[column][bad].iloc[0])
            raise ValueError(f"predictions' {column} holds {int(bad.sum())} {what} value(s) (sample_id "
                             f"{mf.ids_text(frame['sample_id'][bad])}; the first is {first!r}); valid range is {rng}")
    frame[column] = values


def _scalar(v: Any) -> Any:
    """A cell as a plain Python value, so that its repr is what the user wrote (numpy's wraps it)."""
    return v.item() if isinstance(v, np.generic) else v


def _check_classes(frame: pd.DataFrame, classes: Sequence[str]) -> None:
    bad = ~frame["fault"].isin(classes)
    if bad.any():
        raise ValueError(f"predictions' fault holds {frame['fault'][bad].iloc[0]!r} (sample_id "
                         f"{mf.ids_text(frame['sample_id'][bad])}); valid values are {', '.join(map(repr, classes))}")


def _check_detect(frame: pd.DataFrame, task: Task) -> None:
    _check_classes(frame, CLASSES)
    if "score" in frame:
        _finite(frame, "score")


def _check_fault_type(frame: pd.DataFrame, task: Task) -> None:
    _check_classes(frame, FAULT_TYPE_CLASSES)


def _check_size(frame: pd.DataFrame, task: Task) -> None:
    _finite(frame, "defect_length_mm", SIZE_RANGE_MM, " mm")
    given = [c for c in ("lower_mm", "upper_mm") if c in frame]
    if len(given) == 1:
        raise ValueError(f"predictions hold {given[0]} without {({'lower_mm', 'upper_mm'} - set(given)).pop()}; an "
                         "interval needs both")
    if given:
        _finite(frame, "lower_mm", SIZE_RANGE_MM, " mm")
        _finite(frame, "upper_mm", SIZE_RANGE_MM, " mm")
        # an inverted interval would make coverage meaningless; a point estimate outside its interval is odd but
        # legitimate (a point and an interval from two models), and coverage scores the interval alone
        bad = frame["lower_mm"] > frame["upper_mm"]
        if bad.any():
            first = frame[bad].iloc[0]
            raise ValueError(f"predictions' lower_mm exceeds upper_mm in {int(bad.sum())} row(s) (sample_id "
                             f"{mf.ids_text(frame['sample_id'][bad])}; the first, sample_id "
                             f"{int(first['sample_id'])}: lower_mm={first['lower_mm']:g} > "
                             f"upper_mm={first['upper_mm']:g}); valid is lower_mm <= upper_mm")


def _check_events(frame: pd.DataFrame, task: Task) -> None:
    for column in ("t_entry", "t_exit_impact"):
        frame[column] = [_times(v, column, sid, task.window_s)
                         for v, sid in zip(frame[column], frame["sample_id"], strict=True)]


def _times(value: Any, column: str, sample_id: int, window_s: float) -> np.ndarray:
    """One cell of an event column: a list (or JSON array text) of times [s] inside the window [0, window_s]."""
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except json.JSONDecodeError:
            raise ValueError(f"predictions' {column} of sample_id {sample_id} is {value[:40]!r}, not a JSON array of "
                             "times [s] such as [0.0061, 0.0162]") from None
    if value is None or (isinstance(value, float) and math.isnan(value)):
        raise ValueError(f"predictions' {column} of sample_id {sample_id} is missing; give [] for no event")
    try:
        times = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"predictions' {column} of sample_id {sample_id} is not a list of times [s]") from None
    bad = ~(np.isfinite(times) & (times >= 0.0) & (times <= window_s))
    if bad.any():
        raise ValueError(f"predictions' {column} of sample_id {sample_id} holds the time {float(times[bad][0])!r} "
                         f"s; valid range is finite times in [0, {window_s:g}] s from the window's start")
    return times


def _check_score(frame: pd.DataFrame, task: Task) -> None:
    _finite(frame, "score")


_CHECKS: dict[str, Callable[[pd.DataFrame, Task], None]] = {
    "detect": _check_detect, "fault-type": _check_fault_type, "size": _check_size, "events": _check_events,
    "sim2real": _check_score, "sim2real-type": _check_fault_type}


def align(predictions: pd.DataFrame, truth: pd.DataFrame, task: Task) -> pd.DataFrame:
    """The predictions in the order of ``truth``'s rows; duplicate, missing or unknown ids refused."""
    ids = predictions["sample_id"]
    dup = ids[ids.duplicated()]
    if len(dup):
        raise ValueError(f"predictions list sample_id {mf.ids_text(dup.unique())} more than once; give one row per "
                         "window")
    expected = set(truth["sample_id"].tolist())
    unknown = sorted(set(ids.tolist()) - expected)
    if unknown:
        raise ValueError(f"predictions hold {len(unknown)} sample_id(s) that are not test windows of {task.name} "
                         f"({task.version}): {mf.ids_text(unknown)}")
    missing = sorted(expected - set(ids.tolist()))
    if missing:
        raise ValueError(f"predictions lack {len(missing)} of the {len(expected)} test windows of {task.name}: "
                         f"sample_id {mf.ids_text(missing)}")
    return predictions.set_index("sample_id").loc[truth["sample_id"]].reset_index()


# --------------------------------------------------------------------------------------------------------------
# Scores
# --------------------------------------------------------------------------------------------------------------

def score(task: str | Task, predictions: str | os.PathLike[str] | pd.DataFrame) -> dict[str, Any]:
    """The scores of a predictions table or file.

    Parameters
    ----------
    task : str or Task
    predictions : str, os.PathLike or pandas.DataFrame
        See the module docstring.

    Returns
    -------
    dict
        ``task``, ``version``, ``n`` (windows), ``metrics`` (the leaderboard's and the task's details; None where
        a metric does not apply: no ``score`` column, no interval), ``curves`` (condition column -> list of
        ``{"bin", "lo", "hi", "n", <metric>}``) and ``details`` (tables: confusion matrix, per event kind, per
        record).
    """
    task = load_task(task)
    pred = read_predictions(predictions, task)
    truth = mf.truth_frame(task)
    pred = align(pred, truth, task)
    metrics, curves, details = _SCORERS[task.name](task, truth, pred)
    return {"task": task.name, "version": task.version, "n": int(len(truth)), "metrics": metrics,
            "curves": curves, "details": details}


def _bins(edges: Iterable[float]) -> dict[str, tuple[float, float]]:
    """str(interval) -> (lo, hi) of pandas' right-closed bins over ``edges``."""
    return {str(iv): (float(iv.left), float(iv.right)) for iv in pd.IntervalIndex.from_breaks(list(edges))}


def _curve_rows(table: pd.DataFrame, by: str, edges: Iterable[float], metric: str) -> list[dict]:
    """A breakdown table of :mod:`spallsim.models.metrics` as curve rows."""
    bins = _bins(edges)
    return [{"bin": r[by], "lo": bins[r[by]][0], "hi": bins[r[by]][1], "n": int(r["n"]), metric: _num(r[metric])}
            for r in table.to_dict("records")]


def _num(v: Any) -> float | None:
    """A JSON-safe float: NaN becomes None."""
    v = float(v)
    return None if math.isnan(v) else v


def _score_detect(task, truth, pred):
    m = metrics.detection_metrics(truth["fault"], pred["fault"], CLASSES)
    faulty = truth["fault"].to_numpy() != "healthy"
    auroc = metrics.auroc(pred["score"], faulty) if "score" in pred else math.nan
    out = {"macro_f1": m["macro_f1"], "auroc": _num(auroc), "accuracy": m["accuracy"]}
    curves = {by: _curve_rows(metrics.detection_breakdown(truth, pred["fault"].to_numpy(), by, edges), by, edges,
                              "accuracy") for by, edges in task.curves.items()}
    return out, curves, {"confusion": _confusion_rows(m["confusion"], CLASSES)}


def _confusion_rows(confusion: Iterable[Iterable[int]], classes: Sequence[str]) -> list[dict]:
    """A confusion matrix (rows true, columns predicted) as table rows: ``true`` and ``pred <class>`` counts."""
    return [{"true": c, **{f"pred {p}": int(n) for p, n in zip(classes, row, strict=True)}}
            for c, row in zip(classes, confusion, strict=True)]


def _score_fault_type(task, truth, pred):
    classes = FAULT_TYPE_CLASSES
    m = metrics.detection_metrics(truth["fault"], pred["fault"], classes)
    per_class = metrics.class_metrics(truth["fault"], pred["fault"], classes)
    out = {"macro_f1": m["macro_f1"], "accuracy": m["accuracy"], **{f"f1_{r['class']}": r["f1"] for r in per_class}}
    curves = {by: _curve_rows(metrics.detection_breakdown(truth, pred["fault"].to_numpy(), by, edges), by, edges,
                              "accuracy") for by, edges in task.curves.items()}
    return out, curves, {"confusion": _confusion_rows(m["confusion"], classes), "per_class": per_class}


def _score_size(task, truth, pred):
    interval = pred[["lower_mm", "upper_mm"]].to_numpy(float) if "lower_mm" in pred else None
    y, p = truth["defect_length_mm"].to_numpy(float), pred["defect_length_mm"].to_numpy(float)
    m = metrics.size_metrics(y, p, interval)
    out = {k: m.get(k, math.nan) for k in ("mae_mm", "bias_mm", "mape_pct", "coverage")}
    out["nominal_coverage"] = float(task.scoring["interval_coverage"])
    lo, hi = task.specs["train"].defect.length_mm.support()
    for key, inside in (("mae_between_mm", (y >= lo) & (y <= hi)), ("mae_beyond_mm", (y < lo) | (y > hi))):
        out[key] = float(np.mean(np.abs(p - y)[inside])) if inside.any() else math.nan
    curves = {}
    for by, edges in task.curves.items():
        table = metrics.size_breakdown(truth, p, interval, by, edges)
        rows = _curve_rows(table, by, edges, "mae_mm")
        for row, r in zip(rows, table.to_dict("records"), strict=True):
            row.update(bias_mm=r["bias_mm"], coverage=_num(r.get("coverage", math.nan)))
        curves[by] = rows
    return {k: _num(v) for k, v in out.items()}, curves, {}


def match_events(true_s: npt.ArrayLike, pred_s: npt.ArrayLike, tolerance_s: float) -> np.ndarray:
    """Signed errors predicted - true [s] of the one-to-one matches within ``tolerance_s``, closest pairs first.

    Notes
    -----
    Candidates are each prediction with its two neighbouring true events: passes lie >= 5 ms apart, far more
    than twice any sensible tolerance, so no better match is left out.
    """
    t, p = np.sort(np.asarray(true_s, float)), np.sort(np.asarray(pred_s, float))
    if not t.size or not p.size:
        return np.empty(0)
    j = np.searchsorted(t, p)
    pairs = sorted((abs(p[k] - t[i]), i, k) for k in range(p.size) for i in (j[k] - 1, j[k])
                   if 0 <= i < t.size and abs(p[k] - t[i]) <= tolerance_s)
    used_t, used_p, errors = set(), set(), []
    for _, i, k in pairs:
        if i not in used_t and k not in used_p:
            used_t.add(i)
            used_p.add(k)
            errors.append(p[k] - t[i])
    return np.asarray(errors)


def _event_counts(truth: pd.DataFrame, pred: pd.DataFrame, tolerance_s: float) -> pd.DataFrame:
    """Per window and event kind: true, predicted and matched counts, and the matched errors [s]."""
    rows = []
    for kind in ("entry", "exit_impact"):
        col = f"t_{kind}"
        for i, (t, p) in enumerate(zip(truth[col], pred[col], strict=True)):
            err = match_events(t, p, tolerance_s)
            rows.append({"row": i, "kind": kind, "n_true": len(t), "n_pred": len(p), "n_match": err.size,
                         "errors": err})
    return pd.DataFrame(rows)


def _prf(counts: pd.DataFrame) -> dict:
    tp, n_pred, n_true = counts["n_match"].sum(), counts["n_pred"].sum(), counts["n_true"].sum()
    precision = tp / n_pred if n_pred else math.nan
    recall = tp / n_true if n_true else math.nan
    f1 = 2 * tp / (n_pred + n_true) if n_pred + n_true else math.nan
    return {"precision": float(precision), "recall": float(recall), "f1": float(f1), "n_true": int(n_true),
            "n_pred": int(n_pred), "n_match": int(tp)}


def _error_stats(errors: np.ndarray) -> dict:
    if not errors.size:
        return {"median_abs_error_ms": math.nan, "bias_ms": math.nan, "p90_abs_error_ms": math.nan}
    ms = 1e3 * errors
    return {"median_abs_error_ms": float(np.median(np.abs(ms))), "bias_ms": float(np.mean(ms)),
            "p90_abs_error_ms": float(np.quantile(np.abs(ms), 0.9))}


def _score_events(task, truth, pred):
    tol = float(task.scoring["tolerance_ms"]) * 1e-3
    counts = _event_counts(truth, pred, tol)
    errors = np.concatenate([*counts["errors"], np.empty(0)])
    out = {**_prf(counts), **_error_stats(errors), "tolerance_ms": tol * 1e3}
    per_kind = [{"kind": k, **_prf(c), **_error_stats(np.concatenate([*c["errors"], np.empty(0)]))}
                for k, c in counts.groupby("kind", sort=False)]
    curves = {by: _event_curve(truth[by], counts, edges) for by, edges in task.curves.items()}
    metrics = {k: _num(v) if isinstance(v, float) else v for k, v in out.items()}
    return metrics, curves, {"per_kind": per_kind, "timing": {"errors_ms": [float(e) for e in 1e3 * errors]}}


def _event_curve(values: pd.Series, counts: pd.DataFrame, edges: npt.ArrayLike) -> list[dict]:
    """F1 per bin of ``values`` (a truth column; healthy windows have no length and fall in no length bin)."""
    cut = pd.cut(values.to_numpy(float), np.asarray(edges, float))
    rows = []
    for iv in cut.categories:
        keep = np.flatnonzero(np.asarray(cut == iv))
        if keep.size:
            f1 = _prf(counts[counts["row"].isin(keep)])["f1"]
            rows.append({"bin": str(iv), "lo": float(iv.left), "hi": float(iv.right), "n": int(keep.size),
                         "f1": _num(f1)})
    return rows


def _score_sim2real(task, truth, pred):
    from spallsim.models.evaluation import per_record_scores

    rows = truth.assign(record=truth["record"].astype(int))
    table = per_record_scores("predictions", "detect", rows, pred["score"].to_numpy(float))
    table = table[table["record"] != task.real["healthy"]]
    out = {f"auroc_{int(r)}": float(a) for r, a in zip(table["record"], table["auroc_vs_97"], strict=True)}
    out["auroc_mean"] = float(np.mean(list(out.values())))
    per_record = [{"record": int(r["record"]), "size_mm": float(r["size_mm"]), "windows": int(r["windows"]),
                   "auroc": float(r["auroc_vs_97"])} for r in table.to_dict("records")]
    curve = [{"bin": f"record {r['record']}", "lo": r["size_mm"], "hi": r["size_mm"], "n": r["windows"],
              "auroc": r["auroc"]} for r in per_record]
    return out, {"defect_length_mm": curve}, {"per_record": per_record}


def _score_sim2real_type(task, truth, pred):
    out, curves, details = _score_fault_type(task, truth, pred)
    per_record = []
    for record, rows in truth.assign(pred=pred["fault"].to_numpy()).groupby("record", sort=True):
        counts = rows["pred"].value_counts()
        per_record.append({"record": int(record), "fault": rows["fault"].iloc[0], "windows": int(len(rows)),
                           "accuracy": float(np.mean(rows["pred"] == rows["fault"])),
                           **{f"pred {c}": int(counts.get(c, 0)) for c in FAULT_TYPE_CLASSES}})
    return out, curves, {**details, "per_record": per_record}


_SCORERS = {"detect": _score_detect, "fault-type": _score_fault_type, "size": _score_size, "events": _score_events,
            "sim2real": _score_sim2real, "sim2real-type": _score_sim2real_type}


def leaderboard_columns(task: str | Task) -> tuple[str, ...]:
    """The leaderboard's metric columns of ``task``, the headline first."""
    task = load_task(task)
    if task.name == "sim2real" and task.real is not None:
        return ("auroc_mean", *(f"auroc_{r}" for r in task.real["records"]))
    return LEADERBOARD.get(task.name, (task.metric,))


def is_better(metric: str, a: float | None, b: float | None) -> bool:
    """Whether value ``a`` of ``metric`` beats ``b`` (NaN never does)."""
    if a is None or math.isnan(a):
        return False
    if b is None or math.isnan(b):
        return True
    return a < b if metric in LOWER_IS_BETTER else a > b

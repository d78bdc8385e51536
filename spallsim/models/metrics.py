"""Scores of detection, fault-type and size models, overall and per bin of a condition (size, speed, SNR)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from sklearn.metrics import (
    accuracy_score,
    confusion_matrix,
    f1_score,
    precision_recall_fscore_support,
    roc_auc_score,
)

#: Defect-length bin edges [mm] of the size reports: the issue's 0.3-5 mm core and the ranges outside it.
SIZE_BINS_MM = (0.0, 0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0)


def detection_metrics(y_true, y_pred, classes) -> dict:
    """Accuracy, macro-F1 [-] and the confusion matrix (rows true, columns predicted, in ``classes`` order)."""
    classes = list(classes)
    return {"n": int(len(y_true)), "accuracy": float(accuracy_score(y_true, y_pred)),
            "macro_f1": float(f1_score(y_true, y_pred, labels=classes, average="macro", zero_division=0)),
            "classes": classes, "confusion": confusion_matrix(y_true, y_pred, labels=classes).tolist()}


def class_metrics(y_true, y_pred, classes) -> list[dict]:
    """Per class (in ``classes`` order): ``class``, ``n`` (true windows), ``precision``, ``recall``, ``f1`` [-]
    (0 where undefined: a class never predicted or never present)."""
    classes = list(classes)
    p, r, f, n = precision_recall_fscore_support(y_true, y_pred, labels=classes, zero_division=0)
    return [{"class": c, "n": int(k), "precision": float(a), "recall": float(b), "f1": float(d)}
            for c, a, b, d, k in zip(classes, p, r, f, n, strict=True)]


def size_metrics(y_true, y_pred, interval=None) -> dict:
    """MAE and bias [mm], mean absolute percentage error [%] and, given intervals [n, 2], their coverage [-]."""
    y, p = np.asarray(y_true, float), np.asarray(y_pred, float)
    err = p - y
    out = {"n": int(y.size), "mae_mm": float(np.mean(np.abs(err))), "bias_mm": float(np.mean(err)),
           "mape_pct": float(100 * np.mean(np.abs(err) / y))}
    if interval is not None:
        lo, hi = np.asarray(interval, float).T
        out["coverage"] = float(np.mean((lo <= y) & (y <= hi)))
    return out


def auroc(scores, positive) -> float:
    """Area under the ROC curve of ``scores`` for the boolean labels ``positive`` [-]; NaN with one class."""
    positive = np.asarray(positive, bool)
    if positive.all() or not positive.any():
        return float("nan")
    return float(roc_auc_score(positive, np.asarray(scores, float)))


def score(est, X, y, task: str) -> dict:
    """The metrics of a fitted estimator on rows ``X`` with targets ``y`` for ``task`` (detect | size)."""
    if task == "detect":
        return detection_metrics(y, est.predict(X), est.classes_)
    interval = est.predict_interval(X) if _has_interval(est) else None
    out = size_metrics(y, est.predict(X), interval)
    if interval is not None:
        out["nominal_coverage"] = 1.0 - float(est.interval_alpha)
    return out


def _has_interval(est) -> bool:
    return hasattr(est, "predict_interval") and getattr(est, "interval_alpha", None) is not None


def size_breakdown(frame: pd.DataFrame, y_pred, interval, by: str, edges) -> pd.DataFrame:
    """Size metrics per bin of column ``by`` (``edges`` its bin edges): n, MAE, bias, coverage."""
    y = frame["defect_length_mm"].to_numpy(float)
    bins = pd.cut(frame[by].to_numpy(float), np.asarray(edges, float))
    rows = []
    for b in bins.categories:
        m = np.asarray(bins == b)
        if m.any():
            s = size_metrics(y[m], np.asarray(y_pred)[m], None if interval is None else np.asarray(interval)[m])
            rows.append({by: str(b), **s})
    return pd.DataFrame(rows)


def detection_breakdown(frame: pd.DataFrame, y_pred, by: str, edges) -> pd.DataFrame:
    """Accuracy per bin of column ``by``."""
    y = frame["fault"].to_numpy()
    bins = pd.cut(frame[by].to_numpy(float), np.asarray(edges, float))
    return pd.DataFrame([{by: str(b), "n": int(m.sum()), "accuracy": float(np.mean(y[m] == np.asarray(y_pred)[m]))}
                         for b in bins.categories if (m := np.asarray(bins == b)).any()])

"""Baselines of the benchmark, scoring any scikit-learn estimator on a task, and the stored baseline scores.

:func:`evaluate` fits an estimator on a task's training corpus (``train`` and ``validation`` splits, every
column) and predicts its test windows from :data:`INPUT_COLUMNS` only: what a monitor knows in the field (the
signal, its rate, the speed, the load, the bearing), never the labels, the clean signal or the events.

The baselines (:data:`BASELINES`): ``envelope`` (:class:`~spallsim.models.envelope.EnvelopeClassifier` /
``EnvelopeRegressor``), ``cnn`` (:class:`~spallsim.models.cnn.CNNClassifier` / ``CNNRegressor``), ``timing``
(the timing rule, :class:`~spallsim.models.TimingRuleEstimator`, for lengths and event times), ``passes``: for event
times the learnt per-pass detector (:class:`~spallsim.models.EventDetector`), for lengths the corrected timing rule
on its T_i (:class:`~spallsim.models.PassSizeRegressor`), for fault types the
training-free ``lines`` rule (:class:`~spallsim.models.envelope.EnvelopeLineRule`: the highest fault line over its
background) and, on real data, the training-free ``bpfo`` line ratio (:func:`~spallsim.models.envelope.bpfo_score`),
each with its defaults and seed 0. A baseline whose module does not import is reported as missing, never a crash.

Stored scores
-------------
``<version>/baselines.json`` holds, from one run of :func:`run_baselines` (``spallsim bench baselines
--store``): the full tasks' metrics, curves and predictions, and the same for a small version
(:data:`SMALL_N_SAMPLES`), with each task's spec hash and each baseline's parameters; storing some tasks
(``--tasks``) replaces their entries and keeps the other tasks'. Since a task's two versions are always recomputed
together, a test that recomputes the small one and finds it equal to the stored one (up to one
window, for floating-point differences between CPUs) shows the stored full numbers come from the present code;
the spec hashes and parameters catch a changed task or default the small run might not reveal, and re-scoring the
stored predictions catches a changed metric.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Self

import numpy as np
import numpy.typing as npt
import pandas as pd
from sklearn.base import BaseEstimator, RegressorMixin, clone

from spallsim import __version__
from spallsim._threads import pinned_threads
from spallsim.bench import corpus, scoring
from spallsim.bench.tasks import BASELINES, TASK_NAMES, VERSION, Task, baselines_path, load_task, stored_baselines
from spallsim.datasets import write_text_atomic

#: Columns of a test row an estimator may read (shard schema; real rows have the same).
INPUT_COLUMNS = ("sample_id", "signal", "fs_hz", "duration_s", "rpm", "load_n", "bearing", "n_balls",
                 "ball_diameter_mm", "pitch_diameter_mm", "contact_angle_deg", "shaft_hz", "bpfo_hz", "bpfi_hz",
                 "bsf_hz", "ftf_hz")
#: The label each task's estimator is fitted on.
TARGETS = {"detect": "fault", "fault-type": "fault", "size": "defect_length_mm", "events": "events",
           "sim2real": "fault", "sim2real-type": "fault"}
#: Windows per part of the small version that the tests recompute.
SMALL_N_SAMPLES = {"train": 40, "test": 16}
#: Where :func:`evaluate` prepares a task when given no folder: ``$SPALLSIM_BENCH_DIR`` or ``~/.cache/spallsim``.
CACHE_DIR = Path(os.environ.get("SPALLSIM_BENCH_DIR", Path.home() / ".cache" / "spallsim" / "bench"))
_DIGITS = 10  # significant digits of stored predictions: ties of probabilities near 1 would move an AUROC


# --------------------------------------------------------------------------------------------------------------
# Baseline estimators
# --------------------------------------------------------------------------------------------------------------

class FallbackRegressor(RegressorMixin, BaseEstimator):
    """A regressor that answers the median training length [mm] where ``estimator`` gives NaN (no impact found):
    the benchmark needs a finite length for every window, and abstaining must not pay.

    Parameters
    ----------
    estimator : scikit-learn regressor
        Fitted on a clone; its NaN predictions are replaced.
    """

    def __init__(self, estimator: Any = None) -> None:
        self.estimator = estimator

    def fit(self, X: pd.DataFrame, y: npt.ArrayLike) -> Self:
        """Fit a clone of ``estimator`` and remember the median of ``y`` [mm]. Returns self."""
        self.estimator_ = clone(self.estimator).fit(X, y)
        self.fallback_mm_ = float(np.median(np.asarray(y, float)))
        return self

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        """The estimator's lengths [mm], the median training length where it gives NaN."""
        p = np.asarray(self.estimator_.predict(X), float)
        self.n_fallback_ = int(np.count_nonzero(~np.isfinite(p)))
        return np.where(np.isfinite(p), p, self.fallback_mm_)


class TimingEventDetector(BaseEstimator):
    """Per window, the entry and exit-impact times [s] of the passes the timing rule detects
    (:meth:`spallsim.models.TimingRuleEstimator.detect`, its defaults); none where it finds no impact (a
    healthy window). Nothing is learnt."""

    def fit(self, X: pd.DataFrame | None = None, y: npt.ArrayLike | None = None) -> Self:
        """Nothing to learn. Returns self."""
        return self

    def predict(self, X: pd.DataFrame) -> pd.DataFrame:
        """``t_entry`` and ``t_exit_impact``: per row, the list of detected times inside the window [s]."""
        from spallsim.models import TimingRuleEstimator

        rows = []
        for p, duration in zip(TimingRuleEstimator().fit().detect(X), X["duration_s"], strict=True):
            found = math.isfinite(p.t_i_s)
            rows.append({name: [float(t) for t in times if found and 0.0 <= t < duration]
                         for name, times in (("t_entry", p.t_entry_s), ("t_exit_impact", p.t_exit_impact_s))})
        return pd.DataFrame(rows, index=X.index, columns=["t_entry", "t_exit_impact"])


class BPFOScore(BaseEstimator):
    """The training-free squared-envelope BPFO line-to-background ratio [dB] (:func:`bpfo_score`) as a score."""

    def fit(self, X: pd.DataFrame | None = None, y: npt.ArrayLike | None = None) -> Self:
        """Nothing to learn. Returns self."""
        return self

    def decision_function(self, X: pd.DataFrame) -> np.ndarray:
        """``bpfo_score`` of each row [dB]."""
        from spallsim.models.envelope import bpfo_score

        return bpfo_score(X)


def make_baseline(name: str, task: str | Task) -> Any:
    """A fresh baseline estimator ``name`` (see :data:`BASELINES`) for ``task``.

    Raises
    ------
    ImportError, AttributeError
        Its module (or class) is not available in this installation.
    """
    task = load_task(task)
    if name in ("envelope", "cnn"):
        from spallsim.models.training import make_estimator

        return make_estimator(name, "size" if task.name == "size" else "detect", random_state=0)
    if name == "timing" and task.name == "size":
        from spallsim.models import TimingRuleEstimator

        return FallbackRegressor(TimingRuleEstimator(correction="engine"))
    if name == "timing":
        from spallsim.models import TimingRuleEstimator

        TimingRuleEstimator.detect  # noqa: B018  (an AttributeError here, not mid-run, if the API changed)
        return TimingEventDetector()
    if name == "passes" and task.name == "size":
        from spallsim.models.pass_size import PassSizeRegressor

        return FallbackRegressor(PassSizeRegressor(random_state=0))
    if name == "passes":
        from spallsim.models.event_detector import EventDetector

        return EventDetector(random_state=0)
    if name == "lines":
        from spallsim.models.envelope import EnvelopeLineRule

        return EnvelopeLineRule()
    return BPFOScore()


# --------------------------------------------------------------------------------------------------------------
# Evaluating an estimator
# --------------------------------------------------------------------------------------------------------------

def input_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """The columns of test rows an estimator may see (:data:`INPUT_COLUMNS`)."""
    return frame[[c for c in INPUT_COLUMNS if c in frame.columns]].copy()


def training_rows(task: Task, data_dir: str | os.PathLike[str]) -> tuple[pd.DataFrame, np.ndarray]:
    """The training corpus of a prepared task (``train`` and ``validation``) and its targets."""
    frame = pd.concat([corpus.load_split(data_dir, s) for s in ("train", "validation")], ignore_index=True)
    frame = frame.drop(columns=["clean"], errors="ignore")
    if task.name == "size":
        from spallsim.models.training import task_rows

        frame, _ = task_rows(frame, "size")
    return frame, frame[TARGETS[task.name]].to_numpy()


def predictions_of(estimator: Any, X: pd.DataFrame, task: str | Task) -> pd.DataFrame:
    """A fitted estimator's predictions of test rows ``X`` as a predictions table of ``task``.

    ``detect``: ``predict`` gives ``fault``, ``predict_proba`` (P(not healthy)) or ``decision_function`` the
    ``score``; ``fault-type`` and ``sim2real-type``: ``predict`` gives ``fault``; ``size``: ``predict`` the length,
    ``predict_interval`` (if any) ``lower_mm``/``upper_mm``; ``events``: ``predict`` returns a table with ``t_entry``,
    ``t_exit_impact``; ``sim2real``: the score.
    """
    task = load_task(task)
    out = pd.DataFrame({"sample_id": X["sample_id"].to_numpy()})
    if task.name == "events":
        pred = pd.DataFrame(estimator.predict(X)).reset_index(drop=True)
        return pd.concat([out, pred], axis=1)
    if task.name == "size":
        out["defect_length_mm"] = np.asarray(estimator.predict(X), float)
        if hasattr(estimator, "predict_interval"):
            interval = np.asarray(estimator.predict_interval(X), float)
            out["lower_mm"], out["upper_mm"] = interval[:, 0], interval[:, 1]
        return out
    if task.name in ("detect", "fault-type", "sim2real-type"):
        out["fault"] = np.asarray(estimator.predict(X))
    if task.name in ("fault-type", "sim2real-type"):
        return out
    score = _faulty_score(estimator, X)
    if score is not None:
        out["score"] = score
    return out


def _faulty_score(estimator: Any, X: pd.DataFrame) -> np.ndarray | None:
    if hasattr(estimator, "predict_proba"):
        from spallsim.models.evaluation import outer_race_score

        return np.asarray(outer_race_score(estimator, X), float)
    if hasattr(estimator, "decision_function"):
        return np.asarray(estimator.decision_function(X), float)
    return None


def evaluate(estimator: Any, task: str | Task, data_dir: str | os.PathLike[str] | None = None, *,
             out_dir: str | os.PathLike[str] | None = None, progress: bool = False) -> dict[str, Any]:
    """Fit a scikit-learn-compatible estimator on a task's training corpus and score it on the test windows.

    Parameters
    ----------
    estimator : scikit-learn estimator
        ``fit(X, y)`` with X a DataFrame of corpus rows (shard schema) and y the task's target (``fault``,
        ``defect_length_mm`` [mm], or ``events`` lists); predictions as :func:`predictions_of` reads them. It is
        fitted in place.
    task : str or Task
        A task name or a :class:`Task` (a smaller version, for quick runs).
    data_dir : str or os.PathLike, optional
        A folder from :func:`spallsim.bench.prepare`; None: prepared (once) under :data:`CACHE_DIR`.
    out_dir : str or os.PathLike, optional
        Also write the report (``report.md`` and curve PNGs, beside the stored baselines) there.
    progress : bool
        Progress bars while preparing.

    Returns
    -------
    dict
        :func:`spallsim.bench.score`'s scores.
    """
    task = load_task(task)
    task.check_available()
    data_dir = _prepared(task, data_dir, progress)
    X, y = training_rows(task, data_dir)
    estimator.fit(X, y)
    scores = scoring.score(task, predictions_of(estimator, input_rows(corpus.load_split(data_dir, "test")), task))
    if out_dir is not None:
        from spallsim.bench.report import write_report

        write_report(task, scores, out_dir, title=type(estimator).__name__)
    return scores


def _prepared(task: Task, data_dir: str | os.PathLike[str] | None, progress: bool) -> Path:
    if data_dir is not None:
        path = Path(data_dir) / "task.json"
        info = json.loads(path.read_text()) if path.is_file() else {}
        if (info.get("task"), info.get("n_samples")) != (task.name, task.n_samples) or not info.get("verification"):
            raise ValueError(f"data={str(data_dir)!r} holds no verified {task.name} task of this size; run "
                             f"spallsim bench prepare {task.name} --out {data_dir}")
        return Path(data_dir)
    folder = CACHE_DIR / task.version / (task.name if task.is_full() else f"{task.name}-small-{_size_key(task)}")
    folder.parent.mkdir(parents=True, exist_ok=True)
    corpus.prepare(task, folder, progress=progress)
    return folder


def _size_key(task: Task) -> str:
    return "-".join(f"{p}{n}" for p, n in task.n_samples.items())


# --------------------------------------------------------------------------------------------------------------
# Recomputing and storing the baseline scores
# --------------------------------------------------------------------------------------------------------------

def task_hash(task: str | Task) -> str:
    """SHA-256 of a task's file and frozen manifest: stored scores belong to exactly these."""
    from spallsim.bench.manifest import manifest_path
    from spallsim.bench.tasks import _tasks_dir

    task = load_task(task)
    h = hashlib.sha256(_tasks_dir(task.version).joinpath(f"{task.name}.toml").read_bytes())
    path = manifest_path(task)
    h.update(path.read_bytes() if path.is_file() else b"")
    return h.hexdigest()


def baseline_params(estimator: Any) -> dict[str, str]:
    """An estimator's parameters as JSON-safe text values (nested estimators by their repr)."""
    return {k: repr(v) for k, v in sorted(estimator.get_params(deep=False).items())}


def run_baseline(name: str, task: Task, data_dir: str | os.PathLike[str],
                 train: tuple[pd.DataFrame, np.ndarray] | None = None) -> dict[str, Any]:
    """Fit and score one baseline on a prepared task.

    Returns
    -------
    dict
        ``status`` (``ok`` or ``missing``), and when ok: ``class``, ``params``, ``seconds``, the scores' ``metrics``,
        ``curves``, ``details`` and the ``predictions`` (columns of lists, 10 significant digits); when missing:
        ``reason``.
    """
    try:
        est = make_baseline(name, task)
    except (ImportError, AttributeError) as exc:
        return {"status": "missing", "reason": f"{type(exc).__name__}: {exc}".splitlines()[0]}
    t0 = time.perf_counter()
    X, y = training_rows(task, data_dir) if train is None else train
    with _quiet(), _one_torch_thread():
        est.fit(X, y)
        pred = _compact(predictions_of(est, input_rows(corpus.load_split(data_dir, "test")), task))
    # scored as stored (6 digits), so that re-scoring the stored predictions gives the stored metrics
    scores = scoring.score(task, pd.DataFrame(pred))
    return {"status": "ok", "class": type(est).__name__, "params": baseline_params(est),
            "seconds": round(time.perf_counter() - t0, 1), "metrics": scores["metrics"], "curves": scores["curves"],
            "details": {k: v for k, v in scores["details"].items() if k != "timing"}, "predictions": pred}


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Baselines on small corpora warn (too few calibration rows, convergence): the scores say what matters."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


@contextlib.contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Train on one thread: the CNNs' results depend on torch's thread count (the order of its reductions), and
    on a loaded machine two threads per process ran ten times slower than one; one thread makes the stored
    numbers reproducible whatever the cores."""
    try:
        import torch
    except ImportError:  # no torch, no CNN baseline: nothing to pin
        yield
        return
    with pinned_threads(torch.get_num_threads, torch.set_num_threads):
        yield


def _compact(pred: pd.DataFrame) -> dict[str, list]:
    def cell(v: Any) -> Any:
        if isinstance(v, (list, np.ndarray)):
            return [float(f"{t:.{_DIGITS}g}") for t in v]
        if isinstance(v, (float, np.floating)):
            return float(f"{v:.{_DIGITS}g}")
        return v.item() if hasattr(v, "item") else v

    return {c: [cell(v) for v in pred[c]] for c in pred.columns}


def run_task_baselines(task: str | Task, work_dir: str | os.PathLike[str], *, workers: int | None = None,
                       progress: bool = True, cwru_dir: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Prepare ``task`` into ``work_dir`` and run each of its baselines: ``{baseline: run_baseline(...)}`` plus
    ``_task_hash`` and ``_prepare_seconds``."""
    task = load_task(task)
    t0 = time.perf_counter()
    corpus.prepare(task, work_dir, workers=workers, progress=progress, cwru_dir=cwru_dir)
    return {"_prepare_seconds": round(time.perf_counter() - t0, 1), **task_results(task, work_dir)}


def task_results(task: str | Task, data_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Every baseline of ``task`` fitted and scored on its prepared folder: ``{baseline: run_baseline(...)}`` plus
    ``_task_hash`` and ``_data_digest`` (:func:`data_digest`)."""
    task = load_task(task)
    out: dict[str, Any] = {"_task_hash": task_hash(task), "_data_digest": data_digest(data_dir)}
    train = training_rows(task, data_dir)
    for name in BASELINES[task.name]:
        out[name] = run_baseline(name, task, data_dir, train)
    return out


def data_digest(data_dir: str | os.PathLike[str]) -> str:
    """SHA-256 over the bytes of every shard of a prepared task folder, in path order: equal where the windows are
    bit-identical (the same stack on any CPU with AVX2 and FMA), else the stored predictions cannot be expected."""
    h = hashlib.sha256()
    for path in sorted(Path(data_dir).glob("*/data/*.parquet")):
        h.update(path.relative_to(data_dir).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def run_baselines(tasks: Iterable[str] | None = None, work_dir: str | os.PathLike[str] | None = None, *,
                  small: bool = True, full: bool = True, workers: int | None = None, progress: bool = True,
                  cwru_dir: str | os.PathLike[str] | None = None, store: bool = False) -> dict[str, Any]:
    """Recompute the baseline scores from scratch: prepare every task, fit and score every baseline.

    Parameters
    ----------
    tasks : list of str, optional
        Task names (default every available one).
    work_dir : str or os.PathLike, optional
        Where the task corpora are prepared (kept; an existing folder of the same task is reused after
        verification); default a temporary folder, removed afterwards.
    small, full : bool
        Run the small version (:data:`SMALL_N_SAMPLES`) and / or the full tasks.
    workers : int, optional
        Generation workers.
    progress : bool
        Progress bars.
    cwru_dir : str or os.PathLike, optional
        The CWRU recordings (sim2real).
    store : bool
        Write the result to the package's ``baselines.json`` (maintainers; needs both versions): the entries of
        these tasks are replaced, those of the other tasks kept (:func:`merged_baselines`).

    Returns
    -------
    dict
        ``version``, ``spallsim_version``, ``seconds`` and ``full`` / ``small`` (task -> baseline -> result).
    """
    if store and not (small and full):
        raise ValueError("--store needs the full and the small version computed together (not --small-only)")
    names = [n for n in (tasks or TASK_NAMES) if not load_task(n).unavailable]
    t0 = time.perf_counter()
    out: dict[str, Any] = {"version": VERSION, "spallsim_version": __version__, "small_n_samples": SMALL_N_SAMPLES}
    with _work_dir(work_dir) as root:
        for version, wanted in (("small", small), ("full", full)):
            if wanted:
                out[version] = {n: run_task_baselines(small_task(n) if version == "small" else n,
                                                      root / f"{n}-{version}", workers=workers, progress=progress,
                                                      cwru_dir=cwru_dir)
                                for n in names}
    out["seconds"] = round(time.perf_counter() - t0, 1)
    if store:
        merged = merged_baselines(stored_baselines(), out)
        write_text_atomic(baselines_path(), json.dumps(merged, indent=None, separators=(",", ":")) + "\n")
    return out


def merged_baselines(stored: dict, new: dict) -> dict:
    """The stored baseline scores with the tasks that ``new`` (a :func:`run_baselines` result of both versions)
    recomputed replaced, in both versions, and every other task's entries kept as they are.

    ``seconds`` and ``spallsim_version`` become the new run's; a stored file whose small version has another size
    than ``new``'s cannot be merged (its other tasks would have to be recomputed too).
    """
    kept = {n for v in ("small", "full") for n in stored.get(v, {}) if n not in new.get(v, {})}
    if kept and stored.get("small_n_samples", new["small_n_samples"]) != new["small_n_samples"]:
        raise ValueError(f"the stored small versions have {stored['small_n_samples']} windows, these "
                         f"{new['small_n_samples']}: recompute every task (spallsim bench baselines --store)")
    out = {**stored, **{k: v for k, v in new.items() if k not in ("small", "full")}}
    for version in ("small", "full"):
        out[version] = {**stored.get(version, {}), **new.get(version, {})}
    return out


@contextlib.contextmanager
def _work_dir(work_dir: str | os.PathLike[str] | None) -> Iterator[Path]:
    if work_dir is not None:
        Path(work_dir).mkdir(parents=True, exist_ok=True)
        yield Path(work_dir)
        return
    with tempfile.TemporaryDirectory(prefix="spallsim-bench-") as tmp:
        yield Path(tmp)


def small_task(name: str | Task) -> Task:
    """The small version of task ``name`` (:data:`SMALL_N_SAMPLES` per part) whose scores are stored too."""
    task = load_task(name)
    return task.with_samples({p: SMALL_N_SAMPLES[p] for p in task.specs})


#: Baselines whose fit depends on the CPU: torch picks its kernels per CPU (ATen's AVX2 / AVX-512 dispatch,
#: oneDNN), and training amplifies their last-bit differences over the epochs into other weights. Their
#: recomputed scores are compared within :data:`METRIC_ATOL` / :data:`METRIC_RTOL`, not their predictions.
CPU_DEPENDENT = ("cnn",)
#: A headline metric in [0, 1] (F1, AUROC) of a CPU-dependent baseline may move by this much: 2 of the small
#: test part's 16 windows, which is 0.125 in accuracy but more in a macro-F1 (two windows the CNN names
#: differently on an SSE2 CPU move `detect`'s from 0.937 to 0.806).
METRIC_ATOL = 0.15
#: An error metric (MAE) of a CPU-dependent baseline may move by this fraction of the stored value.
METRIC_RTOL = 0.25
#: Windows whose stored and recomputed predictions may differ for the other (deterministic) baselines, when the
#: prepared windows are the stored ones bit for bit (``_data_digest``). Where they are not (an older CPU without
#: FMA, another numpy: README, "Reproducibility"), a discrete choice such as the kurtogram's band may flip for a
#: window and move its features, so those baselines are compared by score like the CPU-dependent ones.
MAX_CHANGED_WINDOWS = 1
#: A number differs when |new - stored| > PREDICTION_RTOL (|stored| + the column's median |stored|).
PREDICTION_RTOL = 0.05
#: Event times [s] differ beyond this (a fifth of the events task's tolerance).
EVENT_TIME_ATOL_S = 5e-5


def compare_results(stored: dict, new: dict) -> list[str]:
    """How recomputed baseline results (task -> baseline -> result) differ from stored ones; empty if they agree.

    Status and parameters must be equal. The predictions of at most :data:`MAX_CHANGED_WINDOWS` windows may differ
    (a class, a number beyond :data:`PREDICTION_RTOL`, an event count or time beyond :data:`EVENT_TIME_ATOL_S`);
    of a :data:`CPU_DEPENDENT` baseline, or of any baseline when the task's windows are not the stored ones bit for
    bit (``_data_digest``), the task's headline metric must agree within :data:`METRIC_ATOL` (scores in [0, 1]) or
    :data:`METRIC_RTOL` (errors) instead.
    """
    problems = []
    for task, results in new.items():
        if task not in stored:
            problems.append(f"{task}: no stored scores")
            continue
        if results.get("_task_hash") != stored[task].get("_task_hash"):
            problems.append(f"{task}: the stored scores belong to another task file or manifest")
            continue
        same_windows = results.get("_data_digest") == stored[task].get("_data_digest")
        metric = load_task(task).metric
        for name, r in results.items():
            if name.startswith("_"):
                continue
            s = stored[task].get(name, {"status": "absent"})
            if (r["status"], r.get("params")) != (s["status"], s.get("params")):
                problems.append(f"{task}/{name}: status or parameters differ from the stored ones "
                                f"({s['status']} -> {r['status']})")
            elif r["status"] == "ok" and (name in CPU_DEPENDENT or not same_windows):
                problems += _metric_problem(f"{task}/{name}", metric, s["metrics"], r["metrics"])
            elif r["status"] == "ok":
                changed = _changed_windows(s["predictions"], r["predictions"])
                if len(changed) > MAX_CHANGED_WINDOWS:
                    problems.append(f"{task}/{name}: predictions of {len(changed)} windows differ from the stored ones "
                                    f"(sample_id {', '.join(map(str, changed[:5]))})")
    return problems


def _metric_problem(where: str, metric: str, stored: dict, new: dict) -> list[str]:
    """The headline metric's change beyond the CPU tolerance, as a one-item list (empty within it)."""
    a, b = stored[metric], new[metric]
    bounded = metric not in scoring.LOWER_IS_BETTER
    tolerance = METRIC_ATOL if bounded else METRIC_RTOL * abs(a)
    if abs(b - a) <= tolerance:
        return []
    return [f"{where}: {metric} {b:.4g} differs from the stored {a:.4g} by more than "
            + (f"{METRIC_ATOL:g}" if bounded else f"{METRIC_RTOL:.0%}")]


def _changed_windows(stored: dict, new: dict) -> list[int]:
    ids = stored["sample_id"]
    if new["sample_id"] != ids or set(new) != set(stored):
        return list(ids)
    changed = set()
    for column in (c for c in stored if c != "sample_id"):
        a, b = stored[column], new[column]
        if isinstance(a[0], list):
            changed |= {i for i, x, y in zip(ids, a, b, strict=True)
                        if len(x) != len(y) or np.any(np.abs(np.subtract(x, y)) > EVENT_TIME_ATOL_S)}
        elif isinstance(a[0], str):
            changed |= {i for i, x, y in zip(ids, a, b, strict=True) if x != y}
        else:
            x, y = np.asarray(a, float), np.asarray(b, float)
            tol = PREDICTION_RTOL * (np.abs(x) + np.median(np.abs(x)))
            changed |= set(np.asarray(ids)[np.abs(y - x) > tol].tolist())
    return sorted(changed)


def best_baseline(task: str | Task, stored: dict | None = None) -> tuple[str, float] | None:
    """(name, headline value) of the stored baseline that scores best on ``task``'s headline metric."""
    task = load_task(task)
    stored = stored_baselines(task.version) if stored is None else stored
    best = None
    for name, result in stored.get("full", {}).get(task.name, {}).items():
        if name.startswith("_") or result.get("status") != "ok":
            continue
        value = result["metrics"].get(task.metric)
        if value is not None and (best is None or scoring.is_better(task.metric, value, best[1])):
            best = (name, value)
    return best

"""The benchmark's tasks: frozen, versioned presets (``spallsim/bench/<version>/<task>.toml``).

A task file holds what the task asks (``summary``), its headline metric, the bin edges of its metric-vs-condition
curves, scoring parameters, and the corpus specs of its parts as TOML tables ``[train]`` and ``[test]`` (each a
complete :class:`~spallsim.gen.CorpusSpec`, the form ``spallsim generate`` reads). The ``train`` corpus holds the
``train`` and ``validation`` splits, the ``test`` corpus only ``test``; the two are separate specs with their own
seeds, so that the test may draw operating points, noise levels or sizes the training corpus never holds. A task
scored on real recordings has a ``[real]`` table instead of ``[test]``; a task that cannot be run yet has an
``unavailable`` line saying why.

Sample i of a spec depends on i alone (:mod:`spallsim.gen.spec`), so the first n rows of a task's corpus are the
corpus of the same task with ``n_samples = n``: :func:`load_task` ``n_samples=`` gives such a smaller version,
which is scored and verified against the same frozen manifest.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import json
import tomllib
from dataclasses import dataclass, field
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

from spallsim._validate import check_choice
from spallsim.gen.spec import CorpusSpec

#: The benchmark version this spallsim ships; tasks and their scores are comparable within one version only.
VERSION = "v1"
#: Task names in the order ``bench list`` shows them.
TASK_NAMES = ("detect", "fault-type", "size", "events", "sim2real", "sim2real-type")
#: The corpora a task may have, in generation order.
PARTS = ("train", "test")
#: The prediction columns each task scores: (required, optional).
PREDICTION_COLUMNS = {
    "detect": (("fault",), ("score",)),
    "fault-type": (("fault",), ()),
    "size": (("defect_length_mm",), ("lower_mm", "upper_mm")),
    "events": (("t_entry", "t_exit_impact"), ()),
    "sim2real": (("score",), ()),
    "sim2real-type": (("fault",), ()),
}

#: Baselines per task, in leaderboard order.
BASELINES = {"detect": ("envelope", "cnn"), "fault-type": ("envelope", "cnn", "lines"),
             "size": ("envelope", "cnn", "timing", "passes"), "events": ("timing", "passes"),
             "sim2real": ("envelope", "cnn", "bpfo"), "sim2real-type": ("envelope", "cnn", "lines")}


@dataclass(frozen=True)
class Task:
    """One benchmark task of one version.

    Attributes
    ----------
    name, version : str
        E.g. ``"detect"``, ``"v1"``.
    summary : str
        What the task asks, one line.
    metric : str
        Key of the headline metric in a score's ``metrics`` (``macro_f1``, ``mae_mm``, ``f1``, ``auroc_mean``).
    specs : dict
        Part name (``train``, ``test``) -> :class:`~spallsim.gen.CorpusSpec`; empty when unavailable.
    curves : dict
        Condition column (``snr_db`` [dB], ``rpm`` [rev/min], ``load_n`` [N], ``defect_length_mm`` [mm]) -> bin
        edges of its curve.
    scoring : dict
        Task-specific scoring parameters (``tolerance_ms`` [ms], ``interval_coverage`` [-]).
    real : dict, optional
        For a test on real recordings: ``source`` (``cwru``), the ``healthy`` record and the faulty ``records``.
    unavailable : str, optional
        Why the task cannot be prepared or scored yet; None when it can.
    """

    name: str
    version: str
    summary: str
    metric: str
    specs: dict[str, CorpusSpec] = field(default_factory=dict)
    curves: dict[str, tuple[float, ...]] = field(default_factory=dict)
    scoring: dict[str, Any] = field(default_factory=dict)
    real: dict[str, Any] | None = None
    unavailable: str | None = None

    @property
    def prediction_columns(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The (required, optional) columns of a predictions file, ``sample_id`` aside."""
        return PREDICTION_COLUMNS[self.name]

    @property
    def n_samples(self) -> dict[str, int]:
        """Windows per part, e.g. ``{"train": 320, "test": 240}``."""
        return {p: s.n_samples for p, s in self.specs.items()}

    @property
    def window_s(self) -> float:
        """Window length of every window of the task [s]."""
        return float(self.specs["train"].window.duration_s)

    @property
    def fs_hz(self) -> float:
        """Sampling rate of every window of the task [Hz]."""
        return float(self.specs["train"].window.fs_hz)

    def check_available(self) -> None:
        """Raise a one-line ValueError if the task cannot be run yet."""
        if self.unavailable:
            raise ValueError(f"task {self.name!r} ({self.version}) is not available yet: {self.unavailable}")

    def size_text(self) -> str:
        """The task's size in words, e.g. ``560 windows of 0.5 s (320 train, 240 test)``."""
        if self.unavailable:
            return "-"
        parts = ", ".join(f"{s.n_samples} {p}" for p, s in self.specs.items())
        if self.real:
            parts += f"; test: {self.real['source'].upper()} records {self.real['healthy']} vs "
            parts += "/".join(str(r) for r in self.real["records"])
        total = sum(s.n_samples for s in self.specs.values())
        return f"{total} windows of {self.window_s:g} s ({parts})"

    def with_samples(self, n_samples: int | dict[str, int]) -> Task:
        """The same task with fewer windows: the first ``n_samples`` of each part (see :func:`load_task`)."""
        counts = n_samples if isinstance(n_samples, dict) else {p: n_samples for p in self.specs}
        for part, n in counts.items():
            check_choice("n_samples part", part, list(self.specs))
            if not 1 <= int(n) <= self.specs[part].n_samples:
                raise ValueError(f"n_samples[{part!r}]={n!r} is out of range; valid range is "
                                 f"[1, {self.specs[part].n_samples}] (the frozen corpus' size)")
        specs = {p: s.model_copy(update={"n_samples": int(counts.get(p, s.n_samples))}) for p, s in self.specs.items()}
        return dataclasses.replace(self, specs=specs)

    def is_full(self) -> bool:
        """Whether every part has its frozen size (not a smaller version)."""
        return all(s.n_samples == frozen.n_samples
                   for s, frozen in zip(self.specs.values(), load_task(self.name, self.version).specs.values(),
                                        strict=True))


def _tasks_dir(version: str) -> Traversable:
    return importlib.resources.files("spallsim.bench").joinpath(version)


def list_versions() -> list[str]:
    """Benchmark versions shipped in the package."""
    root = importlib.resources.files("spallsim.bench")
    return sorted(p.name for p in root.iterdir() if p.name.startswith("v") and p.joinpath("detect.toml").is_file())


def load_task(name: str | Task, version: str = VERSION, n_samples: int | dict[str, int] | None = None) -> Task:
    """A benchmark task.

    Parameters
    ----------
    name : str or Task
        ``detect``, ``fault-type``, ``size``, ``events``, ``sim2real`` or ``sim2real-type`` (a close match is
        suggested for a typo);
        a Task is returned as it is (or with ``n_samples`` applied).
    version : str
        Benchmark version (``v1``).
    n_samples : int or dict, optional
        A smaller version for quick runs and tests: the first ``n_samples`` windows of every part, or a dict
        ``{"train": n, "test": m}``. Its rows are those of the full task, so the frozen manifest verifies and
        scores it too.

    Returns
    -------
    Task
    """
    if isinstance(name, Task):
        return name if n_samples is None else name.with_samples(n_samples)
    check_choice("version", version, list_versions())
    check_choice("task", name, TASK_NAMES)
    data = tomllib.loads(_tasks_dir(version).joinpath(f"{name}.toml").read_text(encoding="utf-8"))
    specs = {p: CorpusSpec.from_dict(data[p]) for p in PARTS if p in data}
    task = Task(name=data["name"], version=data["version"], summary=data["summary"], metric=data["metric"],
                specs=specs, curves={k: tuple(float(e) for e in v) for k, v in data.get("curves", {}).items()},
                scoring=data.get("scoring", {}), real=data.get("real"), unavailable=data.get("unavailable"))
    return task if n_samples is None else task.with_samples(n_samples)


def all_tasks(version: str = VERSION) -> list[Task]:
    """Every task of ``version``, in :data:`TASK_NAMES` order."""
    return [load_task(n, version) for n in TASK_NAMES]


def baselines_path(version: str = VERSION) -> Path:
    """The package's stored baseline scores of ``version``."""
    return Path(str(_tasks_dir(version).joinpath("baselines.json")))


def stored_baselines(version: str = VERSION) -> dict:
    """The stored baseline scores (empty ``full`` and ``small`` if none are stored yet; written by
    :func:`spallsim.bench.baselines.run_baselines`)."""
    path = baselines_path(version)
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {"full": {}, "small": {}}

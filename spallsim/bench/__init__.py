"""The benchmark suite: frozen, versioned tasks on labelled synthetic corpora (and real CWRU windows), scored the
same way for everyone.

Each task (:func:`load_task`; ``spallsim/bench/<version>/<task>.toml``) is a frozen corpus spec per part (train,
test), a split design, a metric and stored baseline scores: ``detect``, ``fault-type``, ``size``, ``events``,
``sim2real`` and ``sim2real-type``. :func:`prepare` generates a task's corpus and verifies it against the
frozen manifest shipped in the package (:mod:`spallsim.bench.manifest` documents the tolerance);
:func:`load_split` reads it; :func:`score` scores a predictions file, :func:`evaluate` any scikit-learn
estimator; :func:`run_baselines` recomputes the stored baseline scores.

Scoring needs scikit-learn (the ``ml`` extra), the report matplotlib (``plot``): both are imported when used.
"""

from typing import Any

from spallsim.bench.corpus import freeze, load_split, prepare, verify_task
from spallsim.bench.tasks import TASK_NAMES, VERSION, Task, all_tasks, load_task

_LAZY = {"score": "scoring", "read_predictions": "scoring", "evaluate": "baselines", "run_baselines": "baselines",
         "predictions_of": "baselines", "input_rows": "baselines", "INPUT_COLUMNS": "baselines",
         "write_report": "report"}

__all__ = ["TASK_NAMES", "VERSION", "Task", "all_tasks", "freeze", "load_split", "load_task", "prepare",
           "verify_task", *_LAZY]


def __getattr__(name: str) -> Any:
    # scikit-learn (scoring, baselines) is the optional ml extra: imported when first asked for
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"spallsim.bench.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'spallsim.bench' has no attribute {name!r}")

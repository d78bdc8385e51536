"""Preparing a task's corpus (``spallsim bench prepare``), verifying it against its frozen manifest, reading it.

A prepared task folder holds one spallsim corpus per part, ``DIR/train`` (splits ``train`` and ``validation``)
and ``DIR/test`` (split ``test``), each as ``spallsim generate`` writes it, and ``DIR/task.json`` (the task, its
size and the verification's figures). For a task tested on real recordings, ``DIR/test/data/test-*.parquet``
holds the recordings' windows with their ``sample_id`` (record x 1000 + window index) beside the labels.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa

from spallsim import __version__
from spallsim._validate import check_choice
from spallsim.bench import manifest as mf
from spallsim.bench.tasks import PARTS, Task, load_task
from spallsim.datasets import load, write_table_atomic, write_text_atomic
from spallsim.datasets.verify import own_files, remove_own_files
from spallsim.gen import generate
from spallsim.gen.spec import SPLITS

#: A real record's windows get sample_id = record x RECORD_STRIDE + window index.
RECORD_STRIDE = 1000
_TASK_FILE = "task.json"


def prepare(task: str | Task, out_dir: str | os.PathLike[str], *, workers: int | None = None, progress: bool = True,
            overwrite: bool = False, cwru_dir: str | os.PathLike[str] | None = None,
            verify: bool = True) -> dict[str, Any]:
    """Generate a task's corpus into ``out_dir`` and verify it against the frozen manifest.

    Parameters
    ----------
    task : str or Task
        A task name (:data:`~spallsim.bench.tasks.TASK_NAMES`) or a :class:`Task` (e.g. a smaller version from
        ``load_task(name, n_samples=...)``).
    out_dir : str or os.PathLike
        Task folder: ``train/`` and ``test/`` corpora and ``task.json``. An interrupted run is completed; a folder
        holding another task (or another size of it) is refused unless ``overwrite``.
    workers : int, optional
        Generation workers (default: all cores); the corpus is the same whatever the count.
    progress : bool
        Progress bars.
    overwrite : bool
        Replace whatever ``out_dir`` holds.
    cwru_dir : str or os.PathLike, optional
        The CWRU recordings (sim2real); default :data:`spallsim.datasets.cwru.DEFAULT_DIR`.
    verify : bool
        Check the corpus against the frozen manifest (False only to freeze a new one).

    Returns
    -------
    dict
        What ``task.json`` holds: ``task``, ``version``, ``n_samples`` per part, ``spallsim_version`` and
        ``verification`` (per part: windows, largest and median block-RMS deviation, largest event-time
        difference [s]); empty ``verification`` when not verified.

    Raises
    ------
    ValueError
        The task is not available, the folder holds something else, or the corpus does not match the manifest
        (one line per problem, naming the windows).
    """
    task = load_task(task)
    task.check_available()
    frozen = mf.load_manifest(task) if verify else None
    out = _task_dir(out_dir, task, overwrite)
    for part, spec in task.specs.items():
        folder = out / part
        generate(spec, folder, workers=workers, progress=progress, resume=folder.is_dir() and any(folder.iterdir()))
    if task.real:
        _write_real_part(task, out / "test", cwru_dir)
    info = {"task": task.name, "version": task.version, "n_samples": task.n_samples, "spallsim_version": __version__,
            "verification": verify_task(task, out, frozen) if verify else {}}
    write_text_atomic(out / _TASK_FILE, json.dumps(info, indent=1))
    return info


def _task_dir(out_dir: str | os.PathLike[str], task: Task, overwrite: bool) -> Path:
    """The task folder, created; refuses one holding another task or size unless ``overwrite``."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out={str(out)!r} is a file; give a folder")
    if not out.parent.is_dir():
        raise ValueError(f"out={str(out)!r}: folder {str(out.parent)!r} does not exist")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        info = _read_info(out)
        same = info is not None and (info["task"], info["version"], info["n_samples"]) == (
            task.name, task.version, task.n_samples)
        if info is not None and not same:
            raise ValueError(f"out={str(out)!r} holds task {info['task']!r} ({info['version']}, {info['n_samples']}); "
                             "pass --overwrite to replace it")
        if info is None:
            raise ValueError(f"out={str(out)!r} is not empty and holds no prepared task; give an empty or new folder")
    if overwrite and out.is_dir() and any(out.iterdir()):
        _clear_task_dir(out)
    out.mkdir(exist_ok=True)
    # written first, so that an interrupted run is recognised (and completed) by the next one
    write_text_atomic(out / _TASK_FILE, json.dumps({"task": task.name, "version": task.version,
                                                    "n_samples": task.n_samples, "verification": None}, indent=1))
    return out


def _clear_task_dir(out: Path) -> None:
    """Delete what ``prepare`` wrote in ``out`` (for ``--overwrite``); refuse a folder holding anything else, or a
    link where it writes."""
    foreign = [p.name for p in sorted(out.iterdir()) if p.name not in (_TASK_FILE, *PARTS) or p.is_symlink()]
    files = []
    for name in (p for p in PARTS if p not in foreign and (out / p).exists()):
        if not (out / name).is_dir():
            foreign.append(name)
            continue
        own, other, links = own_files(out / name)
        foreign += [f"{name}/{entry}" for entry in other + links]
        files += own
    if foreign or not (out / _TASK_FILE).is_file():
        what = f"files spallsim did not write ({', '.join(foreign[:3])})" if foreign else f"no {_TASK_FILE}"
        raise ValueError(f"out={str(out)!r} holds {what}; it is no prepared task, refusing to overwrite it")
    (out / _TASK_FILE).unlink()  # first: a half-cleared folder is then no prepared task
    remove_own_files(files)
    for folder in sorted({f.parent for f in files} | {out / p for p in PARTS}, key=lambda f: -len(f.parts)):
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()


def _read_info(out: Path) -> dict | None:
    path = out / _TASK_FILE
    return json.loads(path.read_text()) if path.is_file() else None


def verify_task(task: str | Task, data_dir: str | os.PathLike[str],
                frozen: dict | None = None) -> dict[str, dict[str, Any]]:
    """Check a prepared task folder against the frozen manifest.

    Parameters
    ----------
    task : str or Task
        The task (or a smaller version: its windows are checked against theirs in the manifest).
    data_dir : str or os.PathLike
        Its folder from :func:`prepare`.
    frozen : dict, optional
        The manifest (default the package's).

    Returns
    -------
    dict
        Per part: ``windows``, ``max_deviation``, ``median_deviation`` (block RMS, [-]), ``max_event_dt_s`` [s], and
        ``chaotic``: the few windows whose dynamics alone differ (:func:`spallsim.bench.manifest.chaotic_fraction`).

    Raises
    ------
    ValueError
        One line per problem: labels that differ (exactly compared), signals or events outside the tolerance of
        :mod:`spallsim.bench.manifest`, missing or unexpected windows.
    """
    task = load_task(task)
    frozen = mf.load_manifest(task) if frozen is None else frozen
    summary: dict[str, dict[str, Any]] = {}
    problems: list[str] = []
    for part in frozen["parts"]:
        spec = task.specs.get(part)
        s, p = mf.compare_part(part, frozen["parts"][part], _read_part(data_dir, part),
                               None if spec is None else spec.n_samples)
        summary[part], problems = s, problems + p
    if problems:
        versions = mf.version_differences(frozen)
        hint = [f"versions differ from the manifest's: {', '.join(versions)}; install the pinned ones "
                "(constraints.txt)"] if versions else []
        raise ValueError(f"the corpus in {data_dir} does not match the frozen manifest of {task.name} "
                         f"({task.version}):\n" + "\n".join(problems + hint))
    return summary


def _read_part(data_dir: str | os.PathLike[str], part: str) -> pd.DataFrame:
    folder = Path(data_dir) / part
    if not (folder / "data").is_dir():
        raise ValueError(f"data={str(data_dir)!r} has no {part}/ corpus; run spallsim bench prepare first")
    return load(folder, verify=_verify_level(folder))


def _verify_level(folder: Path) -> str | bool:
    """A generated part is checked against its manifest; the real test part (recordings' windows, no spec and no
    manifest) is not a generated corpus, and the frozen manifest checks its windows instead."""
    return "sizes" if (folder / "spec.toml").is_file() else False


def freeze(task: str | Task, data_dir: str | os.PathLike[str], path: str | os.PathLike[str] | None = None) -> Path:
    """Maintainers: (re)write the frozen manifest of ``task`` from a corpus prepared with ``verify=False``.

    Parameters
    ----------
    task : str or Task
        A full-size task.
    data_dir : str or os.PathLike
        Its prepared folder.
    path : str or os.PathLike, optional
        Where to write it; default the package's ``<version>/manifest-<task>.json``.

    Returns
    -------
    pathlib.Path
        The manifest written.
    """
    task = load_task(task)
    parts = {p: _read_part(data_dir, p) for p in ("train", "test")}
    target = Path(path) if path is not None else mf.manifest_path(task)
    write_text_atomic(target, json.dumps(mf.build_manifest(task, parts), separators=(",", ":")) + "\n")
    return target


def load_split(data_dir: str | os.PathLike[str], split: str, columns: Sequence[str] | None = None) -> pd.DataFrame:
    """The rows of one split of a prepared task folder (shard schema; see :func:`spallsim.datasets.load`).

    Parameters
    ----------
    data_dir : str or os.PathLike
        A folder from :func:`prepare`.
    split : {"train", "validation", "test"}
        ``train`` and ``validation`` come from ``DIR/train``, ``test`` from ``DIR/test``.
    columns : list of str, optional
        Columns to read (default all).
    """
    check_choice("split", split, SPLITS)
    part = "test" if split == "test" else "train"
    folder = Path(data_dir) / part
    if not (folder / "data").is_dir():
        raise ValueError(f"data={str(data_dir)!r} has no {part}/ corpus; run spallsim bench prepare first")
    return load(folder, split, columns, verify=_verify_level(folder))


# --------------------------------------------------------------------------------------------------------------
# Real test windows
# --------------------------------------------------------------------------------------------------------------

def real_test_rows(task: Task, cwru_dir: str | os.PathLike[str] | None = None) -> pd.DataFrame:
    """The real recordings' test windows of ``task``: the healthy and faulty records, cut to the task's window.

    Returns
    -------
    pandas.DataFrame
        :func:`spallsim.models.evaluation.cwru_windows` rows of the task's records, with ``sample_id`` (record x
        :data:`RECORD_STRIDE` + window index) and ``split`` = ``test``, sorted by ``sample_id``.
    """
    from spallsim.datasets.cwru import DEFAULT_DIR
    from spallsim.models.evaluation import cwru_windows

    folder = Path(cwru_dir) if cwru_dir is not None else DEFAULT_DIR
    if not folder.is_dir():
        raise ValueError(f"cwru_dir={str(folder)!r} is not a folder; {task.name} needs the CWRU recordings")
    if task.real is None:
        raise ValueError(f"task {task.name!r} is not tested on real recordings (no [real] table)")
    records = [task.real["healthy"], *task.real["records"]]
    rows = cwru_windows(folder, task.window_s, task.fs_hz)
    rows = rows[rows["record"].isin(records)].reset_index(drop=True)
    missing = sorted(set(records) - set(rows["record"]))
    if missing:
        raise ValueError(f"cwru_dir={str(folder)!r} lacks the records {missing}; {task.name} needs {records}")
    index = rows.groupby("record").cumcount().to_numpy()
    rows.insert(0, "sample_id", rows["record"].to_numpy(np.int64) * RECORD_STRIDE + index)
    rows.insert(1, "split", "test")
    return rows.sort_values("sample_id").reset_index(drop=True)


def _write_real_part(task: Task, folder: Path, cwru_dir: str | os.PathLike[str] | None) -> None:
    rows = real_test_rows(task, cwru_dir)
    (folder / "data").mkdir(parents=True, exist_ok=True)
    signals = np.vstack(rows["signal"].to_list()).astype(np.float32)
    table = pa.Table.from_pandas(rows.drop(columns=["signal"]), preserve_index=False)
    window = pa.FixedSizeListArray.from_arrays(pa.array(signals.ravel()), signals.shape[1])
    write_table_atomic(table.add_column(0, "signal", window), folder / "data" / "test-00000-of-00001.parquet")

"""Reading a generated corpus: pyarrow dataset, pandas, and signals as one 2-D array.

A corpus folder holds ``data/{split}-{i:05d}-of-{n:05d}.parquet`` (Hugging Face's layout), so
``datasets.load_dataset("parquet", data_dir=DIR / "data")`` reads it too. Every reader first checks the folder
against its ``manifest.json`` (``verify="sizes"``: nothing missing, truncated or added; ``"full"``: every checksum;
``False``: no check; :mod:`spallsim.datasets.verify`), so a killed run's partial corpus is never read as whole.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds

from spallsim._validate import check_choice
from spallsim.datasets.verify import check_corpus


def shard_files(corpus_dir: str | os.PathLike[str], split: str | None = None,
                verify: str | bool = "sizes") -> list[Path]:
    """The corpus' shard files, sorted, optionally of one split, after checking the corpus at level ``verify``
    (``"sizes"``, ``"full"`` or ``False``; see :mod:`spallsim.datasets.verify`)."""
    data = Path(corpus_dir) / "data"
    if not data.is_dir():
        raise ValueError(f"corpus_dir={str(corpus_dir)!r} has no data/ folder; is it a spallsim corpus?")
    check_corpus(corpus_dir, verify)
    files = sorted(data.glob("*.parquet"))
    splits = sorted({f.name.split("-")[0] for f in files})
    if split is not None:
        check_choice("split", split, splits)
        files = [f for f in files if f.name.startswith(f"{split}-")]
    return files


def open_dataset(corpus_dir: str | os.PathLike[str], split: str | None = None,
                 verify: str | bool = "sizes") -> ds.Dataset:
    """The corpus (or one split) as a :class:`pyarrow.dataset.Dataset`: lazy, column- and row-group-wise;
    ``verify`` as in :func:`shard_files`."""
    return ds.dataset([str(f) for f in shard_files(corpus_dir, split, verify)], format="parquet")


def signal_matrix(column: pa.Array | pa.ChunkedArray) -> np.ndarray:
    """A ``fixed_size_list<float32>`` column as a 2-D float32 array, without copying per row."""
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    flat = arr.values.to_numpy(zero_copy_only=False)
    return flat.reshape(len(arr), arr.type.list_size)


def load_arrays(corpus_dir: str | os.PathLike[str], split: str | None = None, columns: Sequence[str] | None = None,
                signal: str = "signal", verify: str | bool = "sizes") -> tuple[np.ndarray, pd.DataFrame]:
    """(X, labels): the signals as a 2-D float32 array [windows, samples] and the other columns as pandas;
    ``verify`` as in :func:`shard_files`."""
    table = open_dataset(corpus_dir, split, verify).to_table(columns=_with(columns, signal))
    X = signal_matrix(table.column(signal))
    return X, table.drop_columns([signal]).to_pandas()


def load(corpus_dir: str | os.PathLike[str], split: str | None = None, columns: Sequence[str] | None = None,
         verify: str | bool = "sizes") -> pd.DataFrame:
    """The corpus (or one split) as a DataFrame; ``signal`` (and ``clean``) rows are views of one 2-D array.

    Parameters
    ----------
    corpus_dir : str or os.PathLike
        A folder written by ``spallsim generate``.
    split : str, optional
        ``train``, ``validation`` or ``test``.
    columns : list of str, optional
        Columns to read (default: all).
    verify : {"sizes", "full", False}
        Check the folder against its ``manifest.json`` first (:func:`shard_files`): ``"sizes"`` (cheap: every
        listed shard there with its size and row count, no other), ``"full"`` (every checksum), ``False`` (none).
        A folder without ``manifest.json`` is refused unless ``verify=False``.
    """
    table = open_dataset(corpus_dir, split, verify).to_table(columns=columns)
    windows = [n for n in table.column_names if pa.types.is_fixed_size_list(table.schema.field(n).type)]
    df = table.drop_columns(windows).to_pandas()
    for name in windows:
        df[name] = list(signal_matrix(table.column(name)))  # row views into one array: no per-row copy
    return df


def _with(columns, name):
    return None if columns is None else list(dict.fromkeys([name, *columns]))

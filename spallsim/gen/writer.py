"""Atomic output files: write under a temporary name in the target folder, then rename.

``os.replace`` within one folder (one file system) is atomic, so a reader sees either the old file,
or none, or the complete new one, never a partial write, even if the writer is killed midway.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.fs  # noqa: F401  (pa.fs)
import pyarrow.parquet as pq

if TYPE_CHECKING:
    import pandas as pd


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` only if the block succeeds.

    Parameters
    ----------
    path : str or os.PathLike
        Final file name; its folder must exist.

    Yields
    ------
    pathlib.Path
        Where the block must write the file (a hidden name in the same folder). On an exception
        it is deleted and ``path`` is left untouched.
    """
    path = Path(path)
    # A random name rather than mkstemp: the file is then created by the writer with the usual
    # umask permissions, not mkstemp's 0600.
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)  # the data must be on disk before the rename makes it visible
        finally:
            os.close(fd)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path``, atomically (see :func:`atomic_output`)."""
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_table_atomic(table: pa.Table, path: str | os.PathLike[str], *, filesystem: Any = None,
                       compression: str = "zstd", **parquet_options: Any) -> str | os.PathLike[str]:
    """Write ``table`` to ``path`` as Parquet, atomically.

    Parameters
    ----------
    table : pyarrow.Table
        Data, with any schema metadata it should carry.
    path : str or os.PathLike
        Target file; its folder must exist. An existing file is replaced.
    filesystem : pyarrow.fs.FileSystem, optional
        Where ``path`` lives (a cluster's shared or object store); by default the local disk, with
        an fsync before the rename. Elsewhere the temporary file is moved with ``filesystem.move``.
    compression : str
        Parquet codec.
    **parquet_options
        Passed to :func:`pyarrow.parquet.write_table` (row group size, byte-stream split, ...).

    Returns
    -------
    str or pathlib.Path
        ``path``.
    """
    if filesystem is None:
        with atomic_output(path) as tmp:
            pq.write_table(table, tmp, compression=compression, **parquet_options)
        return Path(path)
    folder, name = str(path).rsplit("/", 1)
    remote_tmp = f"{folder}/.{name}.{secrets.token_hex(4)}.tmp"
    try:
        pq.write_table(table, remote_tmp, filesystem=filesystem, compression=compression, **parquet_options)
        filesystem.move(remote_tmp, str(path))
    finally:
        if filesystem.get_file_info(remote_tmp).type != pa.fs.FileType.NotFound:
            filesystem.delete_file(remote_tmp)
    return path


def markdown_table(df: pd.DataFrame, digits: int = 4) -> str:
    """A DataFrame as a GitHub-flavoured Markdown table, floats to ``digits`` significant digits."""
    cell = lambda v: f"{v:.{digits}g}" if isinstance(v, float) else str(v)
    head = "| " + " | ".join(map(str, df.columns)) + " |"
    rule = "|---" * len(df.columns) + "|"
    return "\n".join([head, rule] + ["| " + " | ".join(cell(v) for v in r) + " |"
                                      for r in df.itertuples(index=False)])

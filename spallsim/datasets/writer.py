"""Atomic output files: write under a temporary name in the target folder, then rename.

``os.replace`` within one folder (one file system) is atomic, so a reader sees either the old file,
or none, or the complete new one, never a partial write, even if the writer is killed midway.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


@contextlib.contextmanager
def atomic_output(path):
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


def write_table_atomic(table: pa.Table, path, *, compression: str = "zstd") -> Path:
    """Write ``table`` to ``path`` as Parquet, atomically.

    Parameters
    ----------
    table : pyarrow.Table
        Data, with any schema metadata it should carry.
    path : str or os.PathLike
        Target file; its folder must exist. An existing file is replaced.
    compression : str
        Parquet codec.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    with atomic_output(path) as tmp:
        pq.write_table(table, tmp, compression=compression)
    return Path(path)

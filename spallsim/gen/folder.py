"""The corpus folder :func:`spallsim.gen.generate` writes: the names spallsim owns there, its ``manifest.json``,
and one shard read back and checked. Generation uses these for ``--resume`` (each finished shard checked against
the plan, its provenance and the manifest's checksum) and ``--overwrite`` (only spallsim's own files deleted);
:mod:`spallsim.datasets.verify` builds the readers' and ``spallsim verify``'s checks of a whole corpus on them.

What spallsim writes into a corpus folder (and so may delete or replace): ``manifest.json``, ``README.md``,
``spec.toml``, ``data/<split>-<i>-of-<n>.parquet``, ``plots/<class>.png`` (``spallsim inspect``), and the hidden
temporaries of :func:`spallsim.gen.writer.atomic_output` beside them. Anything else is foreign.
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from spallsim.gen.schema import content_checksum

MANIFEST, CARD, SPEC, DATA, PLOTS = "manifest.json", "README.md", "spec.toml", "data", "plots"
#: Provenance keys of a shard's schema metadata that must equal the corpus' (the version may differ on resume).
PROVENANCE_KEYS = ("spec_toml", "root_seed", "with_clean", "background")
SHARD_NAME = re.compile(r"(train|validation|test)-\d{5}-of-\d{5}\.parquet")
PLOT_NAME = re.compile(r"[a-z_]+\.png")
_TEMP = r"\.({})\.[0-9A-Za-z_-]+\.tmp"  # atomic_output's hidden name for a file being written


class ShardError(ValueError):
    """A shard that cannot be read completely or is not the one its corpus expects."""


# --------------------------------------------------------------------------------------------------------------
# One shard
# --------------------------------------------------------------------------------------------------------------

def check_shard(path, *, sample_ids=None, provenance: dict | None = None, sha256: str | None = None) -> tuple[int, str]:
    """Read a shard completely and check it is the expected one.

    Parameters
    ----------
    path : str or os.PathLike
        The shard file.
    sample_ids : sequence of int, optional
        The ``sample_id`` column it must hold, in order (the plan's slice for this file).
    provenance : dict, optional
        The corpus' provenance; the shard's schema metadata must agree on :data:`PROVENANCE_KEYS`.
    sha256 : str, optional
        Its content checksum in ``manifest.json``.

    Returns
    -------
    (int, str)
        Its row count and content checksum.

    Raises
    ------
    ShardError
        One line naming the file and what is wrong with it.
    """
    path = Path(path)
    try:
        # page checksums: a flipped byte in a data page fails here even where no manifest exists yet
        table = pq.read_table(path, page_checksum_verification=True)
    except (OSError, pa.ArrowException, ValueError) as err:
        raise ShardError(f"{path}: not a readable Parquet file ({_first_line(err)})") from None
    if sample_ids is not None:
        _check_ids(path, table, np.asarray(sample_ids, np.int64))
    if provenance is not None:
        _check_provenance(path, table.schema, provenance)
    checksum = content_checksum(table)
    if sha256 is not None and checksum != sha256:
        raise ShardError(f"{path}: its content checksum differs from {MANIFEST}; the shard was changed after writing")
    return table.num_rows, checksum


def _check_ids(path: Path, table: pa.Table, expected: np.ndarray) -> None:
    if "sample_id" not in table.column_names:
        raise ShardError(f"{path}: has no sample_id column; not a spallsim shard")
    got = table.column("sample_id").to_numpy()
    if len(got) != len(expected):
        raise ShardError(f"{path}: holds {len(got)} rows; the spec's plan gives this file {len(expected)}")
    if not np.array_equal(got, expected):
        raise ShardError(f"{path}: its sample ids differ from the spec's plan for this file")


def _check_provenance(path: Path, schema: pa.Schema, expected: dict) -> None:
    try:
        meta = json.loads((schema.metadata or {})[b"spallsim"])
    except (KeyError, ValueError):
        raise ShardError(f"{path}: has no spallsim provenance in its schema metadata") from None
    differ = [k for k in PROVENANCE_KEYS if meta.get(k) != expected.get(k)]
    if differ:
        raise ShardError(f"{path}: its provenance ({', '.join(differ)}) differs from the corpus'")


def _first_line(err: BaseException) -> str:
    return (str(err).strip().splitlines() or [type(err).__name__])[0]


# --------------------------------------------------------------------------------------------------------------
# The manifest
# --------------------------------------------------------------------------------------------------------------

def read_manifest(corpus_dir) -> dict | None:
    """``manifest.json`` of a corpus folder, or None where there is none.

    Raises
    ------
    ValueError
        A ``manifest.json`` that is not a spallsim manifest (unreadable JSON, no ``shards`` list, a shard entry
        without ``file`` and ``rows`` or naming a file outside ``data/``).
    """
    path = Path(corpus_dir) / MANIFEST
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("shards"), list):
        raise ValueError(f"{path}: not a spallsim manifest (no shards list)")
    for entry in manifest["shards"]:
        name = entry.get("file") if isinstance(entry, dict) else None
        if not isinstance(name, str) or not _is_shard_path(name) or not isinstance(entry.get("rows"), int):
            raise ValueError(f"{path}: shard entry {entry!r} is not data/<split>-<i>-of-<n>.parquet with its rows")
    return manifest


def _is_shard_path(name: str) -> bool:
    head, _, tail = name.partition("/")
    return head == DATA and SHARD_NAME.fullmatch(tail) is not None


# --------------------------------------------------------------------------------------------------------------
# Whose files? (before generate writes into, or deletes from, a folder)
# --------------------------------------------------------------------------------------------------------------

def _own_names(folder: str) -> re.Pattern:
    """The names spallsim writes in the corpus folder (``""``), ``data`` or ``plots``, with their temporaries."""
    names = {"": r"manifest\.json|README\.md|spec\.toml", DATA: SHARD_NAME.pattern, PLOTS: PLOT_NAME.pattern}[folder]
    return re.compile(f"({names})|{_TEMP.format(names)}")


def own_files(out) -> tuple[list[Path], list[str], list[str]]:
    """Sort the entries of a corpus folder, following no link.

    Returns
    -------
    (list of Path, list of str, list of str)
        The regular files spallsim writes (``data/`` and ``plots/`` contents before the top-level files); the
        foreign entries (relative names); the symbolic links among the names spallsim would write.
    """
    out = Path(out)
    own, foreign, links = [], [], []
    for sub in (DATA, PLOTS):
        path = out / sub
        if path.is_symlink():
            links.append(sub)
        elif path.is_dir():
            _sort_entries(path, _own_names(sub), f"{sub}/", own, foreign, links)
        elif path.exists():
            foreign.append(sub)
    top = [p for p in out.iterdir() if p.name not in (DATA, PLOTS)]
    _sort_entries(out, _own_names(""), "", own, foreign, links, top)
    return own, foreign, links


def _sort_entries(folder: Path, names: re.Pattern, prefix: str, own, foreign, links, entries=None) -> None:
    for path in sorted(folder.iterdir() if entries is None else entries):
        mode = path.lstat().st_mode
        if not names.fullmatch(path.name):
            foreign.append(prefix + path.name)
        elif stat.S_ISLNK(mode):
            links.append(prefix + path.name)
        elif stat.S_ISREG(mode):
            own.append(path)
        else:
            foreign.append(prefix + path.name)


def check_own_folder(out, action: str) -> list[Path]:
    """Refuse a corpus folder holding anything spallsim did not write, or a link where it would write.

    Parameters
    ----------
    out : str or os.PathLike
        An existing, non-empty output folder.
    action : str
        What the caller is about to do (``overwrite``, ``resume``), for the message.

    Returns
    -------
    list of pathlib.Path
        The files spallsim wrote there (:func:`own_files`).

    Raises
    ------
    ValueError
        One line naming the folder and the link, the foreign files, or the missing manifest and spec.
    """
    own, foreign, links = own_files(out)
    where = f"out={str(out)!r}"
    if links:
        target = os.readlink(Path(out) / links[0])
        raise ValueError(f"{where}: {links[0]} is a symbolic link (to {target!r}); spallsim writes only inside the "
                         f"folder and follows no link; refusing to {action}")
    if foreign:
        more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        raise ValueError(f"{where} holds files spallsim did not write ({', '.join(foreign[:3])}{more}); "
                         f"refusing to {action}")
    if not _recognised(Path(out)):
        raise ValueError(f"{where} holds no spallsim corpus (no {MANIFEST} or {SPEC}); refusing to {action}")
    return own


def _recognised(out: Path) -> bool:
    """A corpus (its manifest), or a killed run's folder (its spec.toml, written before any shard)."""
    try:
        manifest = read_manifest(out)
    except ValueError:  # a damaged manifest: the spec.toml beside it may still say whose folder it is
        manifest = None
    return (manifest is not None and "spec_toml" in manifest) or (out / SPEC).is_file()


def remove_own_files(files) -> None:
    """Delete files :func:`check_own_folder` found (the manifest first: a half-cleared folder is then an
    unfinished run, never a corpus that looks whole), then an emptied ``plots/``."""
    files = sorted(files, key=lambda p: (p.name != MANIFEST, p.parent.name != DATA))
    for path in files:
        path.unlink(missing_ok=True)
    for folder in {p.parent for p in files if p.parent.name == PLOTS}:
        if not any(folder.iterdir()):
            folder.rmdir()


def remove_temporaries(out) -> None:
    """Delete a killed run's temporary files: regular files inside the folder only, never through a link."""
    own, _, _ = own_files(out)
    remove_own_files([p for p in own if p.name.endswith(".tmp")])

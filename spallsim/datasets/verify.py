"""Is a corpus folder whole and unaltered? One set of checks for the readers and ``spallsim verify``.

Verification levels (the readers' ``verify=`` argument):

``"sizes"`` (the readers' default, cheap)
    ``manifest.json`` exists; every shard it lists exists with the listed size in bytes and, from its Parquet
    footer, the listed row count; no unlisted shard file lies in ``data/``. Manifests written before sizes were
    recorded are checked by row count only.
``"full"``
    Also reads every shard completely (with Parquet's page checksums): its sample ids must be the spec's plan for
    that file, its provenance (schema metadata) the manifest's, its content checksum the manifest's SHA-256, and
    ``README.md`` (the card) must exist.
``"none"`` (or ``False``)
    No check.

The checks of one shard, of the manifest and of whose files a folder holds are generation's own
(:mod:`spallsim.gen.folder`, whose names are importable from here too); this module checks a whole corpus on them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from spallsim._validate import check_choice
from spallsim.gen.corpus import shard_tasks
from spallsim.gen.folder import (  # noqa: F401  (generation's folder checks, importable from here as before)
    CARD,
    DATA,
    MANIFEST,
    PLOT_NAME,
    PLOTS,
    PROVENANCE_KEYS,
    SHARD_NAME,
    SPEC,
    ShardError,
    check_own_folder,
    check_shard,
    own_files,
    read_manifest,
    remove_own_files,
    remove_temporaries,
)
from spallsim.gen.spec import load_spec

MODES = ("none", "sizes", "full")


def verify_mode(verify) -> str:
    """The level of ``verify``: ``"none"`` (also False or None), ``"sizes"`` (also True) or ``"full"``."""
    if verify is None or verify is False:
        return "none"
    if verify is True:
        return "sizes"
    return check_choice("verify", verify, MODES)


# --------------------------------------------------------------------------------------------------------------
# A corpus
# --------------------------------------------------------------------------------------------------------------

def no_manifest_message(corpus_dir) -> str:
    """The one line refusing a folder without ``manifest.json`` (the readers, ``spallsim verify``)."""
    return (f"corpus_dir={str(corpus_dir)!r} has no {MANIFEST}: an unfinished or foreign corpus; "
            "spallsim generate --resume finishes it, or pass verify=False")


def corpus_problems(corpus_dir, verify="full") -> list[str]:
    """Every problem of a corpus folder at the level ``verify`` (see the module), one line each; empty if intact."""
    mode, root = verify_mode(verify), Path(corpus_dir)
    if mode == "none":
        return []
    if not root.is_dir():
        return [f"corpus_dir={str(root)!r} is not a folder"]
    try:
        manifest = read_manifest(root)
    except ValueError as err:
        return [str(err)]
    if manifest is None:
        return [no_manifest_message(root)]
    problems, intact = _size_problems(root, manifest)
    problems += _stray_problems(root, manifest)
    if mode == "full":
        problems += _full_problems(root, manifest, intact)
    return problems


def check_corpus(corpus_dir, verify="sizes") -> None:
    """Refuse, in one line, a corpus with any problem at level ``verify`` (the readers' check).

    Raises
    ------
    ValueError
        The first problem, with how many more ``spallsim verify`` would list.
    """
    problems = corpus_problems(corpus_dir, verify)
    if len(problems) > 1:
        raise ValueError(f"{problems[0]} (and {len(problems) - 1} more problems; spallsim verify {corpus_dir} "
                         "lists them)")
    if problems:
        raise ValueError(problems[0])


def _size_problems(root: Path, manifest: dict) -> tuple[list[str], list[dict]]:
    """Listed shards missing or of another size or row count; and the entries that passed."""
    problems, intact = [], []
    for entry in manifest["shards"]:
        problem = _size_problem(root / entry["file"], entry)
        if problem:
            problems.append(problem)
        else:
            intact.append(entry)
    return problems, intact


def _size_problem(path: Path, entry: dict) -> str | None:
    if path.is_symlink():
        return f"{path}: is a symbolic link; spallsim writes shards as files"
    if not path.is_file():
        return f"{path}: listed in {MANIFEST} but missing"
    size = path.stat().st_size
    if entry.get("bytes") is not None and size != entry["bytes"]:
        return f"{path}: {size} bytes; {MANIFEST} lists {entry['bytes']}"
    try:
        rows = pq.read_metadata(path).num_rows
    except (OSError, pa.ArrowException, ValueError) as err:
        return f"{path}: its Parquet footer is unreadable ({_first_line(err)})"
    if rows != entry["rows"]:
        return f"{path}: {rows} rows; {MANIFEST} lists {entry['rows']}"
    return None


def _stray_problems(root: Path, manifest: dict) -> list[str]:
    listed = {e["file"] for e in manifest["shards"]}
    data = root / DATA
    found = sorted(f"{DATA}/{p.name}" for p in data.glob("*.parquet")) if data.is_dir() else []
    return [f"{root / f}: a shard file {MANIFEST} does not list (readers would include it)"
            for f in found if f not in listed]


def _full_problems(root: Path, manifest: dict, intact: list[dict]) -> list[str]:
    """The card, the plan against the listing, and every intact-looking shard read completely."""
    problems = [] if (root / CARD).is_file() else [f"{root / CARD}: the dataset card is missing"]
    try:
        planned = planned_ids(manifest["spec_toml"])
    except (KeyError, TypeError, ValueError) as err:
        return [*problems, f"{root / MANIFEST}: its spec_toml is not a valid spec ({_first_line(err)})"]
    listed = {e["file"] for e in manifest["shards"]}
    problems += [f"{root / rel}: the spec plans this shard but {MANIFEST} does not list it"
                 for rel in planned if rel not in listed]
    problems += [f"{root / rel}: listed in {MANIFEST} but the spec plans no such shard"
                 for rel in sorted(listed - set(planned))]
    provenance = {k: manifest.get(k) for k in PROVENANCE_KEYS}
    for entry in intact:
        try:
            check_shard(root / entry["file"], sample_ids=planned.get(entry["file"]), provenance=provenance,
                        sha256=entry.get("sha256"))
        except ShardError as err:
            problems.append(str(err))
    return problems


def planned_ids(spec_toml: str) -> dict[str, np.ndarray]:
    """Relative shard path -> the sample ids the spec's plan puts in it, in order."""
    spec = load_spec(spec_toml)
    return {rel: rows["sample_id"].to_numpy(np.int64) for rel, rows in shard_tasks(spec.plan(), spec.shard_size)}


# --------------------------------------------------------------------------------------------------------------
# spallsim verify
# --------------------------------------------------------------------------------------------------------------

def corpus_report(folder) -> tuple[list[str], str]:
    """The problems of a corpus folder (everything checked) and a summary line for an intact one."""
    root = Path(folder)
    problems = corpus_problems(root, "full")
    if problems:
        return problems, ""
    manifest = read_manifest(root)
    return [], (f"{root}: intact corpus, {sum(e['rows'] for e in manifest['shards'])} windows in "
                f"{len(manifest['shards'])} shards (checksums, row counts and sample ids as the manifest and spec say)")


def _first_line(err: BaseException) -> str:
    return (str(err).strip().splitlines() or [type(err).__name__])[0]

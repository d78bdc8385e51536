"""Saving and loading fitted models: a folder whose reading executes no code from it.

A model folder holds ``model.json`` (what the model is, the corpus it was trained on, its validation metrics, the
spallsim version and the SHA-256 of every other file) and the fitted estimator: scikit-learn objects through
``skops.io`` with an explicit list of trusted types, torch weights through safetensors with the configuration in
JSON. Nothing is unpickled, a file whose checksum differs from ``model.json`` is refused, and so is a skops file
that asks for a type outside :data:`TRUSTED_TYPES`. ``model.json`` carries the SHA-256 of its own canonical content
(sorted keys, compact separators, without that field: :data:`SELF_KEY`), so an edited training domain or class is
refused too; a checksum guards against accidents and careless edits, not against someone who recomputes it.

``save`` replaces only a folder it recognises as a model folder (its ``model.json``) holding nothing but the files
that ``model.json`` lists, and checks that the folder can be created before the caller spends any work.
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import shutil
import tempfile
from pathlib import Path
from typing import Any

from spallsim import __version__
from spallsim._validate import check_output_folder

FORMAT = "spallsim-model"
FORMAT_VERSION = 2  # 2: model.json holds its own checksum (SELF_KEY)
META = "model.json"
#: The field of model.json holding the SHA-256 of the rest of it.
SELF_KEY = "model_json_sha256"
#: The types a skops file may ask for beyond those skops trusts by default (most of scikit-learn's).
TRUSTED_TYPES = (
    "sklearn.tree._tree.Tree",  # the arrays of a fitted decision tree (forests, gradient boosting)
    "spallsim.models.envelope.EnvelopeClassifier",
    "spallsim.models.envelope.EnvelopeFeatures",
    "spallsim.models.envelope.EnvelopeRegressor",
    "spallsim.models.timing_rule.TimingRuleEstimator",
)
#: Estimators stored as JSON configuration plus safetensors weights: class name -> module.
TENSOR_MODELS = {"CNNClassifier": "spallsim.models.cnn", "CNNRegressor": "spallsim.models.cnn"}


class ModelFileError(ValueError):
    """A model folder that is missing, foreign, tampered with or from an incompatible version."""


def save(estimator: Any, model_dir: str | os.PathLike[str], *, metadata: dict | None = None,
         overwrite: bool = False) -> Path:
    """Write a fitted estimator and its metadata to ``model_dir`` (atomically: all or nothing).

    Parameters
    ----------
    estimator
        A fitted spallsim estimator (envelope, CNN or timing rule).
    model_dir : str or os.PathLike
        Folder to create.
    metadata : dict, optional
        JSON-serialisable facts to keep beside it: task, label, training corpus, validation metrics.
    overwrite : bool
        Replace an existing model folder (one holding only what :func:`save` wrote; see
        :func:`check_model_dir`).

    Returns
    -------
    pathlib.Path
        ``model_dir``.
    """
    out = check_model_dir(model_dir, overwrite)  # again: the folder may have changed while the model trained
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        files = _write_estimator(estimator, tmp)
        meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "spallsim_version": __version__,
                "class": type(estimator).__name__, **(metadata or {}),
                "files": {name: _sha256(tmp / name) for name in files}}
        (tmp / META).write_text(json.dumps(_seal(meta), indent=2, allow_nan=False) + "\n")
        _replace(out, tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def check_model_dir(model_dir: str | os.PathLike[str], overwrite: bool = False) -> Path:
    """Refuse, before any work, a model folder :func:`save` could not create or must not replace.

    Parameters
    ----------
    model_dir : str or os.PathLike
        The folder to write.
    overwrite : bool
        Whether an existing model folder may be replaced.

    Returns
    -------
    pathlib.Path
        ``model_dir``.

    Raises
    ------
    ModelFileError
        One line: the folder exists (without ``overwrite``), is a link or a file, is not a spallsim model folder
        or holds files spallsim did not write, or cannot be created where it is asked for.
    """
    out = Path(model_dir)
    where = f"model_dir={str(out)!r}"
    if out.is_symlink():
        raise ModelFileError(f"{where} is a symbolic link (to {os.readlink(out)!r}); give a real folder")
    if out.exists() and not overwrite:
        raise ModelFileError(f"{where} exists; pass overwrite=True (--overwrite) to replace it")
    if out.exists():
        _own_model_files(out)
    check_output_folder("model_dir", out.parent, shown=out)
    return out


def _own_model_files(out: Path) -> list[Path]:
    """The files of a folder save() wrote (model.json and those it lists); refuses anything else in it."""
    where = f"model_dir={str(out)!r}"
    if not out.is_dir():
        raise ModelFileError(f"{where} is a file; give a folder")
    try:
        meta = json.loads((out / META).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        meta = None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelFileError(f"{where} is not a spallsim model folder (no valid {META}); refusing to overwrite")
    listed = {META, *meta.get("files", {})}
    entries = sorted(out.iterdir())
    foreign = [p.name for p in entries if p.name not in listed or p.is_symlink() or not p.is_file()]
    if foreign:
        raise ModelFileError(f"{where} holds files spallsim did not write ({', '.join(foreign[:3])}); "
                             "refusing to overwrite")
    return entries


def _replace(out: Path, new: Path) -> None:
    """Move ``new`` onto ``out``; an old model folder is first moved aside, then only its own files deleted."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.{secrets.token_hex(4)}.old")
        files = _own_model_files(out)
        out.rename(old)
    try:
        new.rename(out)
    except OSError:
        if old is not None:
            old.rename(out)  # the old model stays where it was
        raise
    if old is not None:
        for path in files:
            (old / path.name).unlink()
        old.rmdir()


def _seal(meta: dict) -> dict:
    """``meta`` with :data:`SELF_KEY` set to the checksum of the rest of it."""
    return {**meta, SELF_KEY: _meta_digest(meta)}


def _meta_digest(meta: dict) -> str:
    body = {k: v for k, v in meta.items() if k != SELF_KEY}
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def read_metadata(model_dir: str | os.PathLike[str]) -> dict:
    """``model.json`` of a model folder, after checking its format and every file's checksum."""
    root = Path(model_dir)
    path = root / META
    if not path.is_file():
        raise ModelFileError(f"model_dir={str(root)!r} is not a spallsim model folder (no {META})")
    try:
        meta = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelFileError(f"{path} is not valid JSON: {err}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelFileError(f"{path} is not a spallsim model description (format != {FORMAT!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(f"{path}: format_version={meta.get('format_version')!r} is not supported; "
                             f"valid values are {FORMAT_VERSION} (a model saved before model.json carried its "
                             "own checksum must be trained again)")
    if meta.get(SELF_KEY) != _meta_digest(meta):
        raise ModelFileError(f"{path}: its content differs from its checksum ({SELF_KEY}); {META} was edited "
                             "after saving")
    for name, digest in meta.get("files", {}).items():
        f = root / name
        if Path(name).name != name or not f.is_file():
            raise ModelFileError(f"{root}: file {name!r} listed in {META} is missing")
        if _sha256(f) != digest:
            raise ModelFileError(f"{f}: checksum differs from {META}; the file was changed after saving")
    return meta


def load(model_dir: str | os.PathLike[str]) -> Any:
    """The fitted estimator saved in ``model_dir``; no code from the folder is executed.

    Parameters
    ----------
    model_dir : str or os.PathLike
        A folder written by :func:`save` (``spallsim train``).

    Returns
    -------
    estimator
        The fitted estimator, with ``model_metadata_`` set to the folder's ``model.json``.

    Raises
    ------
    ModelFileError
        For a missing, foreign or tampered folder, or a skops file asking for an untrusted type.
    """
    root = Path(model_dir)
    meta = read_metadata(root)
    name = meta.get("class")
    if name in TENSOR_MODELS:
        est = _load_tensor_model(root, name)
    elif "estimator.skops" in meta["files"]:
        est = _load_skops(root / "estimator.skops")
    else:
        raise ModelFileError(f"{root / META}: class={name!r} is unknown; valid values are "
                             f"{sorted({*TENSOR_MODELS, *(t.rsplit('.', 1)[1] for t in TRUSTED_TYPES)})}")
    est.model_metadata_ = meta
    return est


def _write_estimator(estimator, folder: Path) -> list[str]:
    name = type(estimator).__name__
    if name in TENSOR_MODELS:
        from safetensors.numpy import save_file

        config, arrays = estimator.to_state()
        (folder / "config.json").write_text(json.dumps(config, indent=2, allow_nan=False) + "\n")
        save_file(arrays, str(folder / "weights.safetensors"))
        return ["config.json", "weights.safetensors"]
    import skops.io as sio

    sio.dump(estimator, folder / "estimator.skops")
    _, untrusted = _asked_types(folder / "estimator.skops")
    if untrusted:  # refuse now what load would refuse later
        raise ModelFileError(f"{name} holds types load() would not trust: {untrusted}")
    return ["estimator.skops"]


def _asked_types(path: Path) -> tuple[list[str], list[str]]:
    """The types a skops file asks for beyond skops' defaults, and those of them spallsim does not trust."""
    import skops.io as sio

    try:
        asked = sio.get_untrusted_types(file=path)
    except Exception as err:  # skops raises several types for a corrupt archive
        raise ModelFileError(f"{path} is not a readable skops file: {err}") from None
    return asked, [t for t in asked if t not in TRUSTED_TYPES]


def _load_skops(path: Path):
    import skops.io as sio

    asked, untrusted = _asked_types(path)
    if untrusted:
        raise ModelFileError(f"{path} asks for types spallsim does not trust: {untrusted}; refusing to load it")
    return sio.load(path, trusted=list(asked))


def _load_tensor_model(root: Path, name: str):
    import importlib

    from safetensors.numpy import load_file

    cls = getattr(importlib.import_module(TENSOR_MODELS[name]), name)
    try:
        config = json.loads((root / "config.json").read_text())
        arrays = load_file(str(root / "weights.safetensors"))
    except Exception as err:  # a malformed header raises safetensors' own error type
        raise ModelFileError(f"{root}: cannot read the {name} weights or configuration: {err}") from None
    return cls.from_state(config, arrays)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()

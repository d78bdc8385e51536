"""The public API is typed: spallsim ships py.typed, and what spallsim.gen, spallsim.datasets and spallsim.models
export (those modules that mypy checks, pyproject.toml [tool.mypy]) has every parameter and return annotated."""

import inspect
import tomllib
from pathlib import Path

import pytest

import spallsim
import spallsim.datasets
import spallsim.gen
import spallsim.models

ROOT = Path(__file__).resolve().parents[1]
# exported, but from modules mypy does not check yet (sensor.py, cnn.py, torch_windows.py)
UNTYPED = {"SensorParams", "measure", "CNNClassifier", "CNNRegressor", "Preprocessing", "TorchWindows"}


def _exports():
    for package in (spallsim.gen, spallsim.datasets, spallsim.models):
        for name in package.__all__:
            if name not in UNTYPED:
                yield pytest.param(package, name, id=f"{package.__name__}.{name}")


def _unannotated(fn) -> list[str]:
    sig = inspect.signature(fn)
    missing = [p.name for p in sig.parameters.values()
               if p.name not in ("self", "cls") and p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty and fn.__name__ != "__init__":
        missing.append("return")
    return missing


@pytest.mark.parametrize(("package", "name"), list(_exports()))
def test_exported_functions_and_methods_are_annotated(package, name):
    obj = getattr(package, name)
    if inspect.isfunction(obj):
        assert not _unannotated(obj), f"{name}: {_unannotated(obj)} unannotated"
    elif inspect.isclass(obj):
        if issubclass(obj, BaseException):
            return
        for attr, member in vars(obj).items():
            fn = member.__func__ if isinstance(member, classmethod | staticmethod) else member
            if inspect.isfunction(fn) and (not attr.startswith("_") or attr == "__init__"):
                assert not _unannotated(fn), f"{name}.{attr}: {_unannotated(fn)} unannotated"
    # constants (CATALOG, RECTANGULAR, ...) carry their types in their modules


def test_py_typed_is_shipped_and_the_typed_modules_are_checked():
    assert (Path(spallsim.__file__).parent / "py.typed").is_file()
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in pyproject["tool"]["setuptools"]["package-data"]["spallsim"]
    files = set(pyproject["tool"]["mypy"]["files"])
    for package in (spallsim.gen, spallsim.datasets, spallsim.models):
        for name in package.__all__:
            if name in UNTYPED:
                continue
            module = getattr(getattr(package, name), "__module__", None)
            if module is not None and module.startswith("spallsim."):
                assert module.replace(".", "/") + ".py" in files, f"{name} is defined in {module}, which mypy skips"
    assert "$(VENV)/bin/mypy" in (ROOT / "Makefile").read_text().split("lint:")[1].split("\n\n")[0]

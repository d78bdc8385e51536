"""The public API is typed: spallsim ships py.typed, and what spallsim.gen, spallsim.datasets, spallsim.models and
spallsim.bench export, and every public name of the fully typed modules below, has every parameter and return
annotated; mypy checks the modules they are defined in (pyproject.toml [tool.mypy])."""

import importlib
import inspect
import tomllib
from pathlib import Path

import pytest

import spallsim
import spallsim.bench
import spallsim.datasets
import spallsim.gen
import spallsim.models

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = (spallsim.gen, spallsim.datasets, spallsim.models, spallsim.bench)
# exported, but from a module mypy does not check yet (torch_windows.py)
UNTYPED = {"TorchWindows"}
# typed in full: every public function, and every public method of every public class (its own and those it inherits
# from spallsim's classes), of these modules is annotated. A numba kernel (@nb.njit) is a dispatcher, not a function,
# so it is not looked at: the kernels stay unannotated (numba compiles them from their arguments), and mypy, which
# skips numba, does not check their bodies; none is defined in these modules today.
MODULES = (
    "spallsim._validate", "spallsim.gen.sensor", "spallsim.models.cnn", "spallsim.models.evaluation",
    "spallsim.models.realism", "spallsim.bench", "spallsim.bench.tasks", "spallsim.bench.scoring",
    "spallsim.bench.corpus", "spallsim.bench.manifest", "spallsim.bench.baselines", "spallsim.bench.report",
    "spallsim.bench.cli",
)


def _exports():
    for package in PACKAGES:
        for name in package.__all__:
            if name not in UNTYPED:
                yield pytest.param(package, name, id=f"{package.__name__}.{name}")


def _module_names():
    for module_name in MODULES:
        module = importlib.import_module(module_name)
        for name, obj in vars(module).items():
            if (not name.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
                    and obj.__module__ == module_name):
                yield pytest.param(module, name, id=f"{module_name}:{name}")


def _unannotated(fn) -> list[str]:
    sig = inspect.signature(fn)
    missing = [p.name for p in sig.parameters.values()
               if p.name not in ("self", "cls") and p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty and fn.__name__ != "__init__":
        missing.append("return")
    return missing


def _check_annotated(name: str, obj) -> None:
    if inspect.isfunction(obj):
        assert not _unannotated(obj), f"{name}: {_unannotated(obj)} unannotated"
    elif inspect.isclass(obj):
        if issubclass(obj, BaseException):
            return
        # its own methods and those of the spallsim classes it derives from (CNNClassifier.fit is _CNNBase's)
        for klass in (k for k in obj.__mro__ if k.__module__.startswith("spallsim")):
            for attr, member in vars(klass).items():
                fn = member.__func__ if isinstance(member, classmethod | staticmethod) else member
                fn = fn.fget if isinstance(fn, property) else fn
                if inspect.isfunction(fn) and (not attr.startswith("_") or attr == "__init__"):
                    assert not _unannotated(fn), f"{name}.{attr} ({klass.__name__}): {_unannotated(fn)} unannotated"
    # constants (CATALOG, RECTANGULAR, ...) carry their types in their modules


@pytest.mark.parametrize(("package", "name"), list(_exports()))
def test_exported_functions_and_methods_are_annotated(package, name):
    _check_annotated(name, getattr(package, name))


@pytest.mark.parametrize(("module", "name"), list(_module_names()))
def test_every_public_name_of_the_typed_modules_is_annotated(module, name):
    _check_annotated(name, getattr(module, name))


def _mypy_files() -> set[str]:
    return set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]["files"])


def _module_file(module_name: str) -> str:
    module = importlib.import_module(module_name)
    return str(Path(module.__file__).relative_to(ROOT))


def test_py_typed_is_shipped_and_the_typed_modules_are_checked():
    assert (Path(spallsim.__file__).parent / "py.typed").is_file()
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in pyproject["tool"]["setuptools"]["package-data"]["spallsim"]
    files = _mypy_files()
    for package in PACKAGES:
        assert _module_file(package.__name__) in files, f"{package.__name__} is not checked by mypy"
        for name in package.__all__:
            if name in UNTYPED:
                continue
            module = getattr(getattr(package, name), "__module__", None)
            if module is not None and module.startswith("spallsim."):
                assert _module_file(module) in files, f"{name} is defined in {module}, which mypy skips"
    for module_name in MODULES:
        assert _module_file(module_name) in files, f"{module_name} is typed in full here but mypy skips it"
    assert "$(VENV)/bin/mypy" in (ROOT / "Makefile").read_text().split("lint:")[1].split("\n\n")[0]

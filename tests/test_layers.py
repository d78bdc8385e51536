"""The package's layer order (README, "Layout"): every import of a spallsim module, at the top of a file or inside a
function, ``from . import x`` resolved, goes to the importer's own layer or a lower one; no modules import each other
in a cycle, within a layer either; and only spallsim/plotting.py imports matplotlib (the optional ``plot`` extra).

Read from the source with :mod:`ast`, so nothing is imported: an import that only runs in a rare branch counts too.
"""

from __future__ import annotations

import ast
from collections import deque
from fnmatch import fnmatchcase
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Lowest first; each layer's modules as fnmatch patterns of their dotted names.
LAYERS = (
    ("L0", "private helpers", ("spallsim", "spallsim._*")),  # the package root holds only __version__
    ("L1", "gen", ("spallsim.gen", "spallsim.gen.*")),
    ("L2", "datasets", ("spallsim.datasets", "spallsim.datasets.*")),
    ("L3", "plotting", ("spallsim.plotting",)),
    ("L4", "models", ("spallsim.models", "spallsim.models.*")),
    ("L5", "bench", ("spallsim.bench", "spallsim.bench.*")),
    ("L6", "commands", ("spallsim.reproduce", "spallsim.inspect", "spallsim.cli")),
)
#: Third-party modules only one spallsim module may import.
ONLY_FROM = {"matplotlib": "spallsim.plotting"}
#: Imports allowed although they break a rule, each (importer, imported).
KNOWN_EXCEPTIONS: set[tuple[str, str]] = set()


def layer_of(module: str) -> int | None:
    """Index into :data:`LAYERS` of a spallsim module's layer; None where no pattern names it."""
    return next((i for i, (_, _, patterns) in enumerate(LAYERS) if any(fnmatchcase(module, p) for p in patterns)),
                None)


def module_name(relpath: str) -> str:
    """``spallsim/gen/corpus.py`` -> ``spallsim.gen.corpus``; a package's ``__init__.py`` -> the package."""
    parts = relpath[:-len(".py")].split("/")
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(relpath: str, source: str, modules) -> list[tuple[int, str]]:
    """(line, module) for every import in ``source``: spallsim modules resolved against ``modules`` (``from pkg
    import name`` is pkg.name where that is a module, else pkg), other packages by their top-level name."""
    name = module_name(relpath)
    package = name if relpath.endswith("__init__.py") else name.rpartition(".")[0]
    found = []

    def resolve(target: str) -> str:
        if target != "spallsim" and not target.startswith("spallsim."):
            return target.split(".")[0]
        while target not in modules and "." in target:  # e.g. an attribute in `import_module("a.b").c`
            target = target.rpartition(".")[0]
        return target

    for node in ast.walk(ast.parse(source, relpath)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, resolve(a.name)) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for a in node.names:
                sub = f"{target}.{a.name}"
                found.append((node.lineno, resolve(sub if sub in modules else target)))
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.func, ast.Attribute | ast.Name)
              and (node.func.attr if isinstance(node.func, ast.Attribute) else node.func.id) == "import_module"):
            arg = node.args[0]  # importlib.import_module("spallsim.x") or f"spallsim.x.{name}": its fixed part
            if isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
                arg = arg.values[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                found.append((node.lineno, resolve(arg.value.rstrip("."))))
    return [(line, target) for line, target in dict.fromkeys(found) if target != name]  # once per line


def violations(sources: dict[str, str]) -> list[str]:
    """One line per import against the rules, for modules given as {"spallsim/x.py": source}; then one per known
    exception that no longer occurs."""
    modules = {module_name(rel): rel for rel in sources}
    edges = {m: imports(rel, sources[rel], modules) for m, rel in modules.items()}
    problems, used = [], set()
    for m, rel in sorted(modules.items(), key=lambda kv: kv[1]):
        own = layer_of(m)
        if own is None:
            problems.append(f"{rel}: in no layer; add it to LAYERS in tests/test_layers.py and to README's Layout")
            continue
        for line, target in edges[m]:
            if target in ONLY_FROM and ONLY_FROM[target] != m:
                only = ONLY_FROM[target].replace(".", "/") + ".py"
                problems.append(f"{rel}:{line} imports {target} (only {only} may)")
            if target not in modules or layer_of(target) is None:
                continue
            if layer_of(target) > own:
                if (m, target) in KNOWN_EXCEPTIONS:
                    used.add((m, target))
                    continue
                (lt, nt, _), (lo, no, _) = LAYERS[layer_of(target)], LAYERS[own]
                problems.append(f"{rel}:{line} imports {target} (layer {lt} above {lo}: {nt} above {no})")
    full = {m: {t for _, t in edges[m] if t in modules} for m in modules}
    graph = {m: {t for t in full[m] if (m, t) not in KNOWN_EXCEPTIONS} for m in modules}
    for m, rel in sorted(modules.items(), key=lambda kv: kv[1]):
        for line, target in edges[m]:
            if (m, target) in KNOWN_EXCEPTIONS:
                if _path(full, target, m) is not None:
                    used.add((m, target))
                continue
            back = _path(graph, target, m)
            if back is not None:
                problems.append(f"{rel}:{line} imports {target}, which imports it back (cycle "
                                f"{' -> '.join([m, *back])})")
    problems += [f"known exception {a} -> {b} no longer occurs: remove it from KNOWN_EXCEPTIONS"
                 for a, b in sorted(KNOWN_EXCEPTIONS - used)]
    return problems


def _path(graph, start: str, goal: str) -> list[str] | None:
    """The shortest import chain from ``start`` to ``goal`` (both included), or None."""
    previous, todo = {start: None}, deque([start])
    while todo:
        node = todo.popleft()
        if node == goal:
            chain = []
            while node is not None:
                chain.append(node)
                node = previous[node]
            return chain[::-1]
        for nxt in sorted(graph.get(node, ())):
            if nxt not in previous:
                previous[nxt] = node
                todo.append(nxt)
    return None


def test_readme_states_the_order():
    layout = (ROOT / "README.md").read_text(encoding="utf-8").split("\n## Layout\n")[1].split("\n## ")[0]
    order = " < ".join(", ".join(f"`{p}`" for p in patterns if not p.endswith(".*")) for _, _, patterns in LAYERS)
    assert order in layout, f"README's Layout should state the order as: {order}"


def package_sources() -> dict[str, str]:
    return {p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8")
            for p in sorted((ROOT / "spallsim").rglob("*.py"))}


def test_every_import_follows_the_layer_order():
    problems = violations(package_sources())
    assert not problems, "\n" + "\n".join(problems)


# --- the checker itself ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("added, expected", [
    # upward, inside a function, through a relative import of a package's submodule
    ({"spallsim/gen/_probe.py": "def f():\n    from ..models import spectra\n"},
     "spallsim/gen/_probe.py:2 imports spallsim.models.spectra (layer L4 above L1: models above gen)"),
    # `from . import x` in a package's __init__, and a plain `import a.b`
    ({"spallsim/datasets/_probe/__init__.py": "from . import x\nimport spallsim.bench.tasks\n",
      "spallsim/datasets/_probe/x.py": ""},
     "spallsim/datasets/_probe/__init__.py:2 imports spallsim.bench.tasks (layer L5 above L2: bench above datasets)"),
    # a name from a package (its __init__)
    ({"spallsim/_probe.py": "\nfrom spallsim.gen import Bearing\n"},
     "spallsim/_probe.py:2 imports spallsim.gen (layer L1 above L0: gen above private helpers)"),
    # importlib with a fixed module name
    ({"spallsim/models/_probe.py": "import importlib\nm = importlib.import_module('spallsim.cli')\n"},
     "spallsim/models/_probe.py:2 imports spallsim.cli (layer L6 above L4: commands above models)"),
    # matplotlib outside plotting.py
    ({"spallsim/models/_probe.py": "def f():\n    from matplotlib.ticker import NullFormatter\n"},
     "spallsim/models/_probe.py:2 imports matplotlib (only spallsim/plotting.py may)"),
    # a cycle within a layer, one import of it inside a function
    ({"spallsim/gen/_probe_a.py": "from spallsim.gen import _probe_b\n",
      "spallsim/gen/_probe_b.py": "def f():\n    from . import _probe_a\n"},
     "spallsim/gen/_probe_b.py:2 imports spallsim.gen._probe_a, which imports it back (cycle spallsim.gen._probe_b "
     "-> spallsim.gen._probe_a -> spallsim.gen._probe_b)"),
    # a module no layer names
    ({"spallsim/extra.py": ""}, "spallsim/extra.py: in no layer"),
])
def test_the_checker_catches_a_violation(added, expected):
    sources = package_sources()
    found = violations({**sources, **added})
    assert any(p.startswith(expected) for p in found), "\n".join(found)
    assert not any(p.startswith(expected) for p in violations(sources))


def test_a_stale_known_exception_is_reported(monkeypatch):
    monkeypatch.setattr(__import__(__name__), "KNOWN_EXCEPTIONS", {("spallsim.gen.spec", "spallsim.cli")})
    assert any(p.startswith("known exception spallsim.gen.spec -> spallsim.cli no longer occurs")
               for p in violations(package_sources()))

"""The README's key tables are generated from the code and must not drift from it."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_key_tables_match_the_models():
    spec = importlib.util.spec_from_file_location("readme_tables", ROOT / "scripts" / "readme_tables.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = (ROOT / "README.md").read_text()
    for name, make in mod.TABLES.items():
        assert f"<!-- {name}:start -->\n{make().rstrip()}\n<!-- {name}:end -->" in text, name
    assert mod.render(text) == text, "README tables are stale: run python scripts/readme_tables.py"

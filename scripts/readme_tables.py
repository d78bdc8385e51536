"""Rewrite README.md's key tables from the code (the spec's pydantic models, SensorParams).

    python scripts/readme_tables.py [--check]

``--check`` only reports whether README.md is current (tests/test_readme.py runs it).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from spallsim.gen.sensor import params_table_markdown
from spallsim.gen.spec import spec_table_markdown

README = Path(__file__).resolve().parent.parent / "README.md"
TABLES = {"spec-keys": spec_table_markdown, "sensor-keys": params_table_markdown}


def render(text: str) -> str:
    for name, make in TABLES.items():
        # the table's lines between the markers, however many there were (none at first)
        text = re.sub(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)",
                      lambda m, make=make: m.group(1) + make().rstrip("\n") + "\n" + m.group(2), text, flags=re.S)
    return text


def main() -> int:
    text = README.read_text()
    new = render(text)
    if "--check" in sys.argv:
        return 0 if new == text else 1
    README.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())

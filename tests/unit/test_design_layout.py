"""docs/design.md §2 lists every package and module of the project, so the map stays the territory."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("vehicle", "channel", "coordinator", "shoal")


def _layout() -> str:
    text = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    section = text[text.index("## 2. Layout") : text.index("## 3. ")]
    return section[section.index("```") : section.rindex("```")]


def _modules() -> list[Path]:
    return sorted(
        f.relative_to(ROOT) for pkg in PACKAGES for f in (ROOT / pkg).rglob("*.py") if f.name != "__init__.py"
    )


def test_the_layout_names_every_module() -> None:
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", _layout()))
    missing = [str(m) for m in _modules() if m.stem not in words]
    assert len(_modules()) > 60 and missing == []


def test_the_layout_names_every_sub_package() -> None:
    layout = _layout()
    dirs = sorted({m.parent for m in _modules() if len(m.parts) > 2})
    missing = [str(d) for d in dirs if f"{d.name}/" not in layout]
    assert dirs and missing == []

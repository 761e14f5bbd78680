"""The built-in scenarios shipped with shoal, found by name (``case1``, ``case2``, …)."""

from __future__ import annotations

from pathlib import Path

from coordinator.errors import ScenarioError

BUILTIN_DIR = Path(__file__).resolve().parents[2] / "scenarios"


def resolve_scenario_path(arg: str) -> Path:
    """A file path as given, else ``scenarios/<arg>.toml`` next to the package."""
    p = Path(arg)
    if p.is_file():
        return p
    builtin = BUILTIN_DIR / f"{arg.removesuffix('.toml')}.toml"
    if builtin.is_file():
        return builtin
    names = sorted(f.stem for f in BUILTIN_DIR.glob("*.toml")) if BUILTIN_DIR.is_dir() else []
    raise ScenarioError(
        f"{arg}: no such scenario file, and no built-in scenario of that name (built-in: {names})"
    )

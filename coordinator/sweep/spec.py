"""The sweep file: SWEEP.toml parsed, validated and written back resolved (docs/outputs.md §4).

SWEEP.toml::

    base = "case2"                  # scenario file (relative to this file, or to the working
                                    # directory) or built-in name, as ``shoal run`` takes it
    description = "..."             # optional
    replications = 4                # runs per grid point (default 1): replication k of each point
                                    # (run.replication = k: the base's [vary] draws, run.seed + k)
    [set]                           # fixed overrides, applied to every run (TOML values)
    "run.duration" = 60
    "channel.model" = "acoustic"
    [grid]                          # swept keys, each a non-empty array of values; the runs are
    "channel.drop_prob" = [0.0, 0.2, 0.4]   # the Cartesian product, first key slowest
    "run.seed" = [0, 1]             # the seed key: figures show means and bands over it
    [analysis]
    settle_s = 40.0                 # statistics over settle_s <= t < until_s (default 40 s)
    until_s = "end"                 # s, or "end" (the default): each run's end
    engine = "inprocess"            # or "distributed": one `shoal run`-like run per point
    compare = "channel.drop_prob"   # optional: paired.csv, each value against the first listed

Keys are dotted scenario key paths exactly as ``--set`` takes them (``vehicles.1.comm_period``);
TOML sub-tables (``[grid.channel] drop_prob = [...]``) are the same keys. Unknown sweep keys, empty
grids and a key both set and swept are ``SweepError``, and so is ``run.replication`` in [set] or
[grid] (the sweep sets it) and, with replications > 1, a swept ``run.seed`` (the seed follows the
replication); the grid points' scenarios are built by ``coordinator.sweep.grid.points``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from coordinator.scenario.spec import ScenarioError, toml_value

SEED_KEY = "run.seed"
REPLICATION_KEY = "run.replication"  # set by the sweep on every run: 0 .. replications - 1
ENGINES = ("inprocess", "distributed")
DEFAULT_SETTLE_S = 40.0
TOP_KEYS = ("base", "description", "replications", "set", "grid", "analysis", "provenance")
ANALYSIS_KEYS = ("settle_s", "until_s", "engine", "compare")


class SweepError(ScenarioError):
    """A sweep file is invalid; the message names the key."""


@dataclass(frozen=True)
class SweepSpec:
    """A validated SWEEP.toml (keys and values as given; the scenarios are built by ``points``)."""

    source: str  # the sweep file's name, for messages
    base: Path  # the base scenario file
    base_text: str
    fixed: tuple[tuple[str, Any], ...]  # [set], in file order
    grid: tuple[tuple[str, tuple[Any, ...]], ...]  # [grid], in file order
    settle_s: float = DEFAULT_SETTLE_S
    engine: str = "inprocess"
    description: str = ""
    until_s: float | None = None  # the analysis window's end, s; None: each run's end
    replications: int = 1  # runs per grid point, replication k = 0 .. replications - 1
    compare: str | None = None  # [analysis] compare: a swept key, its first value the baseline

    @property
    def keys(self) -> list[str]:
        return [k for k, _ in self.grid]

    @property
    def size(self) -> int:
        """Grid points (each run ``replications`` times)."""
        return math.prod(len(v) for _, v in self.grid)


def check_replications(n: Any, keys: list[str], where: str) -> int:
    """``n`` as the sweep's replications (an integer >= 1) for the swept ``keys``, or a one-line
    ``SweepError``: with replications > 1 the seed follows the replication, so none is swept."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SweepError(f"{where}: must be an integer >= 1 (runs per grid point), got {n!r}")
    if n > 1 and SEED_KEY in keys:
        raise SweepError(
            f'{where}: {n} replications run each point on run.seed + k (k = 0..{n - 1}): drop "{SEED_KEY}" '
            "from [grid] (set the base seed in [set]), or sweep seeds with replications = 1"
        )
    return n


def with_replications(spec: SweepSpec, n: int) -> SweepSpec:
    """``spec`` run ``n`` times per grid point (``shoal.sweep(..., replications=n)``)."""
    return replace(spec, replications=check_replications(n, spec.keys, "replications"))


def _flatten(table: Mapping[str, Any], where: str, prefix: str = "") -> list[tuple[str, Any]]:
    """``{"channel": {"drop_prob": x}, "run.seed": y}`` → ``[("channel.drop_prob", x), ("run.seed", y)]``."""
    out: list[tuple[str, Any]] = []
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out += _flatten(v, where, key + ".")
        else:
            parts = key.split(".")
            if not all(p.strip() == p and p for p in parts):
                raise SweepError(f"{where}.{key}: not a dotted key path like channel.drop_prob")
            out.append((key, v))
    seen: set[str] = set()
    for k, _ in out:
        if k in seen:
            raise SweepError(f"{where}.{k}: given twice")
        seen.add(k)
    return out


def _same(a: Any, b: Any) -> bool:
    """Equal values (0 and 0.0 are the same value; true and 1 are not)."""
    return bool(a == b) and isinstance(a, bool) == isinstance(b, bool)


def _resolve_base(text: str, sweep_dir: Path) -> Path:
    from coordinator.scenario.builtin import resolve_scenario_path

    local = sweep_dir / text
    if local.is_file():
        return local
    return resolve_scenario_path(text)


def _replications(
    raw: Mapping[str, Any], fixed: list[tuple[str, Any]], grid: list[tuple[str, Any]], source: str
) -> int:
    """The top-level ``replications`` (``check_replications``), with ``run.replication`` in
    neither [set] nor [grid]."""
    for section, items in (("set", fixed), ("grid", grid)):
        if any(k == REPLICATION_KEY for k, _ in items):
            raise SweepError(
                f"{source}: {section}.{REPLICATION_KEY}: the sweep sets each run's replication; "
                "give replications = N at the top level instead"
            )
    return check_replications(raw.get("replications", 1), [k for k, _ in grid], f"{source}: replications")


def parse_sweep(raw: Mapping[str, Any], source: str = "sweep", sweep_dir: Path = Path(".")) -> SweepSpec:
    """Validate a parsed SWEEP.toml table (the scenarios are built and checked by ``points``)."""
    if extra := sorted(set(raw) - set(TOP_KEYS)):
        raise SweepError(f"{source}: top level: unknown keys {extra}; allowed {list(TOP_KEYS)}")
    base_arg = raw.get("base")
    if not isinstance(base_arg, str) or not base_arg:
        raise SweepError(f"{source}: base: a scenario file or built-in name is required, got {base_arg!r}")
    try:
        base = _resolve_base(base_arg, sweep_dir)
    except ScenarioError as exc:
        raise SweepError(f"{source}: base: {exc}") from None
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SweepError(f"{source}: description: must be a string, got {description!r}")
    for section in ("set", "grid", "analysis"):
        if section in raw and not isinstance(raw[section], dict):
            raise SweepError(f"{source}: {section}: must be a table, got {raw[section]!r}")
    fixed = _flatten(raw.get("set", {}), "set")
    grid_items = _flatten(raw.get("grid", {}), "grid")
    if not grid_items:
        raise SweepError(f'{source}: grid: no swept keys; give at least one, e.g. "run.seed" = [0, 1]')
    grid: list[tuple[str, tuple[Any, ...]]] = []
    for key, values in grid_items:
        if not isinstance(values, list):
            raise SweepError(
                f"{source}: grid.{key}: must be an array of values, got {values!r} "
                "(a fixed value goes in [set])"
            )
        if not values:
            raise SweepError(f"{source}: grid.{key}: empty array; give at least one value")
        for i, v in enumerate(values):
            if any(_same(v, w) for w in values[:i]):
                raise SweepError(f"{source}: grid.{key}: value {v!r} listed twice")
        if any(key == k for k, _ in fixed):
            raise SweepError(f"{source}: grid.{key}: also in [set]; a key is either fixed or swept")
        grid.append((key, tuple(values)))
    replications = _replications(raw, fixed, grid, source)
    analysis = raw.get("analysis", {})
    if extra := sorted(set(analysis) - set(ANALYSIS_KEYS)):
        raise SweepError(f"{source}: analysis: unknown keys {extra}; allowed {list(ANALYSIS_KEYS)}")
    settle = analysis.get("settle_s", DEFAULT_SETTLE_S)
    if isinstance(settle, bool) or not isinstance(settle, int | float) or not (0 <= settle < math.inf):
        raise SweepError(
            f"{source}: analysis.settle_s: must be a finite number of seconds >= 0, got {settle!r}"
        )
    until = _until_s(analysis, settle, source)
    engine = analysis.get("engine", "inprocess")
    if engine not in ENGINES:
        raise SweepError(f"{source}: analysis.engine: must be one of {list(ENGINES)}, got {engine!r}")
    compare = _compare(analysis.get("compare"), dict(grid), source)
    try:
        base_text = base.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"{source}: base: cannot read {base}: {exc}") from None
    return SweepSpec(
        source, base, base_text, tuple(fixed), tuple(grid), float(settle), engine, description,
        until, replications, compare,
    )  # fmt: skip


def _until_s(analysis: Mapping[str, Any], settle: float, source: str) -> float | None:
    """``[analysis] until_s``: the analysis window's end, s, after ``settle`` (None: "end", each run's)."""
    until = analysis.get("until_s", "end")
    if until == "end":
        return None
    if isinstance(until, bool) or not isinstance(until, int | float) or not (settle < until < math.inf):
        raise SweepError(
            f'{source}: analysis.until_s: must be "end" or a finite number of seconds > settle_s = '
            f"{settle:g}, got {until!r}"
        )
    return float(until)


def _compare(key: Any, grid: Mapping[str, tuple[Any, ...]], source: str) -> str | None:
    """``[analysis] compare``: None, or a swept key of two values or more other than the seed."""
    if key is None:
        return None
    swept = [k for k in grid if k != SEED_KEY]
    if key in swept and len(grid[key]) >= 2:
        return str(key)
    why = (
        {SEED_KEY: "is the replication axis"}.get(key, "has one value")
        if key in list(grid)
        else "is not swept"
    )
    raise SweepError(
        f"{source}: analysis.compare: {key!r} {why}; compare a swept key of two values or more: {swept}"
    )


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (``path``, or the name of a built-in one)."""
    p = Path(path)
    if not p.is_file():
        from coordinator.scenario.builtin import builtin_dir

        builtin = builtin_dir() / f"{str(path).removesuffix('.toml')}.toml"
        if not builtin.is_file():
            raise SweepError(f"{path}: no such sweep file")
        p = builtin
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{p.name}: not valid TOML: {exc}") from None
    return parse_sweep(raw, p.name, p.parent)


def sweep_toml(spec: SweepSpec, provenance: Mapping[str, str] = {}) -> str:  # noqa: B006 (read only)
    """The resolved sweep (base = "base.toml" next to it, defaults filled in) as TOML."""

    def q(key: str) -> str:
        return toml_value(key)

    lines = ["# shoal sweep, resolved: `shoal sweep sweep.toml` in this directory repeats it", ""]
    lines.append('base = "base.toml"')
    if spec.description:
        lines.append(f"description = {toml_value(spec.description)}")
    lines.append(f"replications = {spec.replications}")
    lines += ["", "[set]"] + [f"{q(k)} = {toml_value(v)}" for k, v in spec.fixed]
    lines += ["", "[grid]"] + [f"{q(k)} = {toml_value(list(v))}" for k, v in spec.grid]
    until = '"end"' if spec.until_s is None else repr(spec.until_s)
    lines += ["", "[analysis]", f"settle_s = {spec.settle_s!r}", f"until_s = {until}"]
    lines += [f"engine = {toml_value(spec.engine)}"]
    lines += [f"compare = {toml_value(spec.compare)}"] if spec.compare is not None else []
    if provenance:
        lines += ["", "[provenance]"] + [f"{k} = {toml_value(v)}" for k, v in provenance.items()]
    return "\n".join(lines) + "\n"

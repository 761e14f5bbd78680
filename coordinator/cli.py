"""``shoal`` command line: run and validate scenarios.

    shoal run SCENARIO [-o RUN_DIR] [--set section.key=value ...]
    shoal validate SCENARIO [--set ...]

SCENARIO is a path to a TOML file or the name of a built-in one (``case1``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from importlib import metadata
from pathlib import Path

import numpy as np

from coordinator.scenario import Scenario, ScenarioError, load, to_toml

BUILTIN_DIR = Path(__file__).resolve().parents[1] / "scenarios"


def resolve_scenario_path(arg: str) -> Path:
    """A file path as given, else ``scenarios/<arg>.toml`` next to the package."""
    p = Path(arg)
    if p.is_file():
        return p
    builtin = BUILTIN_DIR / f"{arg.removesuffix('.toml')}.toml"
    if builtin.is_file():
        return builtin
    names = sorted(f.stem for f in BUILTIN_DIR.glob("*.toml")) if BUILTIN_DIR.is_dir() else []
    raise ScenarioError(f"{arg}: no such scenario file, and no built-in scenario of that name (built-in: {names})")


def _version(pkg: str) -> str:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "unknown"


def with_provenance(sc: Scenario) -> Scenario:
    prov = (
        ("shoal", _version("shoal")),
        ("python", platform.python_version()),
        ("numpy", np.__version__),
        ("created", time.strftime("%Y-%m-%dT%H:%M:%S%z")),
    )
    return replace(sc, provenance=prov)


class ProgressBar:
    """One line on stderr: simulated time, percentage and real-time factor."""

    def __init__(self, label: str, stream: object = None) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()  # type: ignore[attr-defined]
        self._last_pct = -1

    def __call__(self, done: float, total: float) -> None:
        pct = int(100 * done / total) if total else 100
        if not self.tty and pct // 10 == self._last_pct // 10 and pct != 100:
            return  # in logs: one line per 10 %
        self._last_pct = pct
        wall = time.perf_counter() - self.t0
        rtf = done / wall if wall > 0 else 0.0
        bar = "#" * (pct // 4) + "." * (25 - pct // 4)
        line = f"{self.label:<14} [{bar}] {done:6.1f}/{total:.0f} s  {rtf:5.1f}x real time"
        end = "\r" if self.tty and pct < 100 else "\n"
        print(line, end=end, file=self.stream, flush=True)  # type: ignore[call-overload]


def prepare_run_dir(out: Path | None, sc: Scenario) -> Path:
    """Create RUN_DIR; refuse a non-empty one, so no earlier result is overwritten."""
    if out is None:
        out = Path("runs") / f"{sc.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and any(out.iterdir()):
        raise ScenarioError(f"{out}: run directory exists and is not empty; choose another -o")
    (out / "figures").mkdir(parents=True, exist_ok=True)
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from coordinator.case1 import run_case1

    sc = with_provenance(load(resolve_scenario_path(args.scenario), args.set or []))
    run_dir = prepare_run_dir(args.output, sc)
    (run_dir / "scenario.toml").write_text(to_toml(sc), encoding="utf-8")
    print(f"shoal: {sc.name}: {len(sc.vehicles)} vehicle(s), {sc.run.duration:g} s at dt = {sc.run.dt:g} s -> {run_dir}", file=sys.stderr)
    summary = run_case1(sc, run_dir, ProgressBar)
    print(json.dumps(summary, indent=2))
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    sc = load(resolve_scenario_path(args.scenario), args.set or [])
    print(to_toml(sc), end="")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="shoal", description="Formation control of underactuated AUVs (He et al. 2025)")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario and write metrics and figures")
    run.add_argument("scenario", help="scenario TOML file or built-in name (case1)")
    run.add_argument("-o", "--output", type=Path, default=None, help="run directory (default runs/<name>-<time>)")
    run.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario value, e.g. run.duration=30")
    run.set_defaults(func=cmd_run)
    val = sub.add_parser("validate", help="check a scenario and print it fully resolved")
    val.add_argument("scenario")
    val.add_argument("--set", action="append", metavar="KEY=VALUE")
    val.set_defaults(func=cmd_validate)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        rc: int = args.func(args)
        return rc
    except ScenarioError as exc:
        print(f"shoal: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shoal: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.exit(main())

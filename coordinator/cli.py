"""``shoal`` command line: run and validate scenarios.

    shoal run SCENARIO [-o RUN_DIR] [--set section.key=value ...]
    shoal run --resume RUN_DIR
    shoal sweep SWEEP.toml [-o OUT] [-j JOBS] [--engine inprocess|distributed]
    shoal validate SCENARIO [--set ...]

SCENARIO is a path to a TOML file or the name of a built-in one (``case1``).
"""

from __future__ import annotations

import argparse
import json
import platform
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from coordinator.errors import AnalysisInterrupted, ScenarioError

if TYPE_CHECKING:
    from coordinator.engines.options import EngineOptions
    from coordinator.plots.style import FigureStyle

# Only the standard library and coordinator.errors at import: the worker processes a run spawns
# import this module (it is the main module of ``shoal``), and need none of the numerics, Zenoh or
# matplotlib. The commands import what they use.


def cmd_resume(args: argparse.Namespace) -> int:
    """``shoal run --resume RUN_DIR``: finish the interrupted runs of RUN_DIR, then analyse it."""
    from coordinator.engines.pool import bind
    from coordinator.engines.results import RunFailed
    from coordinator.runs.progress import ProgressLine
    from coordinator.runs.resume import resume_run_dir

    given = [opt for opt, v in (("SCENARIO", args.scenario), ("--set", args.set), ("--compare", args.compare),
                                ("--live", args.live)) if v is not None]  # fmt: skip
    if given:
        raise ScenarioError(f"shoal run --resume: {', '.join(given)} cannot be given: the run directory "
                            "says what runs")  # fmt: skip
    run_dir = args.resume
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        summary = resume_run_dir(
            run_dir, lambda engine: engine_options(args, args.engine or engine),
            lambda name: bind(ProgressLine([name], quiet=args.quiet), name), say_of(args), figure_style(args),
        )  # fmt: skip
    except (RunFailed, OSError) as exc:  # OSError: writing trajectories, metrics or figures after the runs
        return report_failure(exc, run_dir)
    except KeyboardInterrupt:
        print(f"shoal: interrupted; `shoal run --resume {run_dir}` continues it", file=sys.stderr)
        return 130
    return print_summary(summary)


def cmd_run(args: argparse.Namespace) -> int:
    """``shoal run SCENARIO``: validate everything, make RUN_DIR, run, analyse
    (``coordinator.runs.command``)."""
    from coordinator.engines.results import RunFailed
    from coordinator.runs.command import check_fits, plan_run, prepare_run_dir, start_run
    from coordinator.runs.progress import ProgressLine
    from coordinator.scenario.builtin import resolve_scenario_path
    from coordinator.scenario.provenance import with_provenance
    from coordinator.scenario.spec import load

    if args.resume is not None:
        return cmd_resume(args)
    if args.scenario is None:
        raise ScenarioError(
            "shoal run: give a SCENARIO (a TOML file or a built-in name), or --resume RUN_DIR"
        )
    overrides = list(args.set or [])
    if args.engine:
        overrides.append(f"run.engine='{args.engine}'")
    sc = with_provenance(load(resolve_scenario_path(args.scenario), overrides))
    opts = engine_options(args, sc.run.engine)
    style = figure_style(args)
    plan = plan_run(sc, args.compare or [])
    check_fits(plan, opts, args.output, args.allow_large)
    run_dir = prepare_run_dir(args.output, sc)  # only once everything is validated: bad input leaves no trace
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM stops children and keeps the log
    try:
        summary = start_run(plan, run_dir, opts, ProgressLine(list(plan.runs), quiet=args.quiet),
                            say_of(args), style)  # fmt: skip
    except (RunFailed, OSError) as exc:  # OSError: writing trajectories, metrics or figures after the runs
        return report_failure(exc, run_dir)
    except AnalysisInterrupted:
        raise
    except KeyboardInterrupt:
        print(f"shoal: interrupted; what was recorded so far is in {run_dir}; "
              f"`shoal run --resume {run_dir}` continues it", file=sys.stderr)  # fmt: skip
        return 130
    return print_summary(summary)


def report_failure(exc: Exception, run_dir: Path) -> int:
    """Say on stderr why a ``shoal run`` failed; returns its exit status, 1. A write error (a full
    disk: ``WriteFailed``, an ``OSError``) is one line, with how to continue once space is freed."""
    from coordinator.engines.results import WriteFailed
    from coordinator.errors import os_error_line

    if isinstance(exc, WriteFailed | OSError):
        why = os_error_line(exc) if isinstance(exc, OSError) else str(exc)
        print(f"shoal: run failed: {why}: free space, then shoal run --resume {run_dir}", file=sys.stderr)
    else:
        print(f"shoal: run failed: {exc}\nshoal: what was recorded is in {run_dir}", file=sys.stderr)
    return 1


def print_summary(summary: dict[str, object]) -> int:
    """Print the summary of ``shoal run`` on stdout; the exit status: 1 if the run finished with
    errors (said on stderr), else 0."""
    print(json.dumps(summary, indent=2))
    if summary.get("errors"):
        print(f"shoal: the run finished with errors: {summary['errors']}", file=sys.stderr)
        return 1
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    """Rebuild trajectories, metrics.json, comparison.md and the figures of RUN_DIR from its logs."""
    from coordinator.runs.analyze import analyze

    if not args.run_dir.is_dir():
        raise ScenarioError(f"{args.run_dir}: no such run directory")
    summary = analyze(args.run_dir, say_of(args), figure_style(args))
    print(json.dumps(summary, indent=2))
    return 1 if summary.get("errors") else 0


def cmd_info(args: argparse.Namespace) -> int:
    """A summary of every run log of RUN_DIR (``coordinator.runs.info``)."""
    from coordinator.runs.info import info

    print("\n".join(info(args.run_dir)))
    return 0


def add_output_arguments(p: argparse.ArgumentParser) -> None:
    """What every command that writes figures takes: how it writes them, and how much it says."""
    p.add_argument(
        "--figure-format", choices=("png", "pdf", "svg"), default="png", help="figures as (default png)"
    )
    p.add_argument("--dpi", type=int, default=110, help="resolution of PNG figures (default 110)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only warnings, errors and the summary")


def add_no_figures_argument(p: argparse.ArgumentParser) -> None:
    """``--no-figures`` of the commands that analyse a run (``FigureStyle.figures``)."""
    p.add_argument(
        "--no-figures", action="store_true",
        help="write metrics, trajectories and views, but no figures (shoal analyze RUN_DIR draws them)",
    )  # fmt: skip


def figure_style(args: argparse.Namespace) -> FigureStyle:
    from coordinator.plots.style import FigureStyle

    try:
        return FigureStyle(args.figure_format, args.dpi, not getattr(args, "no_figures", False))
    except ValueError as exc:
        raise ScenarioError(f"shoal {args.command}: {exc}") from None


def say_of(args: argparse.Namespace) -> Callable[[str], None]:
    """Where a command's status lines go: stderr, or nowhere with ``--quiet``."""
    from coordinator.runs.progress import say_nothing, say_stderr

    return say_nothing if getattr(args, "quiet", False) else say_stderr


def cmd_export(args: argparse.Namespace) -> int:
    """One file per vehicle from each run log of RUN_DIR (``run.mcap``, or ``run-<name>.mcap`` per run)."""
    from coordinator.recording.export import export
    from coordinator.recording.runlog import run_logs

    logs = [p.name for p in run_logs(args.run_dir)]
    if not logs:
        raise ScenarioError(
            f"{args.run_dir}: no run log (*.mcap) here; export needs the directory of a shoal run"
        )
    for name in logs:
        if args.format == "mcap":
            paths = [export_view(args.run_dir / name)]
        else:
            try:
                paths = export(args.run_dir, name, None if len(logs) == 1 else Path(name).stem, args.format)
            except (ValueError, ImportError) as exc:
                raise ScenarioError(str(exc)) from None
        for p in paths:
            print(p)
    return 0


def export_view(log: Path) -> Path:
    """``RUN_DIR/export/<log>.view.mcap``: the viewer-ready log (``recording.view``) of a run log."""
    from coordinator.recording.view import write_view
    from coordinator.runs.analyze import recorded_result

    sc, _, res = recorded_result(log)
    out = log.parent / "export"
    out.mkdir(exist_ok=True)
    return write_view(
        {v: r.traj for v, r in res.vehicles.items()}, res.events, sc.run.rate, out / f"{log.stem}.view.mcap"
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    """A grid of runs over scenario keys: results.csv and figures (``coordinator.sweep.command``)."""
    from coordinator.sweep.command import sweep_command

    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM stops the runs like Ctrl-C
    opts = engine_options(args, "distributed")  # its engine is replaced: the sweep file's, or --engine
    style = figure_style(args)
    return sweep_command(
        args.sweep,
        args.output,
        args.jobs,
        args.engine,
        options=opts,
        style=style,
        quiet=args.quiet,
        allow_large=args.allow_large,
        scheduler=args.scheduler,
        resume=args.resume,
    )


def cmd_compile(args: argparse.Namespace) -> int:
    """Compile the vehicle kernels into the disk cache now (a run would do it at its first start)."""
    from vehicle import compiled
    from vehicle.kernels import prepare_kernels

    if not compiled.JIT:
        print("shoal compile: SHOAL_JIT=0: the kernels run interpreted, there is nothing to compile")
        return 0
    warm = compiled.cache_is_warm()
    seconds = prepare_kernels()
    done = "loaded from" if warm else "compiled into"
    print(f"shoal compile: vehicle kernels {done} {compiled.cache_dir()} in {seconds:.1f} s")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from coordinator.scenario.builtin import resolve_scenario_path
    from coordinator.scenario.spec import load, to_toml

    sc = load(resolve_scenario_path(args.scenario), args.set or [])
    print(to_toml(sc), end="")
    return 0


def cmd_link_budget(args: argparse.Namespace) -> int:
    from channel.budget import channel_budget_csv, parse_ranges
    from coordinator.scenario.builtin import resolve_scenario_path
    from coordinator.scenario.spec import load

    sc = load(resolve_scenario_path(args.scenario), args.set or [])
    try:
        print(channel_budget_csv(sc.channel, parse_ranges(args.range)), end="")
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return 0


def add_engine_arguments(p: argparse.ArgumentParser, engine_help: str) -> None:
    """The engine options, the same for every command that runs simulations (``EngineOptions``)."""
    from coordinator.engines.options import CHECKPOINT_EVERY_S, CLOCKS, ENGINES, HANG_TIMEOUT_S

    p.add_argument("--engine", choices=ENGINES, help=engine_help)
    p.add_argument(
        "--connect", metavar="ENDPOINT", help="join an external Zenoh router, e.g. tcp/127.0.0.1:7447"
    )
    p.add_argument("--clock", choices=CLOCKS, default="lockstep", help="distributed clock")
    p.add_argument(
        "--speed", type=float, default=1.0, help="real-time clock: simulated seconds per wall second"
    )
    p.add_argument(
        "--checkpoint-every", type=float, default=CHECKPOINT_EVERY_S, metavar="S",
        help=f"simulated seconds between the vehicles' checkpoints, which --resume continues from "
        f"(default {CHECKPOINT_EVERY_S:g}; 0: none)",
    )  # fmt: skip
    p.add_argument(
        "--hang-timeout", type=float, default=HANG_TIMEOUT_S, metavar="S",
        help=f"a vehicle that has not acked a window S s after its grant is lost as hung "
        f"(default {HANG_TIMEOUT_S:g})",
    )  # fmt: skip
    p.add_argument(
        "--launch", metavar="PREFIX",
        help="a command prefix for every child process of a distributed run, with {role}, {index} "
        "and {name}, e.g. 'ip netns exec shoal-{name}' (docs/multihost.md)",
    )  # fmt: skip


def engine_options(args: argparse.Namespace, engine: str) -> EngineOptions:
    """The ``EngineOptions`` of the command line, for ``engine``; a bad one is a one-line error."""
    from coordinator.engines.options import EngineOptions

    try:
        return EngineOptions(
            engine, args.connect, args.clock, args.speed, args.hang_timeout, getattr(args, "live", None),
            getattr(args, "quiet", False), args.checkpoint_every, args.launch,
        )  # fmt: skip
    except ValueError as exc:
        raise ScenarioError(f"shoal {args.command}: {exc}") from None


def build_parser() -> argparse.ArgumentParser:
    """The ``shoal`` command line: one sub-command each of run, export, sweep, analyze, info,
    compile, validate and link-budget."""
    ap = argparse.ArgumentParser(
        prog="shoal", description="Formation control of underactuated AUVs (He et al. 2025)"
    )
    ap.add_argument("--version", action="version", version=version_line())
    sub = ap.add_subparsers(dest="command", required=True)
    for add_command in (
        add_run_command, add_export_command, add_sweep_command, add_analyze_command, add_info_command,
        add_compile_command, add_validate_command, add_link_budget_command,
    ):  # fmt: skip
        add_command(sub)
    return ap


Commands = argparse._SubParsersAction  # the sub-command table of ``build_parser``


def add_run_command(sub: Commands) -> None:
    """``shoal run SCENARIO`` and ``shoal run --resume RUN_DIR`` (``cmd_run``)."""
    run = sub.add_parser("run", help="run a scenario and write metrics and figures")
    add_output_arguments(run)
    add_no_figures_argument(run)
    run.add_argument("scenario", nargs="?", help="scenario TOML file or built-in name (case1, case2)")
    run.add_argument(
        "--resume", type=Path, metavar="RUN_DIR",
        help="continue the interrupted or killed run in RUN_DIR from its last checkpoint, then analyse it",
    )  # fmt: skip
    run.add_argument(
        "-o", "--output", type=Path, default=None, help="run directory (default runs/<name>-<time>)"
    )
    run.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override a scenario value, e.g. run.duration=30"
    )
    run.add_argument(
        "--compare", action="append", metavar="LAW-SHAPE",
        help="formation scenarios: also run a speed-law variant, e.g. A-tanh or B-arctan (repeatable)",
    )  # fmt: skip
    add_engine_arguments(run, "override run.engine (default distributed)")
    run.add_argument(
        "--live", nargs="?", const=0, type=int, metavar="PORT",
        help="serve the run to Foxglove (WebSocket, 127.0.0.1; default: any free port); needs shoal[viz]",
    )  # fmt: skip
    run.add_argument(
        "--allow-large", action="store_true",
        help="run even what is estimated beyond this machine's memory, disk or a day of wall time",
    )  # fmt: skip
    run.set_defaults(func=cmd_run)


def add_export_command(sub: Commands) -> None:
    """``shoal export RUN_DIR`` (``cmd_export``)."""
    exp = sub.add_parser("export", help="write the recorded telemetry of a run for other tools")
    exp.add_argument("run_dir", type=Path)
    exp.add_argument(
        "--format", choices=["csv", "parquet", "mcap"], default="csv",
        help="csv (with units.csv), parquet (units in the column metadata) or mcap (the view for Foxglove)",
    )  # fmt: skip
    exp.set_defaults(func=cmd_export)


def add_sweep_command(sub: Commands) -> None:
    """``shoal sweep SWEEP`` and ``shoal sweep --resume OUT`` (``cmd_sweep``)."""
    swp = sub.add_parser("sweep", help="run a grid over scenario keys; write results.csv and figures")
    swp.add_argument(
        "sweep", nargs="?", help="sweep TOML file (base, [set], [grid], [analysis]) or built-in name"
    )
    swp.add_argument(
        "--resume", type=Path, metavar="OUT",
        help="finish the interrupted sweep in OUT: keep its finished runs, run the others",
    )  # fmt: skip
    swp.add_argument(
        "-o", "--output", type=Path, default=None, help="output directory (default runs/sweep-<name>-<time>)"
    )
    swp.add_argument(
        "-j", "--jobs", type=int, default=None,
        help="parallel runs (default: every core in-process, one at a time distributed; with "
        "--scheduler local: the workers)",
    )  # fmt: skip
    swp.add_argument(
        "--scheduler", metavar="ADDRESS",
        help="run on Dask (needs shoal[cluster]): tcp://HOST:PORT of a running scheduler, or local "
        "for a cluster of --jobs workers on this machine",
    )  # fmt: skip
    add_engine_arguments(swp, "override analysis.engine (default inprocess)")
    swp.add_argument(
        "--allow-large", action="store_true",
        help="run even a sweep estimated beyond this machine's memory, disk or a day of wall time",
    )  # fmt: skip
    add_output_arguments(swp)
    swp.set_defaults(func=cmd_sweep)


def add_analyze_command(sub: Commands) -> None:
    """``shoal analyze RUN_DIR`` (``cmd_analyze``)."""
    ana = sub.add_parser(
        "analyze", help="rebuild metrics, comparison and figures of a run directory from its logs"
    )
    ana.add_argument("run_dir", type=Path)
    add_output_arguments(ana)
    add_no_figures_argument(ana)
    ana.set_defaults(func=cmd_analyze)


def add_info_command(sub: Commands) -> None:
    """``shoal info RUN_DIR`` (``cmd_info``)."""
    inf = sub.add_parser(
        "info", help="summarise the run logs of a run directory (vehicles, span, messages, losses)"
    )
    inf.add_argument("run_dir", type=Path)
    inf.set_defaults(func=cmd_info)


def add_compile_command(sub: Commands) -> None:
    """``shoal compile`` (``cmd_compile``)."""
    comp = sub.add_parser("compile", help="compile the vehicle kernels into the disk cache (done once)")
    comp.set_defaults(func=cmd_compile)


def add_validate_command(sub: Commands) -> None:
    """``shoal validate SCENARIO`` (``cmd_validate``)."""
    val = sub.add_parser("validate", help="check a scenario and print it fully resolved")
    val.add_argument("scenario")
    val.add_argument("--set", action="append", metavar="KEY=VALUE")
    val.set_defaults(func=cmd_validate)


def add_link_budget_command(sub: Commands) -> None:
    """``shoal link-budget SCENARIO --range R1,R2,…`` (``cmd_link_budget``)."""
    lb = sub.add_parser(
        "link-budget",
        help="print the sonar equation's terms and the packet error against range (CSV) for a "
        "scenario with [channel.phy]",
    )
    lb.add_argument("scenario")
    lb.add_argument("--set", action="append", metavar="KEY=VALUE")
    lb.add_argument("--range", required=True, metavar="R1,R2,...", help="ranges in m, comma-separated")
    lb.set_defaults(func=cmd_link_budget)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        rc: int = args.func(args)
        return rc
    except ScenarioError as exc:  # one line that starts with what is wrong (file, option or directory)
        print(str(exc).replace("\n", " "), file=sys.stderr)
        return 2
    except AnalysisInterrupted as exc:
        print(f"shoal: interrupted during the analysis; every run log is complete: "
              f"`shoal analyze {exc.run_dir}` finishes it", file=sys.stderr)  # fmt: skip
        return 130
    except KeyboardInterrupt:
        print("shoal: interrupted", file=sys.stderr)
        return 130


def version_line() -> str:
    """``shoal 0.1.0 (Python 3.11.7, numpy …, numba …, eclipse-zenoh …)``, from package metadata only."""
    from importlib import metadata

    def v(pkg: str) -> str:
        try:
            return metadata.version(pkg)
        except metadata.PackageNotFoundError:
            return "not installed"

    deps = ", ".join(f"{p} {v(p)}" for p in ("numpy", "numba", "eclipse-zenoh"))
    return f"shoal {v('shoal')} (Python {platform.python_version()}, {deps})"


if __name__ == "__main__":
    sys.exit(main())

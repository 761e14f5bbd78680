"""``shoal sweep SWEEP.toml``: the command (docs/design.md §7, docs/outputs.md §4).

A sweep is a grid over any scenario keys (loss probability × delay × burst length × comm period ×
seeds, …). Every grid point is one formation run of the base scenario with the ``[set]`` overrides
and that point's values (``replications = N``: N runs, replication k on ``run.replication = k``,
``coordinator.sweep.grid``); the runs go to an executor (``coordinator.engines.pool``: spawned
processes of this machine by default, or with ``--scheduler`` the workers of a Dask cluster,
``coordinator.engines.cluster``), each returning one small row of metrics computed over the
analysis window [``settle_s``, ``until_s``) (``coordinator.sweep.window``; no trajectories).

The sweep file: ``coordinator.sweep.spec``; the grid: ``coordinator.sweep.grid``; a point's row:
``coordinator.sweep.metrics``; where the runs go: ``coordinator.sweep.placement``.

OUT (``-o``, refused if not empty): ``results.csv`` (one row per run: ``run``, the swept values,
``replication``, ``seed``, then the metrics of ``METRIC_DOC``; the columns are fixed before any
run, ``columns``), ``sweep.toml`` (the resolved sweep: ``base = "base.toml"``, every default
filled in; ``shoal sweep OUT/sweep.toml`` repeats the sweep), ``base.toml`` (the base scenario
file as read), ``aoi_samples.npz`` (per run, the followers' age of information in
the analysis window, at most ``AOI_SAMPLES_MAX`` samples), ``summary.csv`` (per grid point, every
metric's mean, standard deviation and 95 % t interval over the replications) and, with
``[analysis] compare``, ``paired.csv`` (``coordinator.sweep.summary``), ``figures/``
(``coordinator.plots.sweep``) and, for the distributed engine, ``runs/<run>/`` with each run's
log. A row lands in results.csv as its run finishes (``coordinator.sweep.results``);
``shoal sweep --resume OUT`` keeps the finished rows of an interrupted sweep and runs the others.
"""

from __future__ import annotations

import io
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from coordinator.engines.options import EngineOptions
from coordinator.plots.style import FigureStyle
from coordinator.plots.workers import FigureWorkers
from coordinator.scenario.size import check, sweep_size
from coordinator.sweep.grid import Point, columns, points
from coordinator.sweep.metrics import PointResult
from coordinator.sweep.placement import Placement, placement, run_sweep
from coordinator.sweep.results import RESULTS, ResultsFile, appending, finish, read_finished
from coordinator.sweep.spec import (
    ENGINES,
    SweepError,
    SweepSpec,
    load_sweep,
    sweep_toml,
    with_replications,
)
from coordinator.sweep.summary import point_keys, write_summary
from coordinator.sweep.window import AnalysisWindow, check_window, resolved_until, sparse_warning


class SweepProgress:
    """One status line for the whole sweep: runs finished of N, simulated seconds per wall second, ETA.

    Called as ``progress(run, done, total)``. On a terminal the line is redrawn in place; in a log a
    line is written when a run finishes (at most about 20 lines per sweep).
    """

    def __init__(self, labels: Sequence[str], stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.frac = dict.fromkeys(labels, 0.0)
        self.sim = dict.fromkeys(labels, 0.0)
        self.t0 = time.perf_counter()
        self.tty = self.stream.isatty()
        self._printed = -1

    def __call__(self, name: str, done: float, total: float) -> None:
        self.frac[name] = min(1.0, done / total) if total > 0 else 1.0
        self.sim[name] = done
        n = len(self.frac)
        finished = sum(f >= 1.0 for f in self.frac.values())
        step = max(1, n // 20)
        if not self.tty and (finished == self._printed or (finished % step and finished != n)):
            return
        self._printed = finished
        wall = time.perf_counter() - self.t0
        frac = sum(self.frac.values()) / n
        eta = f"ETA {wall * (1 - frac) / frac:5.0f} s" if 0.05 <= frac < 1 else " " * 9
        bar = "#" * int(25 * frac) + "." * (25 - int(25 * frac))
        rate = sum(self.sim.values()) / wall if wall > 0 else 0.0
        line = f"[{bar}] {finished}/{n} runs  {rate:6.1f} sim-s per wall-s  {wall:6.1f} s  {eta}"
        end = "\n" if finished == n or not self.tty else "\r"
        print(line, end=end, file=self.stream, flush=True)


def prepare_out_dir(out: Path | None, spec: SweepSpec) -> Path:
    """Create OUT; refuse a non-empty one, so no earlier result is overwritten."""
    if out is None:
        out = Path("runs") / f"sweep-{Path(spec.source).stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise SweepError(f"{out}: output directory exists and is not empty; choose another -o")
    (out / "figures").mkdir(parents=True, exist_ok=True)
    return out


def resumed_sweep(out: Path) -> Path:
    """The sweep.toml of the sweep output directory ``out`` (``--resume``); a one-line error if
    there is none."""
    if not out.is_dir():
        raise SweepError(f"--resume {out}: no such directory")
    if not (out / "sweep.toml").is_file():
        raise SweepError(
            f"--resume {out}: no sweep.toml here; --resume needs the output directory of a shoal sweep"
        )
    return out / "sweep.toml"


def _sweep_spec(
    path: str | Path | None,
    resume: Path | None,
    engine: str | None,
    options: EngineOptions | None,
    replications: int | None = None,
) -> tuple[SweepSpec, EngineOptions]:
    """The sweep to run (the file ``path``, or the sweep.toml of ``resume``) with ``engine`` and
    ``replications`` if given, and the engine options of its runs."""
    if resume is not None and path is not None:
        raise SweepError("shoal sweep --resume: SWEEP cannot be given: the output directory says what runs")
    if resume is None and path is None:
        raise SweepError("shoal sweep: give a SWEEP file, or --resume OUT")
    spec = load_sweep(resumed_sweep(resume) if resume is not None else str(path))
    if replications is not None:
        spec = with_replications(spec, replications)
    if engine is not None:
        if engine not in ENGINES:
            raise SweepError(f"--engine: must be one of {list(ENGINES)}, got {engine!r}")
        spec = replace(spec, engine=engine)
    try:
        return spec, replace(options or EngineOptions(), engine=spec.engine)
    except ValueError as exc:
        raise SweepError(f"shoal sweep: {exc}") from None


def _start_out(out: Path | None, spec: SweepSpec, pts: Sequence[Point]) -> Path:
    """A new OUT holding base.toml and the resolved sweep.toml."""
    from dataclasses import replace

    from coordinator.scenario.provenance import with_provenance

    out = prepare_out_dir(out, spec)
    provenance = dict(with_provenance(replace(pts[0].scenario, provenance=())).provenance)
    (out / "base.toml").write_text(spec.base_text, encoding="utf-8")
    (out / "sweep.toml").write_text(sweep_toml(spec, provenance), encoding="utf-8")
    return out


def _run_into(
    table: ResultsFile,
    todo: Sequence[Point],
    spec: SweepSpec,
    opts: EngineOptions,
    where: Placement,
    progress: SweepProgress,
    rows: dict[str, dict[str, Any]],
    aoi: dict[str, np.ndarray],
) -> None:
    """Run ``todo``; each run's row and AoI samples land in ``table``, ``rows`` and ``aoi`` as it
    finishes."""
    by_label = {p.label: p for p in todo}

    def landed(label: str, res: PointResult) -> None:
        rows[label] = {"run": label, **by_label[label].cells, **res.row}
        aoi[label] = res.aoi
        table.add(label, rows[label], res.aoi)
        duration = by_label[label].scenario.run.duration
        progress(label, duration, duration)  # a run lost with its worker has ended too

    window = AnalysisWindow(spec.settle_s, spec.until_s)
    run_sweep(todo, window, table.out, opts, where.executor, progress, landed)


def sweep_command(
    path: str | Path | None,
    out: Path | None = None,
    jobs: int | None = None,
    engine: str | None = None,
    stream: TextIO | None = None,
    options: EngineOptions | None = None,
    style: FigureStyle | None = None,
    quiet: bool = False,
    allow_large: bool = False,
    scheduler: str | None = None,
    resume: Path | None = None,
) -> int:
    """``shoal sweep``: ``sweep_run`` (the same arguments), then its summary printed as JSON on
    stdout; 0 if every run succeeded, else 1."""
    summary = sweep_run(
        path, out, jobs, engine, stream, options, style, quiet, allow_large, scheduler, resume
    )
    print(json.dumps(summary, indent=2))
    return 1 if summary["failed"] else 0


# long: the command's steps in the order a user sees them (check, size, start, run, finish, report)
def sweep_run(
    path: str | Path | None,
    out: Path | None = None,
    jobs: int | None = None,
    engine: str | None = None,
    stream: TextIO | None = None,
    options: EngineOptions | None = None,
    style: FigureStyle | None = None,
    quiet: bool = False,
    allow_large: bool = False,
    scheduler: str | None = None,
    resume: Path | None = None,
    replications: int | None = None,
) -> dict[str, Any]:
    """Validate everything, run, write OUT; returns the summary (``out``, ``runs``, ``columns``,
    ``window``: the analysis window ``{"settle_s", "until_s"}``, ``wall_s``, ``results``: the path
    of results.csv, ``tables``: those of summary.csv and paired.csv, ``figures``, ``failed``: {run:
    error}). A window whose leader's messages are few, or cannot be known ahead, is one warning line
    (``coordinator.sweep.window``).
    Status lines go to ``stream`` (default stderr), none with ``quiet``; failed runs are said there too.
    ``engine`` overrides ``[analysis] engine``; ``options``: the other engine options (router,
    clock, hang timeout), for every run of the sweep; ``scheduler``: run on Dask (``placement``);
    ``resume``: the output directory of an interrupted sweep (then no ``path``, no ``out``), whose
    finished runs are kept and the others run; ``replications``: runs per grid point, instead of
    the file's ``replications``; a sweep estimated beyond the machine
    (``coordinator.scenario.size``) is refused unless ``allow_large``."""
    from coordinator.plots import sweep as sweep_plots

    err = stream if stream is not None else sys.stderr
    if resume is not None and out is not None:
        raise SweepError("shoal sweep --resume: -o cannot be given: the results go back into the directory")
    spec, opts = _sweep_spec(path, resume, engine, options, replications)
    pts = points(spec)  # every scenario checked before anything is written or run
    window = resolved_until(AnalysisWindow(spec.settle_s, spec.until_s), pts)
    check_window(window, pts, spec.source)
    spec = replace(spec, until_s=window.until_s)  # stated in the resolved sweep.toml
    cols = columns(spec.keys, pts)
    kept = {} if resume is None else read_finished(resume, cols, {p.label: p.cells for p in pts})
    todo = [p for p in pts if p.label not in kept]
    where = placement(scheduler, jobs, spec.engine, len(todo))
    if todo and not allow_large:
        size = sweep_size([p.scenario for p in todo], spec.engine, where.jobs)
        check(todo[0].scenario, size, resume or out or Path("runs"), sweep=True)
    out = resume if resume is not None else _start_out(out, spec, pts)
    info = io.StringIO() if quiet else err  # --quiet: failures and the summary only
    again = "" if resume is None else f" (resumed: {len(kept)} finished run(s) kept)"
    if (sparse := sparse_warning(window, todo)) is not None:
        print(sparse, file=err)
    until = "the end" if window.until_s is None else f"{window.until_s:g} s"
    reps = f" x {spec.replications} replications" if spec.replications > 1 else ""
    print(
        f"shoal: sweep {spec.source}: {len(todo)} runs of {spec.base.name} over {spec.keys}{reps}{again}, "
        f"{spec.engine} engine, {where.words}, statistics from {spec.settle_s:g} s to {until} -> {out}",
        file=info,
    )
    rows = {label: row for label, (row, _) in kept.items()}
    aoi = {label: samples for label, (_, samples) in kept.items()}
    t0 = time.perf_counter()
    with FigureWorkers(style=style) as workers:  # started now: their matplotlib import overlaps the runs
        with appending(out, cols, [rows[p.label] for p in pts if p.label in rows]) as table:
            try:
                progress = SweepProgress([p.label for p in todo], info)
                _run_into(table, todo, spec, opts, where, progress, rows, aoi)
            except KeyboardInterrupt:
                print(f"shoal: sweep interrupted: {len(rows)} of {len(pts)} runs are in {out / RESULTS}; "
                      f"`shoal sweep --resume {out}` runs the others", file=err)  # fmt: skip
                raise
        wall = time.perf_counter() - t0
        grid_rows = [rows[p.label] for p in pts]
        samples = {p.label: aoi[p.label] for p in pts}
        finish(out, grid_rows, cols, samples)
        compare = None if spec.compare is None else (spec.compare, dict(spec.grid)[spec.compare])
        summary, tables = write_summary(out, grid_rows, cols, spec.keys, compare)
        grid = [(k, v) for k, v in spec.grid if k in point_keys(spec.keys)]
        drawing = workers.submit(
            sweep_plots.sweep_figures(grid_rows, summary, grid, samples, out / "figures")
        )
        figures = [f.result() for f in drawing]
    failed = {r["run"]: r["error"] for r in grid_rows if r["error"]}
    for label, msg in failed.items():
        print(f"shoal: run {label} failed: {msg}", file=err)
    print(
        f"shoal: wrote {out / RESULTS} ({len(grid_rows)} rows), {', '.join(p.name for p in tables)} "
        f"and {len(figures)} figures in {wall:.1f} s",
        file=info,
    )
    return {
        "out": str(out), "runs": len(grid_rows), "columns": cols, "window": window.as_dict(),
        "wall_s": round(wall, 1), "results": str(out / RESULTS), "tables": [str(p) for p in tables],
        "figures": [str(f) for f in figures], "failed": failed,
    }  # fmt: skip

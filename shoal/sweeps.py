"""Sweeps: a grid of formation runs over scenario keys, as ``shoal sweep`` runs it, returned as
the rows of its ``results.csv``."""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from shoal.errors import as_the_command_line_says

if TYPE_CHECKING:
    import pandas as pd


def sweep(
    spec_or_path: str | os.PathLike[str],
    *,
    jobs: int | None = None,
    replications: int | None = None,
    out: str | os.PathLike[str] | None = None,
    progress: bool = False,
) -> pd.DataFrame:
    """Run the sweep file ``spec_or_path`` (a TOML path, or a built-in sweep's name such as
    ``sweep_loss_delay``) as ``shoal sweep SWEEP -o OUT -j JOBS`` does, and return its
    ``results.csv`` as a DataFrame: one row per run (grid point by grid point in grid order, each
    point's replications in order), the columns ``run``, the swept keys, ``replication`` (k =
    0..N-1), ``seed`` (the run's run.seed: the base seed + k), then the metrics (docs/outputs.md §4;
    ``wall_s`` in s; ``error`` is empty for a run that succeeded, else why it failed; any other
    empty cell is NaN).

    ``jobs``: parallel runs (default: every core for the in-process engine). ``out``: the output
    directory, new or empty, which keeps results.csv, the figures and the resolved sweep.toml;
    None: a temporary one, removed once results.csv is read. ``progress``: the status lines on
    stderr. ``replications``: runs per grid point (an integer >= 1), instead of the file's
    top-level ``replications`` (default 1); replication k of every point takes the base
    scenario's ``[vary]`` draws of replication k and the seed run.seed + k (common random
    numbers; docs/design.md §9.1), and a swept ``run.seed`` is refused with more than one. Bad
    input raises ``ScenarioError`` with the line the command line prints, before anything runs."""
    import pandas as pd

    from coordinator.engines.options import EngineOptions
    from coordinator.plots.style import FigureStyle
    from coordinator.sweep.command import sweep_run

    with tempfile.TemporaryDirectory(prefix="shoal-sweep-") as tmp, as_the_command_line_says():
        summary = sweep_run(
            os.fspath(spec_or_path), Path(out) if out is not None else Path(tmp) / "sweep", jobs,
            stream=None if progress else io.StringIO(), options=EngineOptions(quiet=not progress),
            style=FigureStyle(), quiet=not progress, replications=replications,
        )  # fmt: skip
        table = pd.read_csv(summary["results"])
        table["error"] = ["" if pd.isna(e) else str(e) for e in table["error"]]  # "": the run succeeded
        return table

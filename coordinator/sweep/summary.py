"""The statistics of a sweep's replications: ``OUT/summary.csv`` and ``OUT/paired.csv``
(docs/outputs.md §4).

A *grid point* is one combination of the swept values other than the replication axis; its
*replications* are the runs that differ only in the replication axis: the ``replication`` column
when results.csv has one, and a swept ``run.seed`` (the seeds listed in ``[grid]``). A run is
identified within its grid point by its values on that axis (its *replication id*).

``summary.csv``: one row per grid point, in grid order: the point's swept values, ``n`` (its
runs that succeeded), ``n_failed`` (its runs with an error, left out of every statistic), then for
every metric column of results.csv ``<metric>_mean``, ``<metric>_std`` (ddof = 1),
``<metric>_ci_low``, ``<metric>_ci_high``: the 95 % Student t interval of the mean
(``coordinator.studies.statistics.MeanCI``). A metric a run does not have (an empty cell, NaN) is
left out of that metric's statistics; n = 1 gives a NaN standard deviation and interval.

``paired.csv`` (``[analysis] compare = KEY``): the first value of KEY listed in ``[grid]`` is the
baseline; for every other value v and every combination of the other swept keys, the runs of v and
of the baseline with the same replication id are paired (both successful), and for every metric the
differences d_r = x_r(v) − x_r(baseline) give ``<metric>_diff_mean``, ``<metric>_diff_ci_low``,
``<metric>_diff_ci_high`` (the t interval of the mean of the d_r). Columns: the swept values
(KEY holding v), ``baseline`` (KEY's first value), ``n`` (pairs), ``n_failed`` (replication ids of
v or the baseline without a successful partner), then the metrics'.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from coordinator.studies.statistics import MeanCI
from coordinator.sweep.results import csv_value, write_table
from coordinator.sweep.spec import SEED_KEY

SUMMARY = "summary.csv"
PAIRED = "paired.csv"
#: The columns a sweep with replications adds after the swept keys.
REPLICATION = "replication"
SEED = "seed"
#: The columns of results.csv that are not metrics (besides the swept keys).
NOT_METRICS = ("run", REPLICATION, SEED, "wall_s", "error")
STATS = ("mean", "std", "ci_low", "ci_high")
DIFF_STATS = ("diff_mean", "diff_ci_low", "diff_ci_high")

Row = Mapping[str, Any]


def replication_keys(columns: Sequence[str]) -> list[str]:
    """The columns of results.csv that tell a grid point's replications apart."""
    return [c for c in (REPLICATION, SEED_KEY) if c in columns]


def point_keys(keys: Sequence[str]) -> list[str]:
    """The swept keys that make a grid point (every one but the replication axis)."""
    return [k for k in keys if k not in (REPLICATION, SEED, SEED_KEY)]


def metric_names(columns: Sequence[str], keys: Sequence[str]) -> list[str]:
    """The metric columns of results.csv (every column but ``run``, the swept keys, the replication
    columns, ``wall_s`` and ``error``)."""
    return [c for c in columns if c not in (*NOT_METRICS, *keys)]


def number(row: Row, name: str) -> float:
    """A metric cell as a float; NaN if the run has none."""
    v = row.get(name)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def succeeded(row: Row) -> bool:
    return not row.get("error")


def _ident(row: Row, keys: Sequence[str]) -> tuple[str, ...]:
    return tuple(csv_value(row.get(k)) for k in keys)


def groups(rows: Sequence[Row], keys: Sequence[str]) -> list[tuple[dict[str, Any], list[Row]]]:
    """The rows grouped by their values of ``keys``, in the order each combination first appears
    (grid order for the rows of a sweep): (the values, the rows)."""
    out: dict[tuple[str, ...], tuple[dict[str, Any], list[Row]]] = {}
    for r in rows:
        out.setdefault(_ident(r, keys), ({k: r.get(k) for k in keys}, []))[1].append(r)
    return list(out.values())


def summary_columns(keys: Sequence[str], metrics: Sequence[str]) -> list[str]:
    return [*keys, "n", "n_failed", *(f"{m}_{s}" for m in metrics for s in STATS)]


def summary_rows(rows: Sequence[Row], keys: Sequence[str], metrics: Sequence[str]) -> list[dict[str, Any]]:
    """One row per grid point of ``keys`` (the point keys): n, n_failed, and every metric's mean,
    standard deviation and 95 % t interval over the point's successful runs."""
    out = []
    for values, group in groups(rows, keys):
        ok = [r for r in group if succeeded(r)]
        row: dict[str, Any] = {**values, "n": len(ok), "n_failed": len(group) - len(ok)}
        for m in metrics:
            st = MeanCI.of(number(r, m) for r in ok)
            row |= {
                f"{m}_mean": st.mean,
                f"{m}_std": st.std,
                f"{m}_ci_low": st.ci_low,
                f"{m}_ci_high": st.ci_high,
            }
        out.append(row)
    return out


def paired_columns(keys: Sequence[str], metrics: Sequence[str]) -> list[str]:
    return [*keys, "baseline", "n", "n_failed", *(f"{m}_{s}" for m in metrics for s in DIFF_STATS)]


def _by_value(
    group: Sequence[Row], compare: str, replication: Sequence[str]
) -> tuple[dict[str, dict[tuple[str, ...], Row]], dict[str, set[tuple[str, ...]]]]:
    """The runs of ``group`` by value of ``compare`` (as written) and replication id: the
    successful ones, and the ids of all."""
    ok: dict[str, dict[tuple[str, ...], Row]] = {}
    ran: dict[str, set[tuple[str, ...]]] = {}
    for r in group:
        v, i = csv_value(r.get(compare)), _ident(r, replication)
        ran.setdefault(v, set()).add(i)
        if succeeded(r):
            ok.setdefault(v, {})[i] = r
    return ok, ran


def paired_rows(
    rows: Sequence[Row],
    keys: Sequence[str],
    compare: str,
    values: Sequence[Any],
    metrics: Sequence[str],
    replication: Sequence[str],
) -> list[dict[str, Any]]:
    """Every value of ``compare`` but the first (the baseline) against the baseline, at every
    combination of the other point ``keys``: the runs paired by their ``replication`` columns, and
    the mean and 95 % t interval of each metric's differences (value − baseline)."""
    others = [k for k in keys if k != compare]
    b = csv_value(values[0])
    out = []
    for fixed, group in groups(rows, others):
        ok, ran = _by_value(group, compare, replication)
        for value in values[1:]:
            v = csv_value(value)
            mine, base = ok.get(v, {}), ok.get(b, {})
            pairs = [(mine[i], base[i]) for i in mine if i in base]
            unpaired = len(ran.get(v, set()) | ran.get(b, set())) - len(pairs)
            row: dict[str, Any] = {k: value if k == compare else fixed[k] for k in keys}
            row |= {"baseline": values[0], "n": len(pairs), "n_failed": unpaired}
            for m in metrics:
                st = MeanCI.of(number(x, m) - number(y, m) for x, y in pairs)
                row |= {
                    f"{m}_diff_mean": st.mean,
                    f"{m}_diff_ci_low": st.ci_low,
                    f"{m}_diff_ci_high": st.ci_high,
                }
            out.append(row)
    return out


def write_summary(
    out: Path,
    rows: Sequence[Row],
    columns: Sequence[str],
    keys: Sequence[str],
    compare: tuple[str, Sequence[Any]] | None = None,
) -> tuple[list[dict[str, Any]], list[Path]]:
    """``out/summary.csv`` of the results ``rows`` (``columns``: results.csv's, ``keys``: the swept
    ones) and, with ``compare`` (a swept key and its values in grid order), ``out/paired.csv``;
    returns the summary rows and the paths written."""
    pkeys, metrics = point_keys(keys), metric_names(columns, keys)
    summary = summary_rows(rows, pkeys, metrics)
    write_table(summary, summary_columns(pkeys, metrics), out / SUMMARY)
    paths = [out / SUMMARY]
    if compare is not None:
        key, values = compare
        paired = paired_rows(rows, pkeys, key, values, metrics, replication_keys(columns))
        write_table(paired, paired_columns(pkeys, metrics), out / PAIRED)
        paths.append(out / PAIRED)
    return summary, paths

"""comparison.md of the formation runs (docs/math.md §9, §13.2): one column per variant, then the claims.

A row is a metric of every variant (``a / b / c`` over the vehicles, channels or pairs it names);
rows whose cells are all empty (windows no run covers) are left out.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from coordinator.studies.claims import Verdict
from coordinator.studies.formation.claims import FormationThresholds, as_records, verdicts
from coordinator.studies.formation.metrics import (
    CIRCLE_WINDOW,
    DISTANCE_WINDOWS,
    PATH_ERROR_WINDOWS,
    S_TILDE_WINDOWS,
    SURGE_RANGE_WINDOW,
    SURGE_WINDOWS,
    SWITCH_OBSERVER_S,
    DistanceWindow,
    FormationMetrics,
    Metrics,
)
from coordinator.studies.markdown import fmt_fine, slash, vehicle_label
from coordinator.studies.statistics import OBSERVER_CHANNELS, MaxRms, Span, window_label

#: A row: its label and the cell of one variant.
Row = tuple[str, Callable[[FormationMetrics], str]]


def _labels(names: Sequence[str]) -> str:
    """``L / F1 / F2`` of the vehicle names."""
    return " / ".join(vehicle_label(n) for n in names)


def _span(r: Span | DistanceWindow | None) -> str:
    """``min–max`` of a range, ``—`` if absent."""
    return "—" if r is None else f"{fmt_fine(r.min)}–{fmt_fine(r.max)}"


def path_rows(first: FormationMetrics) -> list[Row]:
    """max |s̃| per window (rad); max path error at the start, around the switch and on the circle,
    RMS on the circle (m)."""
    names, fols = list(first.run.vehicles), first.run.followers
    rows: list[Row] = []
    for a, b in S_TILDE_WINDOWS:
        w = window_label(a, b)

        def cell(m: FormationMetrics, w: str = w) -> str:
            return slash(_max(m.s_tilde.get(n, {}).get(w)) for n in fols)

        rows.append((f"max \\|s̃\\| {_labels(fols)}, {w} s (rad)", cell))
    w_pre, w_sw = first.run.switch_windows
    w_circ = window_label(*PATH_ERROR_WINDOWS[1])
    pe_w = [window_label(*PATH_ERROR_WINDOWS[0])] + [w for w in (w_pre, w_sw) if w is not None] + [w_circ]
    for w in pe_w:
        note = " (switch)" if w == w_sw else " (before the switch)" if w == w_pre else ""

        def cell(m: FormationMetrics, w: str = w) -> str:
            return slash(_max(m.path_error.get(n, {}).get(w)) for n in names)

        rows.append((f"max path error {_labels(names)}, {w} s{note} (m)", cell))
    rows.append(
        (
            f"RMS path error {_labels(names)}, {w_circ} s (m)",
            lambda m: slash(_rms(m.path_error.get(n, {}).get(w_circ)) for n in names),
        )
    )
    return rows


def _max(st: MaxRms | None) -> float | None:
    """The max of the statistics, None if absent."""
    return None if st is None else st.max


def _rms(st: MaxRms | None) -> float | None:
    """The RMS of the statistics, None if absent."""
    return None if st is None else st.rms


def distance_rows(ms: Sequence[FormationMetrics]) -> list[Row]:
    """Inter-vehicle distance ranges per window and at the end of the run, against the targets, m."""
    first = ms[0]
    pairs = list(first.distances)
    lab_p = " / ".join("–".join(vehicle_label(x) for x in p.split("-", 1)) for p in pairs)
    rows: list[Row] = []
    for a, b in DISTANCE_WINDOWS:
        w = window_label(a, b)
        if not any(w in m.distances[p].windows for m in ms for p in pairs if p in m.distances):
            continue
        tgt = " / ".join(
            fmt_fine(first.distances[p].windows[w].target) if w in first.distances[p].windows else "—"
            for p in pairs
        )

        def cell(m: FormationMetrics, w: str = w) -> str:
            return " / ".join(_distance_range(m, p, w) for p in pairs)

        rows.append((f"distances {lab_p}, {w} s (target {tgt}) (m)", cell))
    tgt_end = " / ".join(fmt_fine(first.distances[p].at_end.target) for p in pairs)
    rows.append(
        (
            f"distances {lab_p} at the end, t = {first.run.t_last:.2f} s (target {tgt_end}) (m)",
            lambda m: slash(m.distances[p].at_end.value if p in m.distances else None for p in pairs),
        )
    )
    return rows


def _distance_range(m: FormationMetrics, pair: str, w: str) -> str:
    """``min–max`` of a pair's distance in window w, m; ``—`` if absent."""
    d = m.distances.get(pair)
    return _span(None if d is None else d.windows.get(w))


def surge_rows(first: FormationMetrics) -> list[Row]:
    """Mean surge per window, the followers' surge range on the bends and the track radius on the
    circle (m/s, m)."""
    names, fols = list(first.run.vehicles), first.run.followers
    rows: list[Row] = []
    for a, b in SURGE_WINDOWS:
        w = window_label(a, b)

        def cell(m: FormationMetrics, w: str = w) -> str:
            return slash(m.mean_surge.get(n, {}).get(w) for n in names)

        rows.append((f"mean surge {_labels(names)}, {w} s (m/s)", cell))
    w_r = window_label(*SURGE_RANGE_WINDOW)
    rows.append(
        (
            f"surge range {_labels(fols)}, {w_r} s (m/s)",
            lambda m: " / ".join(_span(m.surge_range.get(f, {}).get(w_r)) for f in fols),
        )
    )
    w_c = window_label(*CIRCLE_WINDOW)
    rows.append(
        (
            f"track radius on the circle {_labels(names)}, {w_c} s (m)",
            lambda m: slash(m.circle_radius.get(n, {}).get(w_c) for n in names),
        )
    )
    return rows


def observer_rows(first: FormationMetrics) -> list[Row]:
    """Observer errors per vehicle (m/s² for u, rad/s² for q, r) and the followers' age of
    information (s)."""
    names, fols = list(first.run.vehicles), first.run.followers
    w_c = window_label(*CIRCLE_WINDOW)
    rows: list[Row] = []
    for n in names:

        def cell(m: FormationMetrics, n: str = n) -> str:
            return slash(m.observer_error_rms.get(n, {}).get(w_c, {}).get(c) for c in OBSERVER_CHANNELS)

        rows.append((f"RMS of G − Ĝ (u / q / r) {vehicle_label(n)}, {w_c} s", cell))
    for n in names:

        def cell(m: FormationMetrics, n: str = n) -> str:
            return slash(m.max_observer_error_after_switch.get(n, {}).get(c) for c in OBSERVER_CHANNELS)

        rows.append(
            (
                f"max \\|G − Ĝ\\| (u / q / r) {vehicle_label(n)}, {SWITCH_OBSERVER_S:g} s after the switch",
                cell,
            )
        )
    rows.append(
        (
            f"age of information {_labels(fols)}: mean / max (s)",
            lambda m: " ; ".join(
                f"{fmt_fine(m.aoi[f].mean)} / {fmt_fine(m.aoi[f].max)}" if f in m.aoi else "—" for f in fols
            ),
        )
    )
    return rows


def metrics_table(variants: Mapping[str, FormationMetrics]) -> list[str]:
    """The table of every metric row (one column per variant), rows without any value left out."""
    ms = list(variants.values())
    first = ms[0]
    lines = ["| metric | " + " | ".join(variants) + " |", "|---|" + "---|" * len(variants)]
    for label, cell in path_rows(first) + distance_rows(ms) + surge_rows(first) + observer_rows(first):
        cells = [cell(m) for m in ms]
        if any(c.replace("—", "").replace("/", "").strip() for c in cells):
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def claims_list(claims: Sequence[tuple[str, str, str, Verdict]]) -> list[str]:
    """The checked claims (id, statement, variant, verdict), grouped by claim, as a Markdown list."""
    lines = ["## Paper claims (docs/math.md §10 Case 2, §13.2), checked from the metrics above", ""]
    ids = list(dict.fromkeys(cid for cid, *_ in claims))
    for cid in ids:
        group = [c for c in claims if c[0] == cid]
        lines.append(f"- **({cid}) {group[0][1]}**")
        for _, _, variant, v in group:
            who = f"{variant}: " if variant else ""
            lines.append(f"  - {who}**{v.outcome.value}**. {v.reason}")
    lines.append("")
    return lines


def _comparison(
    variants: Mapping[str, FormationMetrics], claims: Sequence[tuple[str, str, str, Verdict]]
) -> str:
    """The whole comparison.md: the metrics table, then the checked claims."""
    if not variants:
        return "# Case 2: formation comparison\n\nNo runs.\n"
    lines = ["# Case 2: formation comparison (docs/math.md §9, §13.2)", ""]
    lines += [
        "Path error = max(\\|x_e\\|, \\|y_e\\|, \\|z_e\\|) per sample; windows [a, b) in s; observer "
        "errors in m/s² (u) and rad/s² (q, r). Windows the runs do not cover are left out.",
        "",
    ]
    lines += metrics_table(variants) + [""] + claims_list(claims)
    return "\n".join(lines)


def formation_comparison_markdown(
    metrics_by_variant: Mapping[str, Metrics | FormationMetrics], **claim_options: Any
) -> str:
    """Markdown comparison of formation variants and the check of the paper's claims (comparison.md).

    One column per variant (in the order of ``metrics_by_variant``, e.g. ``B-tanh``, ``A-tanh``,
    ``B-arctan``), rows as docs/math.md §13.2: max |s̃| per window (rad), path error at the start, at
    the switch and on the settled circle (m), inter-vehicle distances against their targets (m),
    mean surge per window and the followers' surge range (m/s), track radius on the circle (m),
    observer errors (m/s², rad/s²) and the age of information (s). Then "Paper claims" from
    ``formation_claims`` (docs/math.md §10, §13.2), each with its verdict computed from the metrics;
    ``claim_options`` are its thresholds (``FormationThresholds``).
    """
    records = as_records(metrics_by_variant)
    return _comparison(records, verdicts(records, FormationThresholds(**claim_options)))

"""comparison.md of the observer comparison (docs/math.md §8, §13.1): tables and checked claims."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from coordinator.studies.claims import CheckedClaim
from coordinator.studies.markdown import capitalised, fmt
from coordinator.studies.observers.claims import DEFAULT_THRESHOLDS, ObserverThresholds, paper_claims
from coordinator.studies.observers.metrics import SURGE_BAND, ObserverMetrics

Runs = Sequence[tuple[str, ObserverMetrics]]


def _first_seen(keys: Sequence[Sequence[str]]) -> list[str]:
    """The keys of every sequence, each once, in the order they first appear."""
    out: list[str] = []
    for ks in keys:
        out += [k for k in ks if k not in out]
    return out


def path_error_tables(runs: Runs) -> list[str]:
    """Tables of max |y_e| / RMS and max |z_e| / RMS per window, m, one row per observer."""
    windows = _first_seen([list(m.path_error) for _, m in runs])
    lines = []
    for comp in ("y_e", "z_e"):
        lines += [f"## Path error {comp} (m): max \\|{comp}\\| / RMS per window", ""]
        lines += ["| observer | " + " | ".join(f"{w} s" for w in windows) + " |"]
        lines += ["|---|" + "---|" * len(windows)]
        for k, m in runs:
            cells = []
            for w in windows:
                st = m.path_error.get(w, {}).get(comp)
                cells.append("—" if st is None else f"{fmt(st.max)} / {fmt(st.rms)}")
            lines.append(f"| {k.upper()} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def estimation_error_table(runs: Runs) -> list[str]:
    """Table of the estimation error G − Ĝ per channel (m/s² for u, rad/s² for q and r): RMS without
    and with the jump seconds, max without them, RMS per inter-jump segment."""
    first = runs[0][1]
    chans = list(first.channel_error)
    segs = _first_seen(
        [list(m.channel_error[c].rms_segments) for _, m in runs for c in chans if c in m.channel_error]
    )
    jumps = ", ".join(f"{j:g}" for j in first.run.jumps)
    lines = [
        f"## Estimation error G − Ĝ, channels {' / '.join(chans)} (m/s², rad/s², rad/s²), "
        f"t > {first.run.observer_t_start:g} s",
        "",
        f"Jump seconds: [j, j + {first.run.jump_excl_s:g}) s after each disturbance jump ({jumps} s), "
        "where the error equals the jump of G.",
        "",
        "| observer | RMS, jumps excluded | RMS, all samples | max, jumps excluded | "
        + " | ".join(f"RMS {s} s" for s in segs)
        + " |",
        "|---|---|---|---|" + "---|" * len(segs),
    ]
    for k, m in runs:
        ce = m.channel_error
        row = [
            " / ".join(fmt(ce[c].rms_excluding_jumps) for c in chans),
            " / ".join(fmt(ce[c].rms_all) for c in chans),
            " / ".join(fmt(ce[c].max_excluding_jumps) for c in chans),
        ]
        row += [" / ".join(fmt(ce[c].rms_segments.get(s) if c in ce else None) for c in chans) for s in segs]
        lines.append(f"| {k.upper()} | " + " | ".join(row) + " |")
    lines.append("")
    return lines


def surge_effort_table(runs: Runs) -> list[str]:
    """Table of the surge settling time (s, ``SURGE_BAND``), max |τ| (N, N·m) and the final α̂, β̂
    (rad) and u (m/s)."""
    lines = [
        "## Surge, control effort, final estimates",
        "",
        f"| observer | surge settling, {100 * SURGE_BAND:g} % (s) | max \\|τ_X\\| (N) | max \\|τ_M\\| (N·m) "
        "| max \\|τ_N\\| (N·m) | final α̂ (rad) | final β̂ (rad) | final u (m/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, m in runs:
        tm, fin = m.tau_max, m.final
        lines.append(
            f"| {k.upper()} | {fmt(m.surge_settling_s)} | {fmt(tm['tau_X'])} | {fmt(tm['tau_M'])} "
            f"| {fmt(tm['tau_N'])} | {fmt(fin.alpha_hat)} | {fmt(fin.beta_hat)} | {fmt(fin.u)} |"
        )
    lines.append("")
    return lines


def claims_list(claims: Sequence[CheckedClaim]) -> list[str]:
    """The checked claims as a Markdown list."""
    lines = ["## Paper claims (docs/math.md §10, §13.1), checked from the metrics above", ""]
    for c in claims:
        v = c.verdict
        lines.append(f"- **({c.id}) {c.statement}** → **{v.outcome.value}**. {capitalised(v.reason)}")
    lines.append("")
    return lines


def comparison_markdown(
    runs: Mapping[str, ObserverMetrics], thresholds: ObserverThresholds = DEFAULT_THRESHOLDS
) -> str:
    """comparison.md of observer runs ``{observer: metrics}`` and the check of the paper's claims.

    Rows are the observers in the order of ``runs`` (e.g. fosmo, smo, ndo). Tables: path error y_e
    and z_e (max / RMS per window, m), estimation error G − Ĝ (RMS with and without the jump
    seconds, max without them, RMS per inter-jump segment; m/s² for u, rad/s² for q, r), surge
    settling time, τ maxima and final α̂, β̂, u. Then "Paper claims" (``paper_claims`` with
    ``thresholds``; docs/math.md §10, §13.1), each with its verdict computed from the metrics.
    """
    if not runs:
        return "# Case 1: observer comparison\n\nNo runs.\n"
    items = list(runs.items())
    lines = ["# Case 1: observer comparison (docs/math.md §8, §13.1)", ""]
    lines += path_error_tables(items) + estimation_error_table(items) + surge_effort_table(items)
    lines += claims_list(paper_claims(runs, thresholds))
    return "\n".join(lines)

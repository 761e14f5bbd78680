"""The paper's claims on the observer comparison (docs/math.md §10, §13.1), one function each.

``PAPER_CLAIMS`` is the registry, in the order of comparison.md; ``paper_claims`` checks it. Every
claim is checked on an ``ObserverRuns`` (the metrics of the fosmo, smo and ndo runs, found by name)
with the thresholds of ``ObserverThresholds``; verdict words in ``coordinator.studies.claims``. Each
verdict is computed from the numbers; nothing is hard-coded. Claims that need an observer that is
absent are ``skipped``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from coordinator.studies.claims import CheckedClaim, Claim, ClaimOutcome, Verdict, yes_no
from coordinator.studies.markdown import fmt
from coordinator.studies.observers.metrics import (
    DISTURBANCE_JUMPS,
    OBSERVER_T_START_S,
    SURGE_BAND,
    ObserverMetrics,
    ObserverRunInfo,
)
from coordinator.studies.statistics import PATH_ERROR_KEYS, T_EPS, window_start


@dataclass(frozen=True)
class ObserverThresholds:
    """Thresholds of the checks; the claims' sentences quote the same fields.

    ``after_s``, s: claims about position and speed errors use the windows that start at or after
    it (the windows before it are dominated by the initial offset). ``agree_abs`` m and ``agree_rel``:
    two path-error maxima agree if their spread is ≤ max(agree_abs, agree_rel · largest).
    ``converged_m``, m: claim (d) needs every |path error| in the last window below it.
    """

    after_s: float = 20.0
    agree_abs: float = 0.05
    agree_rel: float = 0.10
    converged_m: float = 1.0


@dataclass(frozen=True)
class ObserverRuns:
    """Metrics of the runs by observer name, in the given order, and the names of the fosmo, smo and
    ndo runs among them (matched case-insensitively; None if absent)."""

    metrics: Mapping[str, ObserverMetrics]
    fosmo: str | None
    smo: str | None
    ndo: str | None

    @classmethod
    def of(cls, metrics: Mapping[str, ObserverMetrics]) -> ObserverRuns:
        """Find the fosmo, smo and ndo runs by name."""

        def find(name: str) -> str | None:
            return next((k for k in metrics if k.lower() == name), None)

        return cls(metrics, find("fosmo"), find("smo"), find("ndo"))

    @property
    def ordered(self) -> list[str]:
        """The names of the fosmo, smo and ndo runs present, in that order."""
        return [k for k in (self.fosmo, self.smo, self.ndo) if k is not None]

    @property
    def _first_run(self) -> ObserverRunInfo | None:
        """The sampling and statistics settings of the first ordered run, None without one."""
        ordered = self.ordered
        return self.metrics[ordered[0]].run if ordered else None

    @property
    def last_jump(self) -> float:
        """Time, s, of the last disturbance jump of the first ordered run (the last of
        ``DISTURBANCE_JUMPS`` without a run or a jump): claims (c) and (f) compare before and after it."""
        run = self._first_run
        return max(run.jumps if run else (), default=max(DISTURBANCE_JUMPS))

    @property
    def t_obs_start(self) -> float:
        """Start, s, of the estimation-error statistics of the first ordered run
        (``OBSERVER_T_START_S`` without one): claim (a) ranks the errors over t > it."""
        run = self._first_run
        return run.observer_t_start if run else OBSERVER_T_START_S


def _ranking(runs: ObserverRuns, th: ObserverThresholds) -> Verdict:
    """(a) RMS of G − Ĝ (jump seconds excluded) ranks FOSMO < SMO < NDO in every channel."""
    if runs.fosmo is None or runs.smo is None or runs.ndo is None:
        return Verdict.skipped("needs the fosmo, smo and ndo runs")
    ms = [runs.metrics[k] for k in (runs.fosmo, runs.smo, runs.ndo)]
    parts, holds = [], []
    for c in ms[0].channel_error:
        vals = [m.channel_error[c].rms_excluding_jumps for m in ms]
        vall = [m.channel_error[c].rms_all for m in ms]
        ok = _increasing(vals)
        holds.append(ok)
        parts.append(
            f"{c}: {' / '.join(fmt(v) for v in vals)} ({'holds' if ok else 'fails'}; "
            f"all samples {' / '.join(fmt(v) for v in vall)}, {'holds' if _increasing(vall) else 'fails'})"
        )
    return Verdict.of_parts(
        holds, "RMS of G − Ĝ, jump seconds excluded, FOSMO / SMO / NDO: " + "; ".join(parts) + "."
    )


def _increasing(vals: list[float | None]) -> bool:
    """Three values present and strictly increasing."""
    return vals[0] is not None and vals[1] is not None and vals[2] is not None and vals[0] < vals[1] < vals[2]


def _position_errors_differ(runs: ObserverRuns, th: ObserverThresholds) -> Verdict:
    """(b) The path-error maxima after ``after_s`` differ between the observers, in the order
    FOSMO < SMO < NDO where they do."""
    ordered = runs.ordered
    if len(ordered) < 2:
        return Verdict.skipped("needs at least two observer runs")
    ms = [runs.metrics[k] for k in ordered]
    windows = [w for w in ms[0].path_error if window_start(w) >= th.after_s - T_EPS]
    worst = (0.0, "", 0.0)  # spread, entry, relative spread
    differ, order_ok = [], []
    for w in windows:
        for comp in PATH_ERROR_KEYS:
            stats = [m.path_error.get(w, {}).get(comp) for m in ms]
            if None in stats:
                continue
            vals = [st.max for st in stats if st is not None]
            spread, top = max(vals) - min(vals), max(vals)
            rel = spread / top if top > 0 else 0.0
            if spread > worst[0]:
                worst = (spread, f"max|{comp}| in {w} s", rel)
            if spread > max(th.agree_abs, th.agree_rel * top):
                differ.append(f"max|{comp}| {w} s")
                order_ok.append(all(a < b for a, b in zip(vals, vals[1:], strict=False)))
    names = " / ".join(o.upper() for o in ordered)
    spread_txt = (
        f"largest spread between {names}: {fmt(worst[0])} m ({100 * worst[2]:.1f} %), at {worst[1]}"
        if worst[1]
        else "no common windows"
    )
    tol_txt = f"agreement = spread ≤ {th.agree_abs:g} m or ≤ {100 * th.agree_rel:g} % of the largest"
    if not differ:
        return Verdict.holds(False, f"the maxima agree in every window ({tol_txt}); {spread_txt}.")
    if all(order_ok):
        return Verdict.holds(True, f"they differ in {', '.join(differ)}, ordered {names}; {spread_txt}.")
    return Verdict(
        ClaimOutcome.PARTLY,
        f"they differ in {', '.join(differ)}, but not always in the order {names} ({tol_txt}); {spread_txt}.",
    )


def _ndo_degrades(runs: ObserverRuns, th: ObserverThresholds) -> Verdict:
    """(c) In every channel, the NDO's RMS of G − Ĝ after the last jump exceeds that of every
    earlier segment."""
    if runs.ndo is None:
        return Verdict.skipped("needs the ndo run")
    parts, degraded = [], []
    for c, e in runs.metrics[runs.ndo].channel_error.items():
        rms = e.rms_segments
        labels = list(rms)
        if len(labels) < 2:
            continue
        after, before = rms[labels[-1]], [rms[lab] for lab in labels[:-1]]
        worse = after > max(before)
        degraded.append(worse)
        cmp = "larger than" if worse else "smaller than" if after < min(before) else "between"
        parts.append(
            f"{c}: {labels[-1]} s {fmt(after)}, {cmp} "
            + ", ".join(f"{lab} s {fmt(rms[lab])}" for lab in labels[:-1])
        )
    if not degraded:
        return Verdict.skipped("the run does not cover a segment before and after the last jump")
    return Verdict.of_parts(degraded, "NDO RMS of G − Ĝ, jump seconds excluded: " + "; ".join(parts) + ".")


def _on_the_path(runs: ObserverRuns, th: ObserverThresholds) -> Verdict:
    """(d) Every |path error| component of every run stays below ``converged_m`` in the last window."""
    if not runs.ordered:
        return Verdict.skipped("no observer runs")
    parts, ok = [], []
    for k in runs.ordered:
        pe = runs.metrics[k].path_error
        if not pe:
            ok.append(False)
            parts.append(f"{k.upper()} no window with data")
            continue
        last = list(pe)[-1]
        worst_m = max(v.max for v in pe[last].values())
        ok.append(worst_m < th.converged_m)
        parts.append(f"{k.upper()} {fmt(worst_m)} m ({last} s)")
    return Verdict.of_parts(
        ok,
        f"largest of max|x_e|, max|y_e|, max|z_e| in the last window (threshold {th.converged_m:g} m): "
        + ", ".join(parts)
        + ".",
    )


def _fosmo_settles_first(runs: ObserverRuns, th: ObserverThresholds) -> Verdict:
    """(e) The FOSMO run's surge settling time is below every other run's (an unsettled run counts
    as slower)."""
    if runs.fosmo is None or len(runs.ordered) < 2:
        return Verdict.skipped("needs the fosmo run and at least one other")
    ts = {k: runs.metrics[k].surge_settling_s for k in runs.ordered}
    fo = ts[runs.fosmo]
    ok = fo is not None and all(v is None or fo < v for k, v in ts.items() if k != runs.fosmo)
    return Verdict.holds(
        ok, "settling time: " + ", ".join(f"{k.upper()} {fmt(v)} s" for k, v in ts.items()) + "."
    )


def _surge_fluctuation(runs: ObserverRuns, th: ObserverThresholds) -> Verdict:
    """(f) Two parts: the FOSMO's largest window max of |u − u_d| after ``after_s`` is the least, and
    every other run's lies in a window after the last jump."""
    f = runs.fosmo
    if f is None or len(runs.ordered) < 2:
        return Verdict.skipped("needs the fosmo run and at least one other")
    peak: dict[str, tuple[float, str]] = {}  # observer -> (max |u − u_d|, window of it)
    for k in runs.ordered:
        vals = [
            (v.max, w)
            for w, v in runs.metrics[k].surge_error.items()
            if window_start(w) >= th.after_s - T_EPS
        ]
        if vals:
            peak[k] = max(vals)
    if f not in peak or len(peak) < 2:
        return Verdict.skipped(f"no surge-error windows after {th.after_s:g} s")
    t_jump = runs.last_jump
    least = all(peak[f][0] < v[0] for k, v in peak.items() if k != f)
    late = all(window_start(v[1]) >= t_jump - T_EPS for k, v in peak.items() if k != f)
    return Verdict.of_parts(
        [least, late],
        f"largest window max of |u − u_d| after {th.after_s:g} s: "
        + ", ".join(f"{k.upper()} {fmt(v[0])} m/s (in {v[1]} s)" for k, v in peak.items())
        + f"; FOSMO least: {yes_no(least)}; the others peak after {t_jump:g} s: {yes_no(late)}.",
    )


#: The claims of docs/math.md §10, §13.1 on the observer comparison, in the order of comparison.md.
PAPER_CLAIMS: tuple[Claim[ObserverRuns, ObserverThresholds], ...] = (
    Claim(
        "a",
        lambda r, th: (
            f"Estimation error ranks FOSMO < SMO < NDO over the whole run (t > {r.t_obs_start:g} s)"
        ),
        _ranking,
    ),
    Claim(
        "b",
        lambda r, th: (
            f"Position errors differ between the methods after {th.after_s:g} s (paper: NDO largest)"
        ),
        _position_errors_differ,
    ),
    Claim("c", lambda r, th: f"The NDO's estimation degrades after {r.last_jump:g} s", _ndo_degrades),
    Claim("d", lambda r, th: "All methods bring the vehicle onto the helix", _on_the_path),
    Claim(
        "e",
        lambda r, th: f"With the FOSMO the surge reaches its set point fastest ({100 * SURGE_BAND:g} % band)",
        _fosmo_settles_first,
    ),
    Claim(
        "f",
        lambda r, th: (
            f"The FOSMO's surge fluctuates least after {th.after_s:g} s; the SMO's and NDO's speed "
            f"oscillations are strongest after {r.last_jump:g} s"
        ),
        _surge_fluctuation,
    ),
)


#: The thresholds comparison.md is checked with.
DEFAULT_THRESHOLDS = ObserverThresholds()


def paper_claims(
    metrics: Mapping[str, ObserverMetrics], thresholds: ObserverThresholds = DEFAULT_THRESHOLDS
) -> list[CheckedClaim]:
    """Every claim of ``PAPER_CLAIMS``, in its order, checked on the runs ``{observer: metrics}``
    (names matched case-insensitively to fosmo, smo, ndo) with ``thresholds``."""
    runs = ObserverRuns.of(metrics)
    return [c.checked(runs, thresholds) for c in PAPER_CLAIMS]

"""The paper's claims on the formation runs (docs/math.md §10 Case 2, §13.2), one function each.

``VARIANT_CLAIMS`` are checked on the ``FormationMetrics`` of each variant, ``LAW_CLAIMS`` on a
``LawComparison`` of a law-B and a law-A variant (None if the runs lack one); both use the thresholds of
``FormationThresholds``; ``formation_claims`` checks them all. Verdict words in
``coordinator.studies.claims``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from coordinator.studies.claims import Claim, Verdict, yes_no
from coordinator.studies.formation.metrics import (
    CIRCLE_WINDOW,
    DISTANCE_WINDOWS,
    PATH_ERROR_WINDOWS,
    SURGE_RANGE_WINDOW,
    SURGE_WINDOWS,
    SWITCH_OBSERVER_S,
    FormationMetrics,
    Metrics,
)
from coordinator.studies.markdown import fmt_fine as _fmt
from coordinator.studies.markdown import vehicle_label as _short
from coordinator.studies.statistics import window_label

W_CIRCLE = window_label(*CIRCLE_WINDOW)
W_INITIAL = window_label(*PATH_ERROR_WINDOWS[0])
W_SURGE = tuple(window_label(*w) for w in SURGE_WINDOWS[:2])  # the two S-bend windows
W_RANGE = window_label(*SURGE_RANGE_WINDOW)
W_DISTANCE = tuple(window_label(a, b) for a, b in DISTANCE_WINDOWS)


@dataclass(frozen=True)
class FormationThresholds:
    """Thresholds of the checks.

    ``distance_tol``: (a), (g) the formation is held in a window if every distance stays within this
    fraction of its target (0.25: a 7.07 m side may vary by ±1.8 m, about the arc that an s̃ of
    0.03 rad gives on the 60 m circle, docs/math.md §13.2). ``initial_ratio``: (b) a follower's
    initial path error is "clearly larger" if it exceeds the leader's by this factor (0-20 s maxima).
    ``rise_ratio``: (c) "rise at the switch" = for every vehicle, the maximum of some component
    |x_e|, |y_e| or |z_e| in the 20 s after the switch exceeds its maximum in the 20 s before by this
    factor; "short" = every settled maximum (230-300 s) is below the switch-window maximum divided
    by it. ``common_abs`` m, ``common_rel``: (c) the settled maxima form one level if their spread is
    ≤ max(common_abs, common_rel · largest), all below ``settled_m`` m. ``observer_good``: (f) every
    settled RMS of G − Ĝ is below it; ``observer_loss_ratio``: (f) some channel's maximum in the 1 s
    after the switch exceeds this many times the largest settled RMS, on every vehicle.
    ``steady_ratio``: (g) law A's max |s̃| in 230-300 s exceeds law B's by this factor for every
    follower, with RMS/max ≥ 0.5 (a bias, not an oscillation).
    """

    distance_tol: float = 0.25
    initial_ratio: float = 1.2
    rise_ratio: float = 1.5
    common_abs: float = 0.1
    common_rel: float = 0.5
    settled_m: float = 1.0
    observer_good: float = 0.02
    observer_loss_ratio: float = 3.0
    steady_ratio: float = 3.0


@dataclass(frozen=True)
class LawComparison:
    """A law-B and a law-A variant to compare: their names and metrics."""

    b_name: str
    a_name: str
    b: FormationMetrics
    a: FormationMetrics

    @property
    def label(self) -> str:
        """``"<B variant> vs <A variant>"``."""
        return f"{self.b_name} vs {self.a_name}"


def pair_variants(names: Sequence[str]) -> tuple[str, str] | None:
    """(law-B variant, law-A variant) to compare, same shape preferred; None if either is absent.

    Variants are recognised by their name: ``"B-tanh"``, ``"A-arctan"``, ``"B"``, ... (the law
    letter first, case-insensitive).
    """

    def law_shape(k: str) -> tuple[str, str]:
        head, _, tail = k.partition("-")
        return head.strip().upper(), tail.strip().lower()

    bs = [k for k in names if law_shape(k)[0] == "B"]
    as_ = [k for k in names if law_shape(k)[0] == "A"]
    if not bs or not as_:
        return None
    for a in as_:
        for b in bs:
            if law_shape(a)[1] == law_shape(b)[1]:
                return b, a
    return bs[0], as_[0]


def _formation_held(m: FormationMetrics, th: FormationThresholds) -> Verdict:
    """(a) In each distance window, every pair stays within ``distance_tol`` of its target."""
    parts, ok_all, judged = [], True, 0
    for w in W_DISTANCE:
        wins = {p: d.windows[w] for p, d in m.distances.items() if w in d.windows}
        if not wins:
            continue
        judged += 1
        worst = max(wins, key=lambda p: wins[p].rel_deviation)
        ok_all &= wins[worst].rel_deviation <= th.distance_tol
        ranges = ", ".join(
            f"{p} {_fmt(d.min)}–{_fmt(d.max)} (target {_fmt(d.target)})" for p, d in wins.items()
        )
        parts.append(f"{w} s: {ranges} m; worst {worst} {100 * wins[worst].rel_deviation:.1f} %")
    if judged < len(W_DISTANCE):
        return Verdict.skipped(f"the run covers {judged} of the windows {', '.join(W_DISTANCE)} s")
    return Verdict.holds(ok_all, "; ".join(parts) + ".")


def _initial_errors(m: FormationMetrics, th: FormationThresholds) -> Verdict:
    """(b) Every follower's max path error in 0-20 s exceeds ``initial_ratio`` times the leader's."""
    lead, fols = m.run.leader, m.run.followers
    pe = m.path_error
    if not fols or any(W_INITIAL not in pe.get(n, {}) for n in [lead, *fols]):
        return Verdict.skipped(f"needs followers and the {W_INITIAL} s window")
    le = pe[lead][W_INITIAL].max
    ok = all(pe[f][W_INITIAL].max > th.initial_ratio * le for f in fols)
    txt = " / ".join(_fmt(pe[n][W_INITIAL].max) for n in [lead, *fols])
    lab = " / ".join(_short(n) for n in [lead, *fols])
    return Verdict.holds(ok, f"max path error {W_INITIAL} s {lab}: {txt} m.")


def _switch_rise(m: FormationMetrics, th: FormationThresholds) -> Verdict:
    """(c) A component of every vehicle's path error rises by ``rise_ratio`` at the switch, falls
    back below the switch peak over ``rise_ratio`` on the circle, and the settled maxima form one level."""
    names = list(m.run.vehicles)
    w_pre, w_sw = m.run.switch_windows
    pe, pc = m.path_error, m.path_error_components
    if w_pre is None or w_sw is None or any(w not in pe[n] for n in names for w in (w_pre, w_sw, W_CIRCLE)):
        return Verdict.skipped(f"needs a switch and the windows before, after it and {W_CIRCLE} s")
    # The component that grows most across the switch, per vehicle (Fig. 10 plots x_e, y_e, z_e
    # separately: the leader's rise is in z_e, the followers' in x_e).
    growth: dict[str, str] = {}
    for n in names:
        gain = {c: pc[n][w_sw][c] / max(pc[n][w_pre][c], 1e-12) for c in pc[n][w_sw]}
        growth[n] = max(gain, key=gain.__getitem__)
    ratio = {n: pc[n][w_sw][growth[n]] / max(pc[n][w_pre][growth[n]], 1e-12) for n in names}
    rise = all(r > th.rise_ratio for r in ratio.values())
    at = [pe[n][w_sw].max for n in names]
    late = [pe[n][W_CIRCLE].max for n in names]
    short = all(lt * th.rise_ratio < a for lt, a in zip(late, at, strict=True))
    spread = max(late) - min(late)
    common = spread <= max(th.common_abs, th.common_rel * max(late)) and max(late) < th.settled_m
    lab = " / ".join(_short(n) for n in names)
    rises = ", ".join(
        f"{_short(n)} {growth[n]} {_fmt(pc[n][w_pre][growth[n]])} → {_fmt(pc[n][w_sw][growth[n]])} m"
        for n in names
    )
    return Verdict.holds(
        rise and short and common,
        f"largest rise of a component, {w_pre} s → {w_sw} s: {rises} "
        f"(each ×{th.rise_ratio:g} or more: {yes_no(rise)}); max path error {lab} {w_sw} s "
        f"{' / '.join(_fmt(x) for x in at)} m, {W_CIRCLE} s {' / '.join(_fmt(x) for x in late)} m "
        f"(back below 1/{th.rise_ratio:g} of the switch peak: {yes_no(short)}); settled spread "
        f"{_fmt(spread)} m (one level if ≤ max({th.common_abs:g} m, "
        f"{100 * th.common_rel:g} % of the largest) and all below {th.settled_m:g} m: {yes_no(common)}).",
    )


def _symmetric_speeds(m: FormationMetrics, th: FormationThresholds) -> Verdict:
    """(d) On both S-bend windows the two followers' mean surge lie on opposite sides of the leader's,
    the sides swap between the windows, and each follower's surge range straddles the leader's mean."""
    lead, fols = m.run.leader, m.run.followers
    ms = m.mean_surge
    w1, w2 = W_SURGE
    if len(fols) != 2 or any(w not in ms[n] for n in [lead, *fols] for w in (w1, w2)):
        return Verdict.skipped(f"needs two followers and the windows {w1}, {w2} s")
    f1, f2 = fols
    offs = {w: [ms[f][w] - ms[lead][w] for f in fols] for w in (w1, w2)}
    opposite = all(o[0] * o[1] < 0 for o in offs.values())
    swap = offs[w1][0] * offs[w2][0] < 0
    sr = m.surge_range
    straddle = all(W_RANGE in sr[f] and sr[f][W_RANGE].min < ms[lead][w2] < sr[f][W_RANGE].max for f in fols)
    rng = "; ".join(
        f"{_short(f)} {_fmt(sr[f][W_RANGE].min)}–{_fmt(sr[f][W_RANGE].max)}" for f in fols if W_RANGE in sr[f]
    )
    return Verdict.holds(
        opposite and swap and straddle,
        "mean surge minus the leader's, "
        + "; ".join(
            f"{w} s: {_short(f1)} {offs[w][0]:+.3f}, {_short(f2)} {offs[w][1]:+.3f} m/s" for w in (w1, w2)
        )
        + f" (opposite signs: {yes_no(opposite)}; sides swap: {yes_no(swap)}); "
        f"surge range {W_RANGE} s {rng} m/s about the leader's {_fmt(ms[lead][w2])} m/s "
        f"(straddles: {yes_no(straddle)}).",
    )


def _speeds_by_radius(m: FormationMetrics, th: FormationThresholds) -> Verdict:
    """(e) On the settled circle the vehicles ordered by track radius are ordered by mean surge."""
    names, fols = list(m.run.vehicles), m.run.followers
    cr, ms = m.circle_radius, m.mean_surge
    if any(W_CIRCLE not in cr.get(n, {}) or W_CIRCLE not in ms.get(n, {}) for n in names) or not fols:
        return Verdict.skipped(f"needs a switch and the {W_CIRCLE} s window")
    by_r = sorted(names, key=lambda n: -cr[n][W_CIRCLE])
    by_u = sorted(names, key=lambda n: -ms[n][W_CIRCLE])
    return Verdict.holds(
        by_r == by_u,
        "radius "
        + ", ".join(f"{_short(n)} {cr[n][W_CIRCLE]:.1f} m" for n in by_r)
        + "; mean surge "
        + ", ".join(f"{_short(n)} {ms[n][W_CIRCLE]:.3f} m/s" for n in by_u)
        + f"; order by radius {' > '.join(_short(n) for n in by_r)}, by speed "
        + " > ".join(_short(n) for n in by_u)
        + ".",
    )


def _estimates_good(m: FormationMetrics, th: FormationThresholds) -> Verdict:
    """(f) Every settled RMS of G − Ĝ is below ``observer_good``, and on every vehicle the largest
    error in the 1 s after the switch exceeds ``observer_loss_ratio`` times its largest settled RMS."""
    names = list(m.run.vehicles)
    rms, sw_err = m.observer_error_rms, m.max_observer_error_after_switch
    if any(W_CIRCLE not in rms.get(n, {}) or n not in sw_err for n in names):
        return Verdict.skipped(f"needs a switch and the {W_CIRCLE} s window")
    worst_rms = {n: max(rms[n][W_CIRCLE].values()) for n in names}
    worst_sw = {n: max(sw_err[n].values()) for n in names}
    good = all(x < th.observer_good for x in worst_rms.values())
    loss = all(worst_sw[n] > th.observer_loss_ratio * worst_rms[n] for n in names)
    return Verdict.holds(
        good and loss,
        f"largest RMS of G − Ĝ over the channels, {W_CIRCLE} s: "
        + ", ".join(f"{_short(n)} {_fmt(worst_rms[n])}" for n in names)
        + f" (good if < {th.observer_good:g}: {yes_no(good)}); largest error in the {SWITCH_OBSERVER_S:g} s "
        "after the switch: "
        + ", ".join(f"{_short(n)} {_fmt(worst_sw[n])}" for n in names)
        + f" (> ×{th.observer_loss_ratio:g} the RMS: {yes_no(loss)}).",
    )


def _law_b_keeps_triangle(c: LawComparison | None, th: FormationThresholds) -> Verdict:
    """(g) On the settled circle law B's worst distance deviation is within ``distance_tol`` and law
    A's beyond it, and law A leaves a steady s̃ ``steady_ratio`` times law B's on every follower."""
    if c is None:
        return Verdict.skipped("needs a law-B and a law-A variant")
    vb, va, mb, ma = c.b_name, c.a_name, c.b, c.a
    fols = mb.run.followers
    have = (
        fols
        and all(W_CIRCLE in mb.s_tilde.get(f, {}) and W_CIRCLE in ma.s_tilde.get(f, {}) for f in fols)
        and all(W_CIRCLE in d.windows for d in mb.distances.values())
        and all(W_CIRCLE in d.windows for d in ma.distances.values())
    )
    if not have:
        return Verdict.skipped(f"needs the {W_CIRCLE} s window in both runs")
    dev_b = max(d.windows[W_CIRCLE].rel_deviation for d in mb.distances.values())
    dev_a = max(d.windows[W_CIRCLE].rel_deviation for d in ma.distances.values())
    sb = {f: mb.s_tilde[f][W_CIRCLE] for f in fols}
    sa = {f: ma.s_tilde[f][W_CIRCLE] for f in fols}
    steady = all(sa[f].max > th.steady_ratio * sb[f].max and sa[f].rms >= 0.5 * sa[f].max for f in fols)
    keeps = dev_b <= th.distance_tol < dev_a
    return Verdict.holds(
        keeps and steady,
        f"{W_CIRCLE} s: worst distance deviation {vb} {100 * dev_b:.1f} %, {va} {100 * dev_a:.1f} % "
        f"(tolerance {100 * th.distance_tol:g} %); max|s̃| (RMS) "
        + "; ".join(
            f"{_short(f)} {vb} {_fmt(sb[f].max)} ({_fmt(sb[f].rms)}), "
            f"{va} {_fmt(sa[f].max)} ({_fmt(sa[f].rms)})"
            for f in fols
        )
        + f"; A's s̃ steady and ×{th.steady_ratio:g} B's: {yes_no(steady)}.",
    )


#: Claims judged on each variant, in the order of comparison.md.
VARIANT_CLAIMS: tuple[Claim[FormationMetrics, FormationThresholds], ...] = (
    Claim(
        "a",
        lambda m, th: (
            "The formation is held in both phases "
            f"(distances within {100 * th.distance_tol:g} % of the targets)"
        ),
        _formation_held,
    ),
    Claim(
        "b",
        lambda m, th: (
            "The followers' initial path errors are clearly larger than the leader's "
            f"(×{th.initial_ratio:g}, {W_INITIAL} s)"
        ),
        _initial_errors,
    ),
    Claim(
        "c",
        lambda m, th: (
            "The switch causes a short rise of the path errors, then all vehicles settle to one level"
        ),
        _switch_rise,
    ),
    Claim(
        "d",
        lambda m, th: (
            "Phase 1: the followers' speeds vary symmetrically about the leader's on the bends "
            "(one above, one below; sides swap on the next bend)"
        ),
        _symmetric_speeds,
    ),
    Claim(
        "e",
        lambda m, th: f"Phase 2: speeds are ordered by the radius of each vehicle's circle ({W_CIRCLE} s)",
        _speeds_by_radius,
    ),
    Claim(
        "f",
        lambda m, th: "The disturbance estimates are good overall and lose accuracy briefly at the switch",
        _estimates_good,
    ),
)

#: Claims that compare a law-B with a law-A variant, after the per-variant ones.
LAW_CLAIMS: tuple[Claim[LawComparison | None, FormationThresholds], ...] = (
    Claim(
        "g",
        lambda c, th: "Law (B) keeps the triangle where law (A) leaves a steady s̃ (docs/math.md §7.3, §13.2)",
        _law_b_keeps_triangle,
    ),
)


def as_records(metrics_by_variant: Mapping[str, Metrics | FormationMetrics]) -> dict[str, FormationMetrics]:
    """The metrics as records (metrics.json entries are read back with ``FormationMetrics.from_dict``)."""
    return {
        k: m if isinstance(m, FormationMetrics) else FormationMetrics.from_dict(m)
        for k, m in metrics_by_variant.items()
    }


def verdicts(
    variants: Mapping[str, FormationMetrics], th: FormationThresholds
) -> list[tuple[str, str, str, Verdict]]:
    """(id, statement, variant, verdict): every claim of ``VARIANT_CLAIMS`` on every variant, then
    every claim of ``LAW_CLAIMS`` on the law-B / law-A pair (variant ``""`` if there is none)."""
    out = [(c.id, c.statement(m, th), v, c.check(m, th)) for c in VARIANT_CLAIMS for v, m in variants.items()]
    pair = pair_variants(list(variants))
    cmp = None if pair is None else LawComparison(pair[0], pair[1], variants[pair[0]], variants[pair[1]])
    label = "" if cmp is None else cmp.label
    out += [(c.id, c.statement(cmp, th), label, c.check(cmp, th)) for c in LAW_CLAIMS]
    return out


def formation_claims(
    metrics_by_variant: Mapping[str, Metrics | FormationMetrics],
    *,
    distance_tol: float = 0.25,
    initial_ratio: float = 1.2,
    rise_ratio: float = 1.5,
    common_abs: float = 0.1,
    common_rel: float = 0.5,
    settled_m: float = 1.0,
    observer_good: float = 0.02,
    observer_loss_ratio: float = 3.0,
    steady_ratio: float = 3.0,
) -> list[dict[str, str]]:
    """Check the paper's qualitative formation claims (docs/math.md §10, §13.2) against the metrics.

    Every verdict is computed from the numbers; nothing is hard-coded. Claims (a)-(f) are judged
    per variant; claim (g) compares a law-B with a law-A variant. A claim whose windows the run
    does not cover, or whose variants are absent, is ``"skipped"``.

    Parameters
    ----------
    metrics_by_variant : dict
        ``{variant name: FormationMetrics or its metrics.json entry}``, e.g. ``"B-tanh"``,
        ``"A-tanh"``, ``"B-arctan"``.
    distance_tol, initial_ratio, rise_ratio, common_abs, common_rel, settled_m, observer_good,
    observer_loss_ratio, steady_ratio : float
        Thresholds, see ``FormationThresholds`` (fractions, factors, m).

    Returns
    -------
    list of dict
        ``{"id", "claim", "variant", "verdict", "detail"}``, verdict one of ``"reproduced"``,
        ``"not reproduced"``, ``"skipped"`` (``coordinator.studies.claims``) and the reason as
        detail; ``variant`` is ``""`` for claim (g) if there is no law-B / law-A pair.
    """
    th = FormationThresholds(
        distance_tol,
        initial_ratio,
        rise_ratio,
        common_abs,
        common_rel,
        settled_m,
        observer_good,
        observer_loss_ratio,
        steady_ratio,
    )
    return [
        {"id": cid, "claim": statement, "variant": variant, "verdict": v.outcome.value, "detail": v.reason}
        for cid, statement, variant, v in verdicts(as_records(metrics_by_variant), th)
    ]

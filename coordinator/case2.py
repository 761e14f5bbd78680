"""Formation runs (the paper's Case 2): the scenario as given plus optional speed-law variants.

A variant is named ``LAW-SHAPE`` (``B-tanh``, ``A-tanh``, ``B-arctan``, …, PAPER.md §7.3); the
scenario's own law is always run first. Variants run in parallel processes. RUN_DIR gets
``trajectories/<variant>/<vehicle>.npz``, ``metrics.json`` (``variants.<name>``: formation
metrics, ``channel``: delivery counts), ``comparison.md`` and ``figures/`` (the first variant at the
top level, the others in ``figures/<variant>/``).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from coordinator.engine import FormationResult, run_formation
from coordinator.launcher import EngineOptions, run_distributed
from coordinator.parallel import NamedProgress, bind, run_parallel
from coordinator.scenario import Scenario, ScenarioError
from vehicle.formation import FormationGains


def variant_name(g: FormationGains) -> str:
    return f"{g.law}-{g.shape}"


def parse_variant(text: str, base: FormationGains) -> FormationGains:
    """``A-tanh`` → the base gains with law A and shape tanh; a clear error otherwise."""
    law, _, shape = text.partition("-")
    try:
        return replace(base, law=law, shape=shape or base.shape)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ScenarioError(
            f"--compare {text!r}: expected LAW-SHAPE with LAW in A, B and SHAPE in tanh, arctan ({exc})"
        ) from None


def scenario_variants(sc: Scenario, compare: Sequence[str]) -> dict[str, Scenario]:
    out = {variant_name(sc.formation): sc}
    for text in compare:
        g = parse_variant(text, sc.formation)
        out.setdefault(variant_name(g), replace(sc, formation=g))
    return out


def run_variants(
    variants: dict[str, Scenario], run_dir: Path, opts: EngineOptions, progress: NamedProgress | None = None
) -> dict[str, FormationResult]:
    """In-process: the variants in parallel processes; distributed: one distributed run after another."""
    if opts.engine == "inprocess":
        return run_parallel(
            run_formation, {n: (sc, sc.run.observers[0]) for n, sc in variants.items()}, progress
        )
    return {
        n: run_distributed(
            sc,
            sc.run.observers[0],
            run_dir,
            "run" if len(variants) == 1 else f"run-{n}",
            bind(progress, n),
            opts.connect,
            opts.clock,
            opts.speed,
        )  # fmt: skip
        for n, sc in variants.items()
    }


OUTCOMES = {0: "delivered", 1: "superseded", 2: "range", 3: "loss", 4: "outage", 5: "topology"}


def link_metrics(res: FormationResult, names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Per directed link "src->dst", from the receiver's channel events: messages decided,
    delivered, superseded, dropped by reason, delay mean and p95 of the delivered ones (s), and —
    for links from the leader, whose parameter the followers use — the age of information mean and
    p95 (s) of the follower's estimate."""
    out: dict[str, dict[str, Any]] = {}
    for dst, dname in enumerate(names):
        ev = res.events[dname]
        for src, sname in enumerate(names):
            rows = ev[ev[:, 0] == src] if len(ev) else ev
            if src == dst or not len(rows):
                continue
            codes = rows[:, 4].astype(int)
            delivered = rows[codes == 0]
            m: dict[str, Any] = {
                "sent": int(len(rows)),
                "delivered": int((codes == 0).sum()),
                "dropped": {OUTCOMES[c]: int((codes == c).sum()) for c in (1, 2, 3, 4, 5)},
                "delay_mean_s": float(delivered[:, 5].mean()) if len(delivered) else None,
                "delay_p95_s": float(np.percentile(delivered[:, 5], 95)) if len(delivered) else None,
            }
            if src == 0:
                aoi = res.vehicles[dname].traj["aoi"]
                m["aoi_mean_s"], m["aoi_p95_s"] = float(aoi.mean()), float(np.percentile(aoi, 95))
            out[f"{sname}->{dname}"] = m
    return out


def run_case2(
    sc: Scenario,
    run_dir: Path,
    compare: Sequence[str] = (),
    progress: NamedProgress | None = None,
    opts: EngineOptions | None = None,
) -> dict[str, Any]:
    from coordinator import formation_analysis, formation_plots

    opts = opts or EngineOptions(engine=sc.run.engine)
    variants = scenario_variants(sc, compare)
    results = run_variants(variants, run_dir, opts, progress)
    iotas = {v.name: v.iota for v in sc.vehicles}
    switch = None if sc.switch is None else sc.switch.time
    metrics: dict[str, Any] = {
        "scenario": sc.name,
        "duration_s": sc.run.duration,
        "dt_s": sc.run.dt,
        "variants": {},
    }
    figures: list[Path] = []
    for i, (name, res) in enumerate(results.items()):
        tdir = run_dir / "trajectories" / name
        tdir.mkdir(parents=True, exist_ok=True)
        for vname, r in res.vehicles.items():
            np.savez(tdir / f"{vname}.npz", **r.traj)  # type: ignore[arg-type]  # numpy's stub: **kwds as bool
        trajs = {vname: r.traj for vname, r in res.vehicles.items()}
        m = formation_analysis.formation_metrics(trajs, iotas, switch)
        m["tau_max"] = {vname: r.tau_abs_max for vname, r in res.vehicles.items()}
        m["channel"] = res.channel
        m["links"] = link_metrics(res, [v.name for v in sc.vehicles])
        m["engine"] = opts.engine
        m["errors"] = list(res.errors)
        m["wall_s"] = round(res.wall_s, 3)
        metrics["variants"][name] = m
        fig_dir = run_dir / "figures" if i == 0 else run_dir / "figures" / name
        figures += formation_plots.plot_case2(trajs, iotas, switch, fig_dir)
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    (run_dir / "comparison.md").write_text(
        formation_analysis.formation_comparison_markdown(metrics["variants"]), encoding="utf-8"
    )
    print(f"shoal: wrote {run_dir}/metrics.json, comparison.md and {len(figures)} figures", file=sys.stderr)
    return {"run_dir": str(run_dir), "variants": list(results), "figures": [str(f) for f in figures]}

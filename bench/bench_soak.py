"""Soak benchmark: resident memory of every process of a long distributed run (not a test).

    .venv/bin/python bench/bench_soak.py [--duration 3600] [--scenario case2] [--out DIR]
                                         [--interval 2] [--flat-mib 5] [--flat-pct 5]

Runs ``shoal run SCENARIO --set run.duration=D -o OUT/run`` as a subprocess and samples, every
``--interval`` wall seconds, VmRSS, VmHWM (peak) and RssAnon (anonymous memory: what is not
reclaimable file pages) from /proc/<pid>/status of the coordinator and of every process under it:
the children listed in OUT/run/run.json (recorder, one process per AUV) and the others (figure
workers, multiprocessing's resource tracker), found by walking /proc. Simulated time is
interpolated from the coordinator's progress lines (one per 10 %); the run proper is the lockstep
phase, from the first progress line to the 100 % one or, when that is missing, to the final write
of run.json (the children have exited, within a second of the last window), so the coordinator's
start-up and its read-back and figures afterwards count only in the peak (VmHWM covers the whole
process life).

Prints one row per process: RSS at 10 %, 50 % and 100 % of the simulated run, growth from 25 %
to the end (MiB, and MiB per simulated hour, two-point and least-squares), peak VmHWM, the peak
of the sampled RssAnon (a short peak between two samples is missed: use a small ``--interval``)
and a verdict: "flat" when the growth is at most max(--flat-mib, --flat-pct % of the RSS at 25 %),
else "GROWS". Writes OUT/soak_samples.csv and OUT/soak_rss.png. Exit status 0 when the shoal run
returned 0, whatever the verdicts.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PCT = re.compile(r"\s(\d+)%")


@dataclass
class Proc:
    label: str
    pid: int
    t: list[float] = field(default_factory=list)  # wall s since launch
    rss: list[float] = field(default_factory=list)  # MiB
    hwm: list[float] = field(default_factory=list)  # MiB
    anon: list[float] = field(default_factory=list)  # MiB


def read_status(pid: int, parent: int | None) -> tuple[float, float, float] | None:
    """(VmRSS, VmHWM, RssAnon) in MiB, or None once the process is gone (or the pid is no longer
    a child of ``parent``)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    f = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
    if "VmRSS" not in f or (parent is not None and int(f["PPid"]) != parent):
        return None  # a zombie has no VmRSS; a different PPid means the pid was reused
    return tuple(int(f[k].split()[0]) / 1024 for k in ("VmRSS", "VmHWM", "RssAnon"))  # type: ignore[return-value]


def descendants(root: int) -> dict[int, tuple[int, str]]:
    """Every live process under ``root``: pid -> (parent pid, label from its command line)."""
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            parents[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out: dict[int, tuple[int, str]] = {}
    frontier = [root]
    while frontier:
        kids = [pid for pid, pp in parents.items() if pp in frontier and pid not in out]
        for pid in kids:
            out[pid] = (parents[pid], _label(pid))
        frontier = kids
    return out


def _label(pid: int) -> str:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return f"process {pid}"
    if "resource_tracker" in cmd:
        return "resource tracker"
    return f"{'worker' if 'multiprocessing' in cmd else 'process'} {pid}"


def read_record(path: Path) -> dict[str, Any] | None:
    """RUN_DIR/run.json, or None before it is written (it is replaced atomically)."""
    try:
        data: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data


def pump(stream: IO[str], sink: IO[str] | None, progress: list[tuple[float, float]], t0: float) -> None:
    """Echo a pipe; from each progress line keep (wall since launch, fraction of the run done)."""
    for line in stream:
        if sink is not None:
            sink.write(line)
            sink.flush()
        if "sim-s per wall-s" in line and (pcts := PCT.findall(line)):
            progress.append((time.perf_counter() - t0, min(int(p) for p in pcts) / 100))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=3600.0, help="simulated seconds")
    ap.add_argument("--scenario", default="case2")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default a new temp dir)")
    ap.add_argument("--interval", type=float, default=2.0, help="wall seconds between samples")
    ap.add_argument("--flat-mib", type=float, default=5.0, help="flat if the growth is at most this many MiB")
    ap.add_argument("--flat-pct", type=float, default=5.0, help="or at most this %% of the RSS at 25 %%")
    args = ap.parse_args()
    out = (args.out or Path(tempfile.mkdtemp(prefix="soak-"))).resolve()
    run_dir, dur = out / "run", args.duration
    if run_dir.exists() and any(run_dir.iterdir()):
        ap.error(f"{run_dir} is not empty (an earlier soak run?): choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "coordinator.cli", "run", args.scenario,
           "--set", f"run.duration={dur}", "-o", str(run_dir)]  # fmt: skip
    print(f"# bench_soak: {args.scenario}, {dur:g} s simulated, distributed; {os.cpu_count()} cores")
    print(f"# {' '.join(cmd)}", flush=True)
    progress: list[tuple[float, float]] = []
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stderr is not None
    readers = [
        threading.Thread(target=pump, args=(p.stdout, None, [], t0), daemon=True),
        threading.Thread(target=pump, args=(p.stderr, sys.stderr, progress, t0), daemon=True),
    ]
    for r in readers:
        r.start()
    procs = [Proc("coordinator", p.pid)]
    named: dict[int, str] = {}  # pid -> role and name, from run.json
    have_children = False
    t_done: float | None = None  # when run.json left status "running": the children have exited
    next_sample = time.perf_counter()
    try:
        while p.poll() is None:
            if t_done is None and (rec := read_record(run_dir / "run.json")) is not None:
                if not have_children:
                    named.update({c["pid"]: f"{c['role']} {c['name']}" for c in rec.get("processes", [])})
                    have_children = True
                if rec.get("status") != "running":
                    t_done = time.perf_counter() - t0
            now = time.perf_counter()
            if now >= next_sample:
                known = {pr.pid: pr for pr in procs}
                under = descendants(p.pid)
                procs += [Proc(lab, pid) for pid, (_, lab) in under.items() if pid not in known]
                for pr in procs:
                    pr.label = named.get(pr.pid, pr.label)
                    if pr.pid != p.pid and pr.pid not in under:
                        continue  # gone (or its pid reused outside the run)
                    s = read_status(pr.pid, None if pr.pid == p.pid else under[pr.pid][0])
                    if s is not None:
                        pr.t.append(now - t0)
                        pr.rss.append(s[0])
                        pr.hwm.append(s[1])
                        pr.anon.append(s[2])
                next_sample += args.interval
            # run.json appears once and there is no cross-process event to wait on: poll it at 10 Hz
            cap = 0.5 if have_children else 0.1
            time.sleep(max(0.0, min(cap, next_sample - time.perf_counter())))
    finally:
        if p.poll() is None:
            p.terminate()
        rc = p.wait()
        for r in readers:
            r.join(timeout=5)
    wall = time.perf_counter() - t0
    if progress and progress[-1][1] < 1.0 and t_done is not None:
        progress.append((t_done, 1.0))  # the last window is not always reported as 100 %
    report(procs, progress, wall, dur, rc, run_dir, out, args)
    sys.exit(0 if rc == 0 else 1)


def report(
    procs: list[Proc],
    progress: list[tuple[float, float]],
    wall: float,
    dur: float,
    rc: int,
    run_dir: Path,
    out: Path,
    args: argparse.Namespace,
) -> None:
    if progress:
        pw, pf = np.array([w for w, _ in progress]), np.array([f for _, f in progress])
        t_end = pw[-1] if pf[-1] >= 1.0 else wall
    else:  # no progress lines: the fraction of wall time after run.json (start-up not excluded)
        pw, pf, t_end = np.array([0.0, wall]), np.array([0.0, 1.0]), wall
    with (out / "soak_samples.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["process", "pid", "wall_s", "sim_s", "phase", "rss_mib", "hwm_mib", "anon_mib"])
        for pr in procs:
            for ts, rs, hs, an in zip(pr.t, pr.rss, pr.hwm, pr.anon, strict=True):
                phase = "startup" if ts < pw[0] else "run" if ts <= t_end else "after"
                sim_s = f"{np.interp(ts, pw, pf) * dur:.1f}" if phase == "run" else ""
                w.writerow(
                    [pr.label, pr.pid, f"{ts:.2f}", sim_s, phase, f"{rs:.2f}", f"{hs:.2f}", f"{an:.2f}"]
                )
    print()
    print(
        "| process | RSS at 10 % / 50 % / 100 % (MiB) | growth 25 % → end (MiB) | growth (MiB per sim-h) "
        "| fit slope 25 % → end (MiB per sim-h) | peak VmHWM (MiB) | peak RssAnon sampled (MiB) | verdict |"
    )
    print("|---|---|---|---|---|---|---|---|")
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for pr in procs:
        t, rss = np.array(pr.t), np.array(pr.rss)
        run = (t >= pw[0]) & (t <= t_end)
        sim, r = np.interp(t[run], pw, pf) * dur, rss[run]
        series[pr.label] = (sim, r)
        peak = f"{max(pr.hwm):.1f} | {max(pr.anon):.1f}" if pr.hwm else "– | –"
        if len(sim) < 3 or sim[-1] < 0.9 * dur:
            print(f"| {pr.label} | – | – | – | – | {peak} | n/a ({len(sim)} samples in the run) |")
            continue
        at = {q: float(np.interp(q * dur, sim, r)) for q in (0.1, 0.25, 0.5)}
        grow = r[-1] - at[0.25]
        hours = (sim[-1] - 0.25 * dur) / 3600
        late = sim >= 0.25 * dur
        fit = float(np.polyfit(sim[late] / 3600, r[late], 1)[0]) if late.sum() >= 2 else float("nan")
        flat = grow <= max(args.flat_mib, args.flat_pct / 100 * at[0.25])
        print(
            f"| {pr.label} | {at[0.1]:.1f} / {at[0.5]:.1f} / {r[-1]:.1f} | {grow:+.2f} | {grow / hours:+.2f} "
            f"| {fit:+.2f} | {peak} | {'flat' if flat else 'GROWS'} |"
        )
    print()
    print(f"wall time: {wall:.1f} s for {dur:g} s simulated ({dur / wall:.1f}× real time)")
    print(f"shoal exit status: {rc}")
    metrics = run_dir / "metrics.json"
    if metrics.is_file():
        for name, m in json.loads(metrics.read_text()).get("variants", {}).items():
            if "errors" in m:
                print(f"metrics.json variants.{name}: errors = {m['errors']}, lockstep {m.get('wall_s')} s")
    else:
        print(f"no {metrics}")
    plot(series, dur, out / "soak_rss.png", args.scenario)
    print(f"samples: {out / 'soak_samples.csv'}; figure: {out / 'soak_rss.png'}; run: {run_dir}")


def plot(series: dict[str, tuple[np.ndarray, np.ndarray]], dur: float, path: Path, scenario: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, (sim, rss) in series.items():
        ax.plot(sim, rss, label=label)
    ax.axvline(0.25 * dur, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("RSS (MiB)")
    ax.set_title(f"{scenario}, {dur:g} s distributed: resident memory per process")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()

"""Benchmark: where a lockstep window's wall time goes, against a bare Zenoh barrier (not a test).

    .venv/bin/python bench/bench_window.py [--scale 3,10,30] [--duration 60] [--ticks 2000]
        [--listen all] [--realtime 30]

1. **Bare barriers**, on the transport of a run (the coordinator's session is the router, every
   worker a client on loopback, the same QoS) with no simulation and no authentication, each
   worker handing every sample from Zenoh's thread to its main thread through a queue as a vehicle
   process does:

   * *barrier*: one tick out, N acks back;
   * *barrier + exchange*: on each tick every worker also publishes one small message that all the
     others receive, and acks once it holds the N − 1 others' messages of the tick (the pattern of a
     lockstep window of the ideal channel, where every vehicle broadcasts its path parameter); with
     ``--listen leader`` every worker still publishes, but only worker 0's message reaches the
     others, and each acks once it holds it.

2. **shoal**: a distributed run of N AUVs line abreast (NDO), and the same scenario in-process,
   with ``channel.listen`` as given (``all``: every vehicle hears every other; ``leader``: only the
   leader's messages, docs/channels.md §15).
   Each window's phases are read from the run log's receive times (the recorder's clock, so one
   hop later than the senders'): from the grant to the last vehicle's coordination message
   (waiting for the grant and the inputs, and simulating), from there to the last telemetry block,
   to the last ack, and from the last ack to the next grant (the coordinator's bookkeeping and the
   grant's hop). Medians over the windows of 0.1 s (the first window is one step and is left out).
   The CPU of a window is that of every process of the run (user and system), from a run of the
   full duration less one of a third of it, over the difference in windows.

3. **Real time** (``--realtime 30``): the same distributed runs paced at ``--clock realtime --speed 1``;
   the lag of each grant behind its wall-clock schedule, from ``run.json``: median, 99th
   percentile, largest, and how late the run ended.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from bench_distributed import line_abreast  # noqa: E402

from channel import keys, wire  # noqa: E402
from channel.zconfig import listen_locators, local_config, reliable_publisher  # noqa: E402
from coordinator.engines.clock import lockstep_windows  # noqa: E402
from coordinator.engines.distributed import run_distributed  # noqa: E402
from coordinator.engines.inprocess import run_formation  # noqa: E402
from coordinator.engines.options import EngineOptions  # noqa: E402
from coordinator.recording.runlog import read_log  # noqa: E402
from coordinator.scenario.spec import Scenario, load  # noqa: E402


def worker(locator: str, index: int, n: int, exchange: str) -> None:
    """One bare worker: answers every tick with an ack, after the messages of the tick it listens to:
    none (``exchange`` empty), every other worker's (``all``) or worker 0's (``leader``)."""
    import zenoh

    work: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
    with zenoh.open(local_config("client", connect=[locator])) as s:
        subs = [s.declare_subscriber("bare/tick", lambda smp: work.put(("t", smp.payload.to_bytes())))]
        heard = {"all": "bare/x/*", "leader": "bare/x/0" if index else ""}.get(exchange, "")
        need = {"all": n - 1, "leader": 1 if index else 0}.get(exchange, 0)
        if heard:
            subs.append(s.declare_subscriber(heard, lambda smp: work.put(("x", smp.payload.to_bytes()))))
        ack = reliable_publisher(s, f"bare/ack/{index}", bulk=True)
        mine = reliable_publisher(s, f"bare/x/{index}")
        token = s.liveliness().declare_token(f"bare/alive/{index}")
        held: dict[int, int] = {}
        tick = -1
        while True:
            kind, data = work.get()
            w = int.from_bytes(data[:4], "big")
            if kind == "t":
                if w == 0xFFFFFFFF:
                    break
                tick = w
                if exchange:
                    mine.put(data[:4] + index.to_bytes(4, "big"))
            elif int.from_bytes(data[4:8], "big") != index:
                held[w] = held.get(w, 0) + 1
            if tick >= 0 and held.get(tick, 0) == need:
                held.pop(tick, None)
                ack.put(tick.to_bytes(4, "big"))
                tick = -1
        token.undeclare()
        for sub in subs:
            sub.undeclare()


def bare(n: int, ticks: int, exchange: str) -> float:
    """Median wall time (ms) of one tick of a bare barrier of ``n`` workers."""
    import zenoh

    router = local_config("router", listen=["tcp/127.0.0.1:0"], adminspace=True)
    acks: queue.SimpleQueue[int] = queue.SimpleQueue()
    alive: queue.SimpleQueue[str] = queue.SimpleQueue()
    with zenoh.open(router) as s:
        locator = listen_locators(s)[0]
        s.declare_subscriber(
            "bare/ack/*", lambda smp: acks.put(int.from_bytes(smp.payload.to_bytes(), "big"))
        )
        s.liveliness().declare_subscriber(
            "bare/alive/*", lambda smp: alive.put(str(smp.key_expr)), history=True
        )
        tick = reliable_publisher(s, "bare/tick")
        cmd = [sys.executable, __file__, "--worker", locator, "--n", str(n), "--exchange", exchange]
        procs = [subprocess.Popen([*cmd, "--index", str(i)]) for i in range(n)]
        try:
            for _ in range(n):
                alive.get(timeout=120)
            time.sleep(0.5)  # the workers' subscriptions reach the router after their tokens
            times = np.empty(ticks)
            for w in range(ticks):
                t0 = time.perf_counter()
                tick.put(w.to_bytes(4, "big"))
                got = 0
                while got < n:
                    got += acks.get(timeout=30) == w
                times[w] = time.perf_counter() - t0
            tick.put((0xFFFFFFFF).to_bytes(4, "big"))
            for p in procs:
                p.wait(timeout=30)
        finally:
            for p in procs:
                p.kill()
    return float(np.median(times[ticks // 10 :]) * 1e3)


def _cpu() -> float:
    """CPU seconds (user + system) of this process and of its children that have ended."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def phases(log_path: Path, n: int) -> dict[str, float]:
    """Median ms per window of each phase (module docstring), from the recorder's receive times."""
    log = read_log(log_path)
    rid = log.run_id

    def by_window(key: str) -> dict[int, int]:
        out: dict[int, int] = {}
        for e in log.entries(key):
            m = wire.decode_runtime(e.data)
            out.setdefault(m.w, e.log_time)
        return out

    grants = by_window(keys.clock(rid))
    acks = [by_window(keys.ack(rid, i)) for i in range(n)]
    tel = [by_window(keys.telemetry(rid, i)) for i in range(n)]
    s_first: list[dict[int, int]] = []
    for i in range(n):
        got: dict[int, int] = {}
        for e in log.entries(keys.path_param(rid, i)):
            w = round(wire.decode(e.data).t * 10)  # sent at step 100 w, in window w
            got.setdefault(w, e.log_time)
        s_first.append(got)
    rows = []
    for w in range(1, max(grants)):
        if w + 1 not in grants or not all(w in a for a in acks):
            continue
        g, nxt = grants[w], grants[w + 1]
        s_last = max(s[w] for s in s_first if w in s)
        t_last = max(t[w] for t in tel)
        a_last = max(a[w] for a in acks)
        rows.append((s_last - g, t_last - s_last, a_last - t_last, nxt - a_last, nxt - g))
    med = np.median(np.array(rows, dtype=np.float64), axis=0) / 1e6
    names = ("grant to s", "s to telemetry", "telemetry to ack", "ack to next grant", "window")
    return dict(zip(names, med.tolist(), strict=True))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scale", default="3,10,30")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--realtime", default="", help="N,... to run paced at real time (speed 1)")
    ap.add_argument("--listen", default="all", choices=("all", "leader"), help="channel.listen of the runs")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--index", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--exchange", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker, args.index, args.n, args.exchange)
        return
    scale = [int(x) for x in args.scale.split(",")]
    base = load(
        ROOT / "scenarios" / "case2.toml",
        [f"run.duration={args.duration}", "run.observers=['ndo']", f"channel.listen='{args.listen}'"],
    )
    third = load(
        ROOT / "scenarios" / "case2.toml",
        [f"run.duration={args.duration / 3}", "run.observers=['ndo']", f"channel.listen='{args.listen}'"],
    )
    warm = load(ROOT / "scenarios" / "case2.toml", ["run.duration=1", "run.observers=['ndo']"])
    print(
        f"# Lockstep windows, N AUVs line abreast (NDO), {args.duration:g} s, listen = {args.listen}; "
        f"{os.cpu_count()} cores"
    )
    print("| N | bare barrier (ms) | bare barrier + exchange (ms) | in-process per window (ms) "
          "| shoal window (ms) | grant to s | s to telemetry | telemetry to ack | ack to next grant "
          "| windows/s | CPU per window, all processes (ms) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in scale:
            sc = line_abreast(base, n)
            nw = len(lockstep_windows(sc))
            b0 = bare(n, args.ticks, exchange="")
            b1 = bare(n, args.ticks, exchange=args.listen)
            run_formation(line_abreast(warm, n), "ndo")  # the kernels loaded
            t0 = time.perf_counter()
            run_formation(sc, "ndo")
            inproc = (time.perf_counter() - t0) / nw * 1e3
            d = Path(tmp) / f"n{n}"
            cpu0 = _cpu()
            res = run_distributed(sc, "ndo", d, None)
            cpu1 = _cpu()
            short = line_abreast(third, n)
            run_distributed(short, "ndo", Path(tmp) / f"n{n}-short", None)
            # the marginal CPU of a window: start-up, read-back and exit cancel out
            cpu = ((cpu1 - cpu0) - (_cpu() - cpu1)) / (nw - len(lockstep_windows(short))) * 1e3
            p = phases(d / "run.mcap", n)
            print(
                f"| {n} | {b0:.2f} | {b1:.2f} | {inproc:.2f} | {p['window']:.2f} | {p['grant to s']:.2f} "
                f"| {p['s to telemetry']:.2f} | {p['telemetry to ack']:.2f} | {p['ack to next grant']:.2f} "
                f"| {nw / res.wall_s:.1f} | {cpu:.2f} |",
                flush=True,
            )
        if args.realtime:
            realtime(base, [int(x) for x in args.realtime.split(",")], Path(tmp))


def realtime(base: Scenario, scale: list[int], tmp: Path) -> None:
    """The lag table of runs paced at real time (module docstring, part 3)."""
    print()
    print(f"# --clock realtime --speed 1, {base.run.duration:g} s")
    print("| N | windows | lag p50 (ms) | lag p99 (ms) | lag max (ms) | final lag (ms) | late windows |")
    print("|---|---|---|---|---|---|---|")
    for n in scale:
        d = tmp / f"rt{n}"
        run_distributed(line_abreast(base, n), "ndo", d, EngineOptions(clock="realtime", speed=1.0))
        f = json.loads((d / "run.json").read_text())["realtime"]
        print(
            f"| {n} | {f['windows']} | {f['lag_p50_s'] * 1e3:.1f} | {f['lag_p99_s'] * 1e3:.1f} "
            f"| {f['lag_max_s'] * 1e3:.1f} | {f['lag_final_s'] * 1e3:.1f} | {f['late_windows']} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

"""Benchmark: how fast a distributed run notices and survives faults (not a test).

    .venv/bin/python bench/bench_faults.py [--trials 5] [--duration 12] [--out DIR]

Every trial starts ``shoal run case2 --set run.duration=D`` as an OS process and, once vehicle 0
has acked window 20 (t = 2 s), does one thing to it:

* ``follower``: SIGKILL f2. Detection = the coordinator's ``detected_at`` (metrics.json) minus the
  kill time; the run must finish with the others.
* ``hung``: SIGSTOP f2: it is there but silent, until its sealed heartbeat has been missing 2 s.
* ``leader``: SIGKILL the leader; also reports the followers' age of information at the end.
* ``recorder``: SIGKILL the recorder. Time until ``shoal run`` has exited and every child is gone.
* ``coordinator``: SIGKILL ``shoal run`` itself. Time until every vehicle and the recorder are gone.
* ``sigterm``: SIGTERM ``shoal run``. Time until it and every child are gone; run.json's status.
* ``no-credentials``: open a Zenoh session with the run's router without credentials, and with a
  wrong password: refused or not, and how long the refusal takes.

It prints one table row per kind: trials, median and max of the time measured, and what every
trial showed. Times are wall seconds on this machine, which is noisy: a trial shares two cores
with four shoal processes.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import msgpack
import zenoh

from channel import keys
from channel.zconfig import local_config
from coordinator.recording.runlog import read_log

ROOT = Path(__file__).resolve().parents[1]
KINDS = ("follower", "hung", "leader", "recorder", "coordinator", "sigterm", "no-credentials")


def _environ(pid: int) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(e.decode(errors="replace").split("=", 1) for e in raw if b"=" in e)


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(") ", 1)[-1][0] != "Z"
    except FileNotFoundError:
        return False


def _gone(pids: list[int], t0: float, timeout: float = 30.0) -> float:
    """Seconds from ``t0`` (monotonic) until none of ``pids`` is alive; inf after ``timeout``."""
    while time.monotonic() - t0 < timeout:
        if not any(_alive(p) for p in pids):
            return time.monotonic() - t0
        time.sleep(0.005)
    return float("inf")


def _start(out: Path, duration: float) -> tuple[subprocess.Popen[bytes], dict[str, Any]]:
    cmd = [sys.executable, "-m", "coordinator.cli", "run", "case2", "--set", f"run.duration={duration}",
           "-o", str(out)]  # fmt: skip
    err = (out.parent / f"{out.name}.err").open("wb")
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if p.poll() is not None:
            raise RuntimeError(f"shoal run exited with {p.returncode}")
        f = out / "run.json"
        if f.is_file():
            run: dict[str, Any] = json.loads(f.read_text())
            if run.get("status") == "running":
                return p, run
        time.sleep(0.01)
    raise TimeoutError("the run did not start")


def _pid(run: dict[str, Any], name: str) -> int:
    return next(int(p["pid"]) for p in run["processes"] if p["name"] == f"run-{name}")


def _session(locator: str, user: str | None, password: str | None) -> zenoh.Session:
    return zenoh.open(local_config("client", connect=[locator], user=user, password=password))


def _await_window(run: dict[str, Any], w: int) -> None:
    env = _environ(_pid(run, "f1"))
    q: queue.SimpleQueue[int] = queue.SimpleQueue()
    with _session(run["router"], env["SHOAL_ZENOH_USER"], env["SHOAL_ZENOH_PASSWORD"]) as s:
        sub = s.declare_subscriber(
            keys.ack(run["run_id"], 0), lambda x: q.put(msgpack.unpackb(x.payload.to_bytes())["w"])
        )
        while q.get(timeout=60) < w:
            pass
        sub.undeclare()


def trial(kind: str, out: Path, duration: float) -> dict[str, Any]:
    p, run = _start(out, duration)
    children = [int(c["pid"]) for c in run["processes"]]
    try:
        if kind == "no-credentials":
            res: dict[str, Any] = {}
            for label, user, pw in (("none", None, None), ("wrong", "shoal-x", "wrong")):
                t0 = time.monotonic()
                try:
                    _session(run["router"], user, pw).close()
                    res[label] = "CONNECTED"
                except zenoh.ZError:
                    res[label] = "refused"
                res[f"{label}_s"] = time.monotonic() - t0
            p.wait(timeout=120)
            return {"time": max(res["none_s"], res["wrong_s"]), "shows": f"{res['none']}/{res['wrong']}"}
        _await_window(run, 20)
        t_wall, t0 = time.time(), time.monotonic()
        if kind in ("follower", "leader", "recorder"):
            os.kill(_pid(run, {"follower": "f2"}.get(kind, kind)), signal.SIGKILL)
        elif kind == "hung":
            os.kill(_pid(run, "f2"), signal.SIGSTOP)
        elif kind == "coordinator":
            p.kill()
        else:
            p.send_signal(signal.SIGTERM)
        if kind == "coordinator":
            return {"time": _gone(children, t0), "shows": "all children gone"}
        rc = p.wait(timeout=120)
        t_exit = time.monotonic() - t0
        t_all = _gone(children, t0)
        if kind in ("recorder", "sigterm"):
            log = read_log(out / "run.mcap")
            status = json.loads((out / "run.json").read_text())["status"]
            rows = log.telemetry(0)["t"].size
            return {
                "time": max(t_exit, t_all),
                "shows": f"exit {rc}, run.json {status}, log {rows} rows readable",
            }
        m = json.loads((out / "metrics.json").read_text())["variants"]["B-tanh"]
        (lost,) = m["vehicle_loss"]["lost"]
        shows = f"exit {rc}, lost {lost['vehicle']} at {lost['t_s']:.2f} s"
        if kind == "leader":
            aoi = m["vehicle_loss"]["leader_aoi_at_end_s"]
            shows += ", AoI at end " + "/".join(f"{a:.1f}" for a in aoi.values()) + " s"
        return {"time": lost["detected_at"] - t_wall, "shows": shows}
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--duration", type=float, default=12.0, help="simulated seconds per run")
    ap.add_argument("--kinds", default=",".join(KINDS), help=f"comma-separated subset of {','.join(KINDS)}")
    ap.add_argument(
        "--out", type=Path, default=None, help="where the runs go (default: a temporary directory)"
    )
    a = ap.parse_args()
    kinds = a.kinds.split(",")
    for k in kinds:
        if k not in KINDS:
            ap.error(f"--kinds: unknown {k!r}, allowed {','.join(KINDS)}")
    base = a.out or Path(tempfile.mkdtemp(prefix="shoal-faults-"))
    measured = {
        "follower": "kill → detected", "hung": "SIGSTOP → detected", "leader": "kill → detected",
        "recorder": "kill → all exited",
        "coordinator": "kill → all children gone", "sigterm": "SIGTERM → all exited",
        "no-credentials": "refusal takes",
    }  # fmt: skip
    print(f"runs in {base}", file=sys.stderr)
    print("| fault | trials | measured | median (s) | max (s) | every trial showed |")
    print("|---|---|---|---|---|---|")
    for kind in kinds:
        times, shows = [], []
        for i in range(a.trials):
            r = trial(kind, base / f"{kind}-{i}", a.duration)
            times.append(r["time"])
            shows.append(r["shows"])
            print(f"  {kind} {i}: {r['time']:.3f} s, {r['shows']}", file=sys.stderr)
        same = sorted(set(shows))
        shown = "; ".join(same[:3]) + (" …" if len(same) > 3 else "")
        med, worst = statistics.median(times), max(times)
        row = [kind, str(a.trials), measured[kind], f"{med:.3f}", f"{worst:.3f}", shown]
        print("| " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()

"""Mutation check of the simulator: does the test selection of each module catch a wrong sign, an
off-by-one, a lost term, a wrong unit or a wrong stream index in it (not a test).

    .venv/bin/python bench/mutations.py [--jobs 2] [--only NAME,...] [--tests "PATH ..."]
                                        [--interpreted] [--json PATH] [--keep] [--patterns]

Each mutant is ONE textual change of one source line: ``old`` must occur exactly once in its file,
inside the named function (``Class.method`` or a plain name). Before anything runs every mutant's
pattern is checked against the sources; one that no longer matches (its file was edited) stops the
check with exit status 3 and a line naming the mutant, so the list is updated rather than silently
shrunk. Each mutant runs only its module's tests (``Mutation.tests``, the selections below).

The work tree is never modified. The check copies the repository's files (``git ls-files
--cached --others --exclude-standard``: tracked ones and new ones git does not ignore, their content
in the work tree when it starts) once into a scratch directory under the system's temp dir, and each
run works on a fresh copy of that snapshot in one of ``--jobs`` slot directories; everything under
the scratch directory is removed at the end, also after an error, a Ctrl-C or SIGTERM (the pytest
processes, each in a session of its own, are killed first). pytest runs from the copy with
``PYTHONPATH`` = the copy (checked before each run: the copy's packages are imported, not the
editable install of the work tree).

Compiled kernels: ``vehicle.compiled`` keys its disk cache by a hash of every ``vehicle/`` module
that holds kernels, and numba keys it by the directory of the source, so all runs share one
``SHOAL_CACHE_DIR`` and each slot keeps its directory: a mutant outside those modules loads the
kernels its slot compiled before, and a mutant of a kernel module (observers, control, formation,
fractional, trigger) gets a cache of its own and compiles what its tests call (up to a minute for
the member step; interpreted, the trigger's tests alone take several minutes).

First the union of every selection runs on the unmutated copy (split over the slots, which also
fills each slot's kernel cache); it must pass, otherwise the check stops (exit status 2).
A mutant is killed when at least one test fails or errors (or the run times out). The failing tests
are then run once more, and those that pass that time are reported apart as flaky, not as catching
the mutant.

Prints a Markdown table (mutant | module:function | change | killed by | wall s), the sum of the
per-run times beside the total wall time, and a final line saying whether every mutant was killed;
exit status 0 if so, 1 otherwise. ``--json`` writes the full node ids of the failing tests per run.
``--tests`` replaces every mutant's selection, ``--interpreted`` runs everything with SHOAL_JIT=0,
``--only`` picks mutants by substrings of their names, ``--patterns`` only checks that every
mutant still matches (exit status 0 or 3; a second). Time (BENCHMARKS.md §18, ``make mutate``):
46.5 min wall, 88 min of runs, on the 2-core machine at a load average of 18–29; about 10 min
wall estimated on an idle one (not measured).
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
RUN_TIMEOUT_S = 900.0  # one pytest run; each test has its own timeout (pyproject.toml) besides


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # relative to the repository root
    function: str  # "name", "Class.method", or "" for a module-level line
    old: str
    new: str
    tests: tuple[str, ...]  # the selection that covers the module (pytest paths or node ids)

    def __post_init__(self) -> None:
        if not (isinstance(self.tests, tuple) and self.tests and all(isinstance(t, str) for t in self.tests)):
            raise TypeError(
                f"mutant {self.name!r}: tests must be a non-empty tuple of paths, got {self.tests!r}"
            )


# the selections, per module (each mutant runs its module's; new test files belong to them)
OBSERVERS = ("tests/unit/test_observers.py", "tests/unit/test_observer_reference.py")
CONTROL = ("tests/unit/test_control.py",)
FORMATION = ("tests/unit/test_formation.py",)
FRACTIONAL = ("tests/unit/test_fractional.py",)
LINKS = ("tests/channel/test_links.py", "tests/channel/test_sonar.py")
EMULATION = (
    "tests/channel/test_emulation.py",
    "tests/unit/test_formation_links.py",
    "tests/channel/test_inbox_laws.py",
    "tests/channel/test_medium_laws.py",
)
CHECKPOINT = (
    "tests/unit/test_checkpoint.py",
    "tests/channel/test_medium.py::test_a_restored_medium_decides_like_the_original",
    "tests/channel/test_medium_laws.py::test_a_restored_medium_still_loses_what_arrives_while_it_transmits",
    "tests/channel/test_sonar.py::test_a_restored_inbox_decides_like_the_original",
)
MEDIUM = (
    "tests/channel/test_medium.py",
    "tests/channel/test_medium_truth.py",
    "tests/channel/test_medium_laws.py",
)
ACCESS = ("tests/channel/test_access.py", "tests/channel/test_medium_laws.py")
PHY = (
    "tests/channel/test_phy.py",
    "tests/channel/test_sonar.py",
    "tests/channel/test_link_budget_cli.py",
    "tests/channel/test_absorption_depth.py",
    "tests/channel/test_budget_quadrature.py",
)
TRIGGER = ("tests/unit/test_trigger.py", "tests/unit/test_trigger_truth.py")
AUTH = ("tests/channel/test_auth.py", "tests/channel/test_wire.py", "tests/channel/test_auth_limits.py")
FLOOD = ("tests/channel/test_flood.py",)
RUNLOG = (
    "tests/unit/test_runlog_stream.py",
    "tests/unit/test_write_errors.py",
    "tests/unit/test_runlog_cuts.py",
)
RESUME = ("tests/unit/test_checkpoint.py", "tests/unit/test_resume_point.py")

GAINS = "k_s, mu1, mu2, mu3, e1, e2, lam = gains"
OBS, LNK, EMU, MED = "vehicle/observers.py", "channel/links.py", "channel/emulation.py", "channel/medium.py"
ACC, PHYS, TRG = "channel/access.py", "channel/phy.py", "vehicle/trigger.py"
DEC = "u_jit, u_loss, u_next = float(draws[0]), float(draws[1]), float(draws[2])"
FOSMO_OMEGA = "om = k_s * vt + dm + vtd"
FOSMO_G = "G_hat + dt * (dm1 + k_s * vtd + reach)"
TOKENS = "tokens = min(self.burst, tokens + (t - then) * self.rate)"

M = Mutation
MUTATIONS = [
    # the FOSMO, the ISMC, the formation law and the SOE (compiled kernels: a cache of their own)
    M("zero D^m in Ω", OBS, "fosmo_channel", FOSMO_OMEGA, "om = k_s * vt + vtd", OBSERVERS),
    M("negate D^m in Ω", OBS, "fosmo_channel", FOSMO_OMEGA, "om = k_s * vt - dm + vtd", OBSERVERS),
    M("zero D^(m+1) in Ĝ̇", OBS, "fosmo_channel", FOSMO_G, "G_hat + dt * (k_s * vtd + reach)", OBSERVERS),
    M(
        "negate D^(m+1) in Ĝ̇",
        OBS,
        "fosmo_channel",
        FOSMO_G,
        "G_hat + dt * (-dm1 + k_s * vtd + reach)",
        OBSERVERS,
    ),
    M("negate μ1", OBS, "fosmo_channel", GAINS, GAINS + "; mu1 = -mu1", OBSERVERS),
    M("negate μ2", OBS, "fosmo_channel", GAINS, GAINS + "; mu2 = -mu2", OBSERVERS),
    M("negate μ3", OBS, "fosmo_channel", GAINS, GAINS + "; mu3 = -mu3", OBSERVERS),
    M("negate k_s", OBS, "fosmo_channel", GAINS, GAINS + "; k_s = -k_s", OBSERVERS),
    M(
        "negate the ω̂ adaptation",
        OBS,
        "fosmo_channel",
        "omega_hat + lam * dt * a,",
        "omega_hat - lam * dt * a,",
        OBSERVERS,
    ),
    M(
        "flip the ISMC's Φ̂ term",
        "vehicle/control.py",
        "_channel",
        "vd_dot - phi * sg",
        "vd_dot + phi * sg",
        CONTROL,
    ),
    M(
        "flip the formation saturation",
        "vehicle/formation.py",
        "follower_speed",
        "u = u_leader + k_delta * sat",
        "u = u_leader - k_delta * sat",
        FORMATION,
    ),
    M(
        "flip the SOE history weight",
        "vehicle/fractional.py",
        "soe_advance",
        "acc += wf[j] * h",
        "acc -= wf[j] * h",
        FRACTIONAL,
    ),
    # channel/links.py: delay, loss, Markov chains, streams
    M(
        "soft range edge: sign of (d − d50)",
        LNK,
        "RangeLoss.per_range",
        "z = (distance_m - self.d50_m) / self.width_m",
        "z = (self.d50_m - distance_m) / self.width_m",
        LINKS,
    ),
    M(
        "min delay without T_pre",
        LNK,
        "min_delay_s",
        "model.latency_s + model.preamble_s + over + bits / model.bitrate_bps",
        "model.latency_s + over + bits / model.bitrate_bps",
        LINKS,
    ),
    M("frame size in bytes, not bits", LNK, "_frame_bits", "return 8 * frame", "return frame", LINKS),
    M(
        "outage end inclusive",
        LNK,
        "decide",
        "o.t_start_s <= t_send_s < o.t_end_s",
        "o.t_start_s <= t_send_s <= o.t_end_s",
        LINKS,
    ),
    M(
        "loss without PER_phy",
        LNK,
        "decide",
        "(1.0 - per_r) * (1.0 - per_phy) * (1.0 - h)",
        "(1.0 - per_r) * (1.0 - h)",
        LINKS,
    ),
    M(
        "hard cut-off at d >= range",
        LNK,
        "decide",
        "if distance_m > model.range_m:",
        "if distance_m >= model.range_m:",
        LINKS,
    ),
    M(
        "GE good→bad drawn with r",
        LNK,
        "_base_step",
        '("bad" if u_next < base.p_good_to_bad else "good")',
        '("bad" if u_next < base.p_bad_to_good else "good")',
        LINKS,
    ),
    M(
        "three-state good→medium threshold without p_gb",
        LNK,
        "_base_step",
        'nxt: StateName = "bad" if u_next < a else ("medium" if u_next < a + b else "good")',
        'nxt: StateName = "bad" if u_next < a else ("medium" if u_next < b else "good")',
        LINKS,
    ),
    M(
        "loss and transition draws swapped",
        LNK,
        "decide",
        DEC,
        "u_jit, u_loss, u_next = float(draws[0]), float(draws[2]), float(draws[1])",
        LINKS,
    ),
    M(
        "link stream keyed (dst, src)",
        LNK,
        "link_rng",
        "SeedSequence(seed, spawn_key=(src, dst)))",
        "SeedSequence(seed, spawn_key=(dst, src)))",
        LINKS,
    ),
    M(
        "GE stationary π swapped",
        LNK,
        "_chain",
        "np.array([r / (p + r), p / (p + r)])",
        "np.array([p / (p + r), r / (p + r)])",
        LINKS,
    ),
    M(
        "burst starts counted from lost messages",
        LNK,
        "mean_burst_length",
        "starts = float((pi * (1.0 - h)) @ P @ h)",
        "starts = float((pi * h) @ P @ h)",
        LINKS,
    ),
    # channel/emulation.py: the inbox
    M(
        "arrival in the sending step",
        EMU,
        "Inbox.decide",
        "arrive = max(r.sent_step + 1, ",
        "arrive = max(r.sent_step, ",
        EMULATION,
    ),
    M(
        "an equal sequence number is not superseded",
        EMU,
        "Inbox.advance",
        "if old is not None and old.seq >= p.seq:",
        "if old is not None and old.seq > p.seq:",
        EMULATION,
    ),
    M(
        "lookahead: min delay rounded up",
        EMU,
        "ChannelSpec.min_delay_steps",
        "math.floor(d * rate + 1e-9)",
        "math.ceil(d * rate - 1e-9)",
        EMULATION,
    ),
    M(
        "decide what is sent in the window's first step",
        EMU,
        "Inbox.decide",
        "return r.sent_step < k0 and (",
        "return r.sent_step <= k0 and (",
        EMULATION,
    ),
    M(
        "topology read as (dst, src)",
        EMU,
        "ChannelSpec.hears",
        "(src, dst) in self.topology",
        "(dst, src) in self.topology",
        EMULATION,
    ),
    # checkpoint and restore
    M(
        "snapshot keeps the frontier's next message",
        EMU,
        "Inbox.snapshot",
        "r.seq < frontier[r.src]]",
        "r.seq <= frontier[r.src]]",
        CHECKPOINT,
    ),
    M(
        "restore forgets the link states",
        EMU,
        "Inbox.restore",
        'self._states = {int(src): links.LinkState(m) for src, m in snap["links"]}',
        "self._states = {}",
        CHECKPOINT,
    ),
    M(
        "restore restarts the link streams",
        EMU,
        "Inbox.restore",
        "links.set_rng_state(rng, state)",
        "_ = state",
        CHECKPOINT,
    ),
    M(
        "restored medium forgets its own frames",
        MED,
        "Medium.restore",
        'self.own = [(int(a), int(b)) for a, b in snap["own"]]',
        "self.own = []",
        CHECKPOINT,
    ),
    M(
        "resume from the first checkpoint",
        "coordinator/recording/resume.py",
        "last_checkpoint",
        "for w in sorted(by_window, reverse=True):",
        "for w in sorted(by_window):",
        RESUME,
    ),
    M(
        "resumed log copies the frontier's message",
        "coordinator/recording/resume.py",
        "_keep",
        "return wire.decode(data).seq < point.frontier[i]",
        "return wire.decode(data).seq <= point.frontier[i]",
        RESUME,
    ),
    # vehicle/trigger.py (inlined into the member step: each mutant compiles it)
    M(
        "static threshold grows with t",
        TRG,
        "fires",
        "c1 * math.exp(-alpha * t)",
        "c1 * math.exp(alpha * t)",
        TRIGGER,
    ),
    M(
        "relative rule on q, not √q",
        TRG,
        "fires",
        "sigma * math.sqrt(q) + c0",
        "sigma * q + c0",
        TRIGGER,
    ),
    M(
        "dynamic rule fires only below 0",
        TRG,
        "fires",
        "theta * (sigma * q - e * e) <= 0.0",
        "theta * (sigma * q - e * e) < 0.0",
        TRIGGER,
    ),
    M("η̇ with +λη", TRG, "eta_step", "eta + h * (-lam * eta", "eta + h * (lam * eta", TRIGGER),
    M(
        "η bound with δ·θ",
        TRG,
        "TriggerGains.check",
        "h * (self.lam + self.delta / self.theta)",
        "h * (self.lam + self.delta * self.theta)",
        TRIGGER,
    ),
    # channel/medium.py
    M(
        "touching receptions collide",
        MED,
        "Medium.fate",
        "h.start < end and start < h.end and (h.src, h.seq)",
        "h.start <= end and start <= h.end and (h.src, h.seq)",
        MEDIUM,
    ),
    M(
        "own frame on air without its latency",
        MED,
        "Medium.transmitted",
        "start = step + self.own_latency",
        "start = step",
        MEDIUM,
    ),
    M(
        "TDMA cycle one slot short",
        MED,
        "MediumSpec.cycle_slots",
        "return max(self.slots) + 1 if self.slots else n",
        "return max(self.slots) if self.slots else n",
        MEDIUM,
    ),
    M(
        "airtime rounded down",
        MED,
        "airtime_steps",
        "math.ceil(airtime_s(model, payload_bytes) * rate - 1e-9)",
        "math.floor(airtime_s(model, payload_bytes) * rate + 1e-9)",
        MEDIUM,
    ),
    M(
        "slot check without the propagation",
        MED,
        "slot_needed_s",
        "airtime_s(model, payload_bytes) + extent_m / model.sound_speed_mps",
        "airtime_s(model, payload_bytes)",
        MEDIUM,
    ),
    M(
        "ALOHA idle time of mean the period",
        MED,
        "_renewal_points",
        "idle = max(period_steps - busy, 1)",
        "idle = max(period_steps, 1)",
        MEDIUM,
    ),
    M(
        "forget by the start of a reception",
        MED,
        "Medium.forget",
        "self.heard = [h for h in self.heard if h.end > before]",
        "self.heard = [h for h in self.heard if h.start > before]",
        MEDIUM,
    ),
    # channel/access.py
    M(
        "slotted ALOHA transmits with 1 − p",
        ACC,
        "slotted_aloha",
        "starts[rng.random(starts.size) < p]",
        "starts[rng.random(starts.size) >= p]",
        ACCESS,
    ),
    M(
        "carrier sense over (start, end]",
        ACC,
        "carrier_busy",
        "h.start <= step < h.end",
        "h.start < step <= h.end",
        ACCESS,
    ),
    M(
        "slot probability period / slot",
        ACC,
        "slot_probability",
        "min(1.0, slot / period)",
        "min(1.0, period / slot)",
        ACCESS,
    ),
    M("CSMA on pure ALOHA's stream", ACC, "", "CSMA_STREAM = 2**32 + 2", "CSMA_STREAM = 2**32", ACCESS),
    # channel/phy.py and channel/budget.py
    M(
        "absorption per m, not per km",
        PHYS,
        "transmission_loss_db",
        "alpha_db_per_km * d / 1000.0",
        "alpha_db_per_km * d",
        PHY,
    ),
    M(
        "FSK BER as exp(−Eb/N0)",
        PHYS,
        "ber_fsk",
        "0.5 * math.exp(-0.5 * ebn0_ratio)",
        "0.5 * math.exp(-ebn0_ratio)",
        PHY,
    ),
    M(
        "Rician cross term halved",
        PHYS,
        "fading_gain",
        "2.0 * math.sqrt(los * scatter * e)",
        "math.sqrt(los * scatter * e)",
        PHY,
    ),
    M(
        "α per m off by ten",
        PHYS,
        "PhyParams.__post_init__",
        "alpha * math.log(10.0) / 1e4",
        "alpha * math.log(10.0) / 1e3",
        PHY,
    ),
    M(
        "noise band in kHz",
        PHYS,
        "PhyParams.__post_init__",
        "noise_level_db(self.frequency_khz, 1000.0 * b,",
        "noise_level_db(self.frequency_khz, b,",
        PHY,
    ),
    M(
        "MgSO4 pressure correction sign",
        PHYS,
        "francois_garrison_db_per_km",
        "p2 = 1.0 - 1.37e-4 * z",
        "p2 = 1.0 + 1.37e-4 * z",
        PHY,
    ),
    M(
        "budget: fading at left endpoints",
        "channel/budget.py",
        "mean_per",
        "phy.fading_gain(k, (i + 0.5) / n_r,",
        "phy.fading_gain(k, i / n_r,",
        PHY,
    ),
    M(
        "budget: Eb/N0 with B in kHz",
        "channel/budget.py",
        "link_budget",
        "phy.ebn0(snr, 1000.0 * p.bandwidth_khz,",
        "phy.ebn0(snr, p.bandwidth_khz,",
        PHY,
    ),
    # channel/auth.py and channel/flood.py
    M(
        "a replay of the last counter passes",
        "channel/auth.py",
        "Verifier._open",
        "if n <= self._last.get(topic, 0):",
        "if n < self._last.get(topic, 0):",
        AUTH,
    ),
    M(
        "the tag leaves out the key expression",
        "channel/auth.py",
        "_tag",
        '(len(t).to_bytes(4, "big"), t, counter,',
        '(len(t).to_bytes(4, "big"), counter,',
        AUTH,
    ),
    M(
        "size limit off by one",
        "channel/auth.py",
        "Verifier._open",
        "if len(payload) > max_bytes:",
        "if len(payload) >= max_bytes:",
        AUTH,
    ),
    M(
        "tokens refill at 1/rate",
        "channel/flood.py",
        "RateGate.admit",
        TOKENS,
        "tokens = min(self.burst, tokens + (t - then) / self.rate)",
        FLOOD,
    ),
    M(
        "the last token is refused",
        "channel/flood.py",
        "RateGate.admit",
        "ok = tokens >= 1.0",
        "ok = tokens > 1.0",
        FLOOD,
    ),
    M(
        "no cap at the burst",
        "channel/flood.py",
        "RateGate.admit",
        TOKENS,
        "tokens = tokens + (t - then) * self.rate",
        FLOOD,
    ),
    # the run-log reader
    M(
        "until_window included",
        "coordinator/recording/runlog.py",
        "RunLog._chosen",
        'np.searchsorted(chosen.window, until_window, side="left")',
        'np.searchsorted(chosen.window, until_window, side="right")',
        RUNLOG,
    ),
    M(
        "data CRC restarted per block",
        "coordinator/recording/runlog.py",
        "_Cursor.need",
        "self.crc = zlib.crc32(memoryview(self.buf)[:drop], self.crc)",
        "self.crc = zlib.crc32(memoryview(self.buf)[:drop])",
        RUNLOG,
    ),
    M(
        "a record ending at the end of the file is torn",
        "coordinator/recording/runlog.py",
        "_index_log",
        "if stop > src.size:",
        "if stop >= src.size:",
        RUNLOG,
    ),
    M(
        "telemetry rows from bytes per field",
        "coordinator/recording/runlog.py",
        "RunLog.telemetry",
        "sizes = chosen.n_bytes // (8 * nf)",
        "sizes = chosen.n_bytes // nf",
        RUNLOG,
    ),
]


@dataclass
class Outcome:
    label: str
    where: str
    change: str = ""
    selection: tuple[str, ...] = ()
    returncode: int | None = None
    timed_out: bool = False
    wall_s: float = 0.0
    tests: int = 0
    failed: list[str] = field(default_factory=list)
    flaky: list[str] = field(default_factory=list)  # failed, then passed when run again
    note: str = ""

    @property
    def killed(self) -> bool:
        return self.timed_out or bool(self.failed) or self.returncode != 0


class Runs:
    """The pytest processes running now, so that an interrupted check can end every one of them."""

    def __init__(self) -> None:
        self._procs: set[subprocess.Popen[str]] = set()
        self._lock = threading.Lock()
        self.stopping = threading.Event()

    def start(self, cmd: list[str], cwd: Path, env: dict[str, str]) -> subprocess.Popen[str]:
        with self._lock:
            if self.stopping.is_set():
                raise KeyboardInterrupt
            # a session of its own, so that killing it ends pytest and every process it started
            proc = subprocess.Popen(
                cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                start_new_session=True,
            )  # fmt: skip
            self._procs.add(proc)
            return proc

    def done(self, proc: subprocess.Popen[str]) -> None:
        with self._lock:
            self._procs.discard(proc)

    def kill_all(self) -> None:
        with self._lock:
            self.stopping.set()
            for proc in self._procs:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)


RUNS = Runs()


def copy_tree(dest: Path) -> None:
    """The repository's files as they are in the work tree (tracked, and new ones git does not
    ignore, such as a test being written) into ``dest``."""
    cmd = ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, check=True).stdout
    for rel in filter(None, out.decode().split("\0")):
        src = ROOT / rel
        if not src.is_file():  # deleted in the work tree but still tracked
            continue
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, target)


def _function_span(text: str, qualname: str) -> tuple[int, int] | str:
    """(first, last line) of the function ``qualname`` ("f" or "Class.f") in ``text``, or why not."""
    tree = ast.parse(text)
    owner, _, name = qualname.rpartition(".")
    scopes: list[ast.AST] = [tree]
    if owner:
        scopes = [n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == owner]
    funcs = [
        n
        for scope in scopes
        for n in (ast.walk(scope) if not owner else ast.iter_child_nodes(scope))
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.name == name
    ]
    if len(funcs) != 1:
        return f"{len(funcs)} functions named {qualname}"
    return funcs[0].lineno, funcs[0].end_lineno or funcs[0].lineno


def mutated(m: Mutation, text: str) -> str:
    """``text`` with ``m`` applied; ``ValueError`` naming the mutant when its pattern does not match
    (the source was edited since the mutant was written: update the mutant)."""
    count = text.count(m.old)
    if count != 1:
        raise ValueError(f"mutant {m.name!r}: {m.old!r} occurs {count} times in {m.path}, not once")
    line = text[: text.index(m.old)].count("\n") + 1
    if m.function:
        span = _function_span(text, m.function)
        if isinstance(span, str):
            raise ValueError(f"mutant {m.name!r}: {span} in {m.path}")
        if not span[0] <= line <= span[1]:
            raise ValueError(
                f"mutant {m.name!r}: {m.old!r} is on line {line} of {m.path}, not in {m.function}"
            )
    new = text.replace(m.old, m.new)
    ast.parse(new)  # still Python
    return new


def preflight(chosen: list[Mutation], snapshot: Path) -> list[str]:
    """Every problem with the chosen mutants against the snapshot: patterns that no longer match,
    test paths that do not exist."""
    problems = []
    for m in chosen:
        try:
            mutated(m, (snapshot / m.path).read_text())
        except (OSError, ValueError, SyntaxError) as exc:
            problems.append(str(exc))
        for t in m.tests:
            if not (snapshot / t.split("::", 1)[0]).exists():
                problems.append(f"mutant {m.name!r}: its test {t} does not exist")
    return problems


def environment(tree: Path, cache: Path, jit: bool) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [os.environ.get("PYTHONPATH")])])
    env["SHOAL_CACHE_DIR"] = str(cache)
    env["SHOAL_JIT"] = "1" if jit else "0"
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTEST_ADDOPTS", None)
    return env


def check_imports(tree: Path, env: dict[str, str]) -> None:
    """The copy's packages are the ones imported, not the editable install of the work tree."""
    code = "import channel, coordinator, vehicle\nfor m in (channel, coordinator, vehicle): print(m.__file__)"
    files = subprocess.run(
        [PYTHON, "-c", code], cwd=tree.parent, env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    for f in files:
        assert Path(f).resolve().is_relative_to(tree.resolve()), f"{f} is imported instead of the copy's"


def node_id(case: ET.Element) -> str:
    """``tests/unit/test_x.py::test_y[param]`` of a junit test case (classname is the dotted module,
    plus the class for methods)."""
    parts = case.get("classname", "").split(".")
    is_module = [(ROOT / Path(*parts[:i])).with_suffix(".py").is_file() for i in range(1, len(parts) + 1)]
    mod = max((i + 1 for i, y in enumerate(is_module) if y), default=len(parts))
    return "/".join(parts[:mod]) + ".py::" + "::".join([*parts[mod:], case.get("name", "")])


def parse_junit(path: Path) -> tuple[int, list[str]]:
    """(number of test cases, node ids of those that failed or errored)."""
    failed: list[str] = []
    cases = list(ET.parse(path).getroot().iter("testcase"))
    for case in cases:
        node = node_id(case)
        if (case.find("failure") is not None or case.find("error") is not None) and node not in failed:
            failed.append(node)
    return len(cases), failed


def pytest(selection: list[str], tree: Path, env: dict[str, str], junit: Path) -> tuple[int | None, str]:
    """Run pytest on ``selection`` in ``tree``: (exit status or None on a timeout, its output)."""
    cmd = [PYTHON, "-m", "pytest", "-q", "-rf", "-p", "no:cacheprovider", f"--junitxml={junit}", *selection]
    proc = RUNS.start(cmd, tree, env)
    try:
        log, _ = proc.communicate(timeout=RUN_TIMEOUT_S)
        return proc.returncode, log
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return None, proc.communicate()[0]
    finally:
        RUNS.done(proc)


@dataclass(frozen=True)
class Job:
    label: str
    mutation: Mutation | None  # None: the unmutated copy
    selection: tuple[str, ...]


def run_one(job: Job, scratch: Path, slots: queue.Queue[Path], args: argparse.Namespace) -> Outcome:
    """In a free slot: a fresh copy of the snapshot, the mutation (if any), the selection; the
    failing tests are run once more and those that pass then are set apart as flaky: they do not
    count as killing the mutant."""
    m = job.mutation
    out = Outcome(job.label, f"{m.path}:{m.function or '(module)'}" if m else "-",
                  f"`{m.old}` → `{m.new}`" if m else "", job.selection)  # fmt: skip
    slot = slots.get()
    try:
        tree = slot / "src"
        shutil.rmtree(tree, ignore_errors=True)
        shutil.copytree(scratch / "snapshot", tree, symlinks=True)  # copy2: the stamps numba checks
        if m is not None:
            (tree / m.path).write_text(mutated(m, (tree / m.path).read_text()))
        env = environment(tree, scratch / "cache", not args.interpreted)
        check_imports(tree, env)
        t0 = time.perf_counter()
        out.returncode, log = pytest(list(job.selection), tree, env, slot / "junit.xml")
        out.timed_out = out.returncode is None
        if (slot / "junit.xml").is_file():
            out.tests, out.failed = parse_junit(slot / "junit.xml")
            (slot / "junit.xml").unlink()
        if out.failed and not out.timed_out and not RUNS.stopping.is_set():
            rc, relog = pytest(out.failed, tree, env, slot / "again.xml")
            log += "\n# the failing tests once more\n" + relog
            again = parse_junit(slot / "again.xml")[1] if (slot / "again.xml").is_file() else out.failed
            out.flaky = [n for n in out.failed if n not in again]
            out.failed = [n for n in out.failed if n in again]
            if not out.failed and rc == 0:
                out.returncode = 0
        out.wall_s = time.perf_counter() - t0
        if out.timed_out:
            out.note = f"timed out after {RUN_TIMEOUT_S:.0f} s"
        elif out.returncode not in (0, 1):
            out.note = f"pytest exit status {out.returncode}: " + " | ".join(log.strip().splitlines()[-3:])
        if args.keep:
            (slot / f"pytest-{time.monotonic_ns()}.log").write_text(f"# {job.label}\n{log}")
    finally:
        slots.put(slot)
    state = (
        ("passes" if not out.killed else "FAILS") if m is None else ("killed" if out.killed else "SURVIVED")
    )
    if RUNS.stopping.is_set():
        state = "interrupted"
    flaky = f", {len(out.flaky)} flaky (passed when run again)" if out.flaky else ""
    print(
        f"# {job.label}: {state}, {len(out.failed)} of {out.tests} failed{flaky}, "
        f"{out.wall_s:.0f} s {out.note}",
        file=sys.stderr,
        flush=True,
    )
    return out


def baseline_jobs(chosen: list[Mutation], jobs: int) -> list[Job]:
    """The union of the chosen mutants' selections dealt out into ``jobs`` runs (a node id whose
    file is selected whole is left out)."""
    items: list[str] = []
    for m in chosen:
        items += [t for t in m.tests if t not in items]
    whole = {t for t in items if "::" not in t}
    items = [t for t in items if "::" not in t or t.split("::", 1)[0] not in whole]
    parts = [items[i::jobs] for i in range(jobs)]
    return [Job(f"unmutated ({i + 1}/{jobs})", None, tuple(p)) for i, p in enumerate(parts) if p]


def shorten(failed: list[str], per_file: int = 2) -> str:
    """``file (n): name, name[×k] +m; file (n): …``: test directories and ``test_`` prefixes dropped,
    the parametrizations of one test counted, at most ``per_file`` names per file."""
    by_file: dict[str, dict[str, int]] = {}
    for node in failed:
        file, _, name = node.partition("::")
        names = by_file.setdefault(Path(file).stem.removeprefix("test_"), {})
        base = name.split("[", 1)[0].removeprefix("test_")
        names[base] = names.get(base, 0) + 1
    parts = []
    for file, names in by_file.items():
        shown = [f"{n}[×{k}]" if k > 1 else n for n, k in list(names.items())[:per_file]]
        more = f" +{len(names) - per_file}" if len(names) > per_file else ""
        parts.append(f"{file} ({sum(names.values())}): " + ", ".join(shown) + more)
    return "; ".join(parts)


def report(base: list[Outcome], outcomes: list[Outcome], total: float, jobs: int) -> list[str]:
    """The table and the summary lines; the names of the surviving mutants."""
    ran = sum(o.tests for o in base)
    flaky = [n for o in base for n in o.flaky]
    again = f" ({len(flaky)} only when run again: {', '.join(flaky)})" if flaky else ""
    print(f"Unmutated copy: {ran} tests, all passed{again}, {sum(o.wall_s for o in base):.0f} s of runs.\n")
    print("| mutant | where (file:function) | change | tests failed | killed by (shortened) | wall (s) |")
    print("|---|---|---|---|---|---|")
    for o in outcomes:
        count = f"{len(o.failed)} of {o.tests}" + (f" ({o.note})" if o.note else "")
        count += f" (+{len(o.flaky)} flaky: {shorten(o.flaky)})" if o.flaky else ""
        which = shorten(o.failed) if o.failed else ("—" if o.killed else "**none: survived**")
        change = o.change.replace("|", "\\|")
        print(f"| {o.label} | `{o.where}` | {change} | {count} | {which} | {o.wall_s:.0f} |")
    runs = sum(o.wall_s for o in [*base, *outcomes])
    print(
        f"\nTotal {total / 60:.1f} min wall with {jobs} at a time; the runs' own times add up to "
        f"{runs / 60:.1f} min (unmutated {sum(o.wall_s for o in base) / 60:.1f}, "
        f"mutants {sum(o.wall_s for o in outcomes) / 60:.1f})."
    )
    survivors = [o.label for o in outcomes if not o.killed]
    if survivors:
        print(f"Not every mutant was caught: {len(survivors)} survived ({', '.join(survivors)}).")
    else:
        print(f"Every mutant was caught ({len(outcomes)} of {len(outcomes)} killed).")
    return survivors


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def run_all(
    jobs: list[Job], scratch: Path, slots: queue.Queue[Path], args: argparse.Namespace
) -> list[Outcome]:
    """``jobs`` over the slots, the longest selections first; the outcomes in the order of ``jobs``."""
    order = sorted(range(len(jobs)), key=lambda i: -len(jobs[i].selection))
    pool = ThreadPoolExecutor(max_workers=max(1, args.jobs))
    try:
        futures = {i: pool.submit(run_one, jobs[i], scratch, slots, args) for i in order}
        return [futures[i].result() for i in range(len(jobs))]
    except BaseException:  # Ctrl-C, SIGTERM or an error: end the runs under way, start no more
        RUNS.kill_all()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=2, help="runs at the same time (default 2)")
    ap.add_argument("--interpreted", action="store_true", help="SHOAL_JIT=0 for every run")
    ap.add_argument("--only", default="", help="comma-separated substrings of mutant names to run")
    ap.add_argument("--tests", default="", help="one selection for every mutant instead (space-separated)")
    ap.add_argument("--json", type=Path, help="write the full results (node ids) to this file")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copies and the pytest logs")
    ap.add_argument("--patterns", action="store_true", help="only check that every mutant still matches")
    args = ap.parse_args()

    chosen = [m for m in MUTATIONS if not args.only or any(s in m.name for s in args.only.split(","))]
    if args.tests:
        chosen = [Mutation(**{**vars(m), "tests": tuple(args.tests.split())}) for m in chosen]
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # also when started in the background
    scratch = Path(tempfile.mkdtemp(prefix="shoal-mutations-"))
    mode = "interpreted (SHOAL_JIT=0)" if args.interpreted else "compiled"
    print(
        f"# mutations: {len(chosen)} mutants, {mode}, {args.jobs} at a time; scratch {scratch}",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    try:
        copy_tree(scratch / "snapshot")  # once: every copy is of the same sources, whatever happens to them
        problems = preflight(chosen, scratch / "snapshot")
        if problems:
            print("The mutants do not match the sources (update them in bench/mutations.py):")
            print("\n".join(f"  {p}" for p in problems))
            return 3
        if args.patterns:
            print(f"All {len(chosen)} mutants match the sources.")
            return 0
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True
        ).stdout.split("\n")
        if any(dirty):
            edited = ", ".join(line[3:] for line in dirty if line)
            print(f"# tracked files that differ from HEAD, checked as they are: {edited}", file=sys.stderr)
        slots: queue.Queue[Path] = queue.Queue()
        for i in range(max(1, args.jobs)):
            (scratch / f"slot-{i}").mkdir()
            slots.put(scratch / f"slot-{i}")
        (scratch / "cache").mkdir()
        base = run_all(baseline_jobs(chosen, max(1, args.jobs)), scratch, slots, args)
        if any(o.killed for o in base):
            bad = [f"{o.label}: {o.note or shorten(o.failed)}" for o in base if o.killed]
            print(f"The unmutated copy does not pass ({'; '.join(bad)}): the check means nothing.")
            return 2
        jobs = [Job(m.name, m, m.tests) for m in chosen]
        outcomes = run_all(jobs, scratch, slots, args)
    except KeyboardInterrupt as exc:
        print(
            f"\nInterrupted ({str(exc) or 'Ctrl-C'}): every run ended, the scratch copies removed.",
            file=sys.stderr,
        )
        return 130
    finally:
        RUNS.kill_all()
        if not args.keep:
            shutil.rmtree(scratch, ignore_errors=True)
    total = time.perf_counter() - t0
    survivors = report(base, outcomes, total, args.jobs)
    if args.json:
        rows = [{**vars(o), "killed": o.killed} for o in [*base, *outcomes]]
        args.json.write_text(json.dumps({"total_s": total, "runs": rows}, indent=1))
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())

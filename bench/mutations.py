"""Mutation check of the test suite: does each test selection catch a wrong sign or a lost term (not a test).

    .venv/bin/python bench/mutations.py [--jobs 2] [--no-process] [--interpreted] [--only NAME,...]
                                        [--tests "PATH ..."] [--json PATH] [--keep]

For the unmutated sources and then for each mutant, it copies the repository's tracked files
(``git ls-files``, their content in the work tree when the check starts: one snapshot, copied for
each run) to a scratch directory under the system's temp dir, applies ONE textual mutation to one
source line of the copy (the original text must occur exactly once in the file, inside the named
function), and runs

    python -m pytest -q -rf -p no:cacheprovider --junitxml=... tests/unit tests/end_to_end
                     tests/process/test_distributed.py

from the copy's directory with ``PYTHONPATH`` = the copy, so that the copy's ``vehicle``,
``channel`` and ``coordinator`` are imported and not the editable install of the work tree (checked
before each run), and with a fresh ``SHOAL_CACHE_DIR`` per copy (the kernels are compiled, ~40 s,
because the whole selection runs about twice as fast compiled as interpreted). The work tree is
never modified. The unmutated copy must pass first, otherwise the check stops (exit status 2).
A mutant is killed when at least one test fails or errors (or the run times out). The failing tests
are then run once more, and those that pass that time are reported apart as flaky, not as catching the
mutant: the process tests depend on timing, and under the load of two runs at once one of them
(test_sigterm_stops_every_child_and_leaves_a_readable_log) has been seen to fail once.

Prints a Markdown table (mutation | where | tests failed | which tests | wall time) and a final line
saying whether every mutant was killed; exit status 0 if so, 1 otherwise. ``--json`` writes the
full node ids of the failing tests per mutant and its five slowest tests.

Time: ~26 min on 2 cores with the default ``--jobs 2`` (the unmutated run alone, ~2.5 min, then 12
mutants two at a time, 3–4 min per pair; ``--jobs 1``: ~2.5 min per mutant, ~35 min in all, estimated).
``--no-process`` drops tests/process/test_distributed.py (~25 s per run). ``--interpreted`` runs
with ``SHOAL_JIT=0`` instead, without tests/unit/test_compiled.py, which holds only for the
compiled kernels; it is slower
(~5 min per run). ``--tests`` and ``--only`` narrow the check.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable

UNIT = ["tests/unit", "tests/end_to_end"]
PROCESS = ["tests/process/test_distributed.py"]
COMPILED_ONLY = ["--ignore=tests/unit/test_compiled.py"]
RUN_TIMEOUT_S = 1800.0  # one pytest run; each test has its own timeout (pyproject.toml) besides


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # relative to the repository root
    function: str
    old: str
    new: str


GAINS = "k_s, mu1, mu2, mu3, e1, e2, lam = gains"
OBS = "vehicle/observers.py"

MUTATIONS = [
    Mutation("zero D^m in Ω", OBS, "fosmo_channel", "om = k_s * vt + dm + vtd", "om = k_s * vt + vtd"),
    Mutation("negate D^m in Ω", OBS, "fosmo_channel", "om = k_s * vt + dm + vtd", "om = k_s * vt - dm + vtd"),
    Mutation(
        "zero D^(m+1) in Ĝ̇",
        OBS,
        "fosmo_channel",
        "G_hat + dt * (dm1 + k_s * vtd + reach)",
        "G_hat + dt * (k_s * vtd + reach)",
    ),
    Mutation(
        "negate D^(m+1) in Ĝ̇",
        OBS,
        "fosmo_channel",
        "G_hat + dt * (dm1 + k_s * vtd + reach)",
        "G_hat + dt * (-dm1 + k_s * vtd + reach)",
    ),
    Mutation("negate μ1", OBS, "fosmo_channel", GAINS, GAINS + "; mu1 = -mu1"),
    Mutation("negate μ2", OBS, "fosmo_channel", GAINS, GAINS + "; mu2 = -mu2"),
    Mutation("negate μ3", OBS, "fosmo_channel", GAINS, GAINS + "; mu3 = -mu3"),
    Mutation("negate k_s", OBS, "fosmo_channel", GAINS, GAINS + "; k_s = -k_s"),
    Mutation(
        "negate the ω̂ adaptation",
        OBS,
        "fosmo_channel",
        "omega_hat + lam * dt * a,",
        "omega_hat - lam * dt * a,",
    ),
    Mutation(
        "flip the ISMC's Φ̂ term", "vehicle/control.py", "_channel", "vd_dot - phi * sg", "vd_dot + phi * sg"
    ),
    Mutation(
        "flip the formation saturation",
        "vehicle/formation.py",
        "follower_speed",
        "u = u_leader + k_delta * sat",
        "u = u_leader - k_delta * sat",
    ),
    Mutation(
        "flip the SOE history weight",
        "vehicle/fractional.py",
        "soe_advance",
        "acc += wf[j] * h",
        "acc -= wf[j] * h",
    ),
]


@dataclass
class Outcome:
    label: str
    where: str
    returncode: int | None = None
    timed_out: bool = False
    wall_s: float = 0.0
    tests: int = 0
    failed: list[str] = field(default_factory=list)
    flaky: list[str] = field(default_factory=list)  # failed, then passed when run again
    slowest: list[tuple[str, float]] = field(default_factory=list)
    note: str = ""

    @property
    def killed(self) -> bool:
        return self.timed_out or bool(self.failed) or self.returncode != 0


def copy_tree(dest: Path) -> None:
    """The tracked files of the repository, as they are in the work tree, into ``dest``."""
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in filter(None, out.decode().split("\0")):
        src = ROOT / rel
        if not src.is_file():  # deleted in the work tree but still tracked
            continue
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, target)


def apply(m: Mutation, tree: Path) -> None:
    """Replace the one occurrence of ``m.old`` in ``m.path`` of ``tree``, inside ``m.function``."""
    path = tree / m.path
    text = path.read_text()
    count = text.count(m.old)
    assert count == 1, f"{m.name}: {m.old!r} occurs {count} times in {m.path}, not once"
    line = text[: text.index(m.old)].count("\n") + 1
    funcs = [
        n
        for n in ast.walk(ast.parse(text))
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.name == m.function
    ]
    assert len(funcs) == 1, f"{m.name}: {len(funcs)} functions named {m.function} in {m.path}"
    fn = funcs[0]
    assert fn.lineno <= line <= (fn.end_lineno or fn.lineno), f"{m.name}: line {line} is not in {m.function}"
    path.write_text(text.replace(m.old, m.new))
    ast.parse(path.read_text())  # still Python


def environment(tree: Path, cache: Path, interpreted: bool) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [os.environ.get("PYTHONPATH")])])
    env["SHOAL_CACHE_DIR"] = str(cache)
    env["SHOAL_JIT"] = "0" if interpreted else "1"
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


def parse_junit(path: Path) -> tuple[int, list[str], list[tuple[str, float]]]:
    """(number of test cases, node ids of those that failed or errored, the five slowest with their s)."""
    failed: list[str] = []
    times: list[tuple[str, float]] = []
    cases = list(ET.parse(path).getroot().iter("testcase"))
    for case in cases:
        node = node_id(case)
        times.append((node, float(case.get("time") or 0.0)))
        if (case.find("failure") is not None or case.find("error") is not None) and node not in failed:
            failed.append(node)
    return len(cases), failed, sorted(times, key=lambda t: -t[1])[:5]


def pytest(
    selection: list[str], tree: Path, env: dict[str, str], junit: Path, timeout: float
) -> tuple[int | None, str]:
    """Run pytest on ``selection`` in ``tree``: (exit status or None on a timeout, its output)."""
    cmd = [PYTHON, "-m", "pytest", "-q", "-rf", "-p", "no:cacheprovider", f"--junitxml={junit}", *selection]
    # a session of its own, so that a timeout ends pytest and every process it started
    proc = subprocess.Popen(
        cmd, cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        log, _ = proc.communicate(timeout=timeout)
        return proc.returncode, log
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return None, proc.communicate()[0]


def run_one(label: str, where: str, m: Mutation | None, scratch: Path, args: argparse.Namespace) -> Outcome:
    """Copy, mutate (unless ``m`` is None), run the selection; the failing tests are run once more
    and those that pass then are set apart as flaky: they do not count as killing the mutant."""
    out = Outcome(label, where)
    work = Path(tempfile.mkdtemp(prefix="mutant-", dir=scratch))
    tree, cache = work / "src", work / "cache"
    try:
        shutil.copytree(scratch / "snapshot", tree, symlinks=True)
        cache.mkdir()
        if m is not None:
            apply(m, tree)
        env = environment(tree, cache, args.interpreted)
        check_imports(tree, env)
        t0 = time.perf_counter()
        selection = args.tests + (COMPILED_ONLY if args.interpreted else [])
        out.returncode, log = pytest(selection, tree, env, work / "junit.xml", RUN_TIMEOUT_S)
        out.timed_out = out.returncode is None
        if (work / "junit.xml").is_file():
            out.tests, out.failed, out.slowest = parse_junit(work / "junit.xml")
        if out.failed and not out.timed_out:
            rc, relog = pytest(out.failed, tree, env, work / "again.xml", RUN_TIMEOUT_S)
            log += "\n# the failing tests once more\n" + relog
            again = parse_junit(work / "again.xml")[1] if (work / "again.xml").is_file() else out.failed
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
            (work / "pytest.log").write_text(log)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    state = "killed" if out.killed else "SURVIVED"
    if m is None:
        state = "passes" if not out.killed else "FAILS"
    flaky = f", {len(out.flaky)} flaky (passed when run again)" if out.flaky else ""
    print(
        f"# {label}: {state}, {len(out.failed)} of {out.tests} failed{flaky}, {out.wall_s:.0f} s {out.note}",
        file=sys.stderr,
        flush=True,
    )
    return out


def shorten(failed: list[str], per_file: int = 3) -> str:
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=2, help="mutants run at the same time (default 2)")
    ap.add_argument("--no-process", action="store_true", help="leave out tests/process/test_distributed.py")
    ap.add_argument("--interpreted", action="store_true", help="SHOAL_JIT=0 (slower; see the docstring)")
    ap.add_argument("--only", default="", help="comma-separated substrings of mutation names to run")
    ap.add_argument("--tests", default="", help="the test selection instead (space-separated paths)")
    ap.add_argument("--json", type=Path, help="write the full results (node ids) to this file")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copies and the pytest logs")
    args = ap.parse_args()

    args.tests = args.tests.split() if args.tests else UNIT + ([] if args.no_process else PROCESS)
    chosen = [m for m in MUTATIONS if not args.only or any(s in m.name for s in args.only.split(","))]
    scratch = Path(tempfile.mkdtemp(prefix="shoal-mutations-"))
    selection = " ".join(args.tests)
    mode = "interpreted (SHOAL_JIT=0)" if args.interpreted else "compiled, a fresh kernel cache per copy"
    print(
        f"# mutations: {len(chosen)} mutants; tests: {selection}; {mode}; scratch {scratch}", file=sys.stderr
    )
    t0 = time.perf_counter()
    try:
        copy_tree(scratch / "snapshot")  # once: every copy is of the same sources, whatever happens to them
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True
        ).stdout.split("\n")
        if any(dirty):
            edited = ", ".join(line[3:] for line in dirty if line)
            print(f"# tracked files that differ from HEAD, checked as they are: {edited}", file=sys.stderr)
        base = run_one("unmutated", "-", None, scratch, args)
        if base.killed:
            print(f"The unmutated copy does not pass ({base.note or base.failed}): the check means nothing.")
            return 2
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            futures = [
                pool.submit(run_one, m.name, f"{m.path}:{m.function}", m, scratch, args) for m in chosen
            ]
            outcomes = [f.result() for f in futures]
    finally:
        if not args.keep:
            shutil.rmtree(scratch, ignore_errors=True)
    total = time.perf_counter() - t0

    flaky = f" ({len(base.flaky)} only when run again: {', '.join(base.flaky)})" if base.flaky else ""
    print(f"Unmutated copy: {base.tests} tests, all passed{flaky}, {base.wall_s:.0f} s.\n")
    print("| mutation | where (file:function) | tests failed | which tests (shortened) | wall (s) |")
    print("|---|---|---|---|---|")
    for o in outcomes:
        count = f"{len(o.failed)} of {o.tests}" + (f" ({o.note})" if o.note else "")
        count += f" (+{len(o.flaky)} flaky: {shorten(o.flaky)})" if o.flaky else ""
        which = shorten(o.failed) if o.failed else ("—" if o.killed else "**none: survived**")
        print(f"| {o.label} | `{o.where}` | {count} | {which} | {o.wall_s:.0f} |")
    survivors = [o.label for o in outcomes if not o.killed]
    print(f"\nTotal {total / 60:.1f} min with {args.jobs} at a time.")
    if survivors:
        print(f"Not every mutant was caught: {len(survivors)} survived ({', '.join(survivors)}).")
    else:
        print(f"Every mutant was caught ({len(outcomes)} of {len(outcomes)} killed).")
    if args.json:
        rows = [{**vars(o), "killed": o.killed} for o in [base, *outcomes]]
        args.json.write_text(json.dumps({"total_s": total, "selection": selection, "runs": rows}, indent=1))
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())

"""docs/design.md §9–10: a malformed scenario is refused with one clear line, and nothing runs.

Every file of ``tests/bad_scenarios/`` starts with ``# expect: <text>``, a part of the error it must
produce (usually the key path). ``shoal run`` on it must exit with status 2, print exactly one line
on stderr that starts with the file name, names the problem and what is allowed, create no run
directory and start no process. ``shoal validate`` must give the same line.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from coordinator import cli

CORPUS = Path(__file__).resolve().parents[1] / "bad_scenarios"
FILES = sorted(CORPUS.glob("*.toml"))
SAYS_WHAT_IS_ALLOWED = ("must", "allowed", "expected", "unknown", "need")


def expected(path: Path) -> str:
    first = path.read_bytes().split(b"\n", 1)[0].decode("ascii")
    assert first.startswith("# expect: "), f"{path.name}: the first line must be '# expect: <text>'"
    return first.removeprefix("# expect: ").strip()


@pytest.fixture
def no_children(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if anything tries to start a process (a vehicle, the recorder, a pool)."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"a process was started for a bad scenario: {args!r}")

    monkeypatch.setattr(subprocess, "Popen", refuse)
    monkeypatch.setattr("multiprocessing.get_context", refuse)


def test_the_corpus_is_large_enough() -> None:
    assert len(FILES) >= 30


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
@pytest.mark.usefixtures("no_children")
def test_bad_scenario_is_refused_in_one_line(
    path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    rc = cli.main(["run", str(path), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, f"not one line: {err!r}"
    line = err.rstrip("\n")
    assert line.startswith(f"{path.name}: "), line
    assert expected(path) in line
    assert any(w in line.lower() for w in SAYS_WHAT_IS_ALLOWED), f"does not say what is allowed: {line}"
    assert not out.exists(), "a run directory was created for a bad scenario"

    assert cli.main(["validate", str(path)]) == 2
    assert capsys.readouterr().err == err, "shoal validate and shoal run disagree"


def test_exit_status_of_the_installed_command(tmp_path: Path) -> None:
    shoal = Path(sys.executable).with_name("shoal")
    bad = CORPUS / "nan_guidance_gain.toml"
    proc = subprocess.run(
        [str(shoal), "run", str(bad), "-o", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == f"nan_guidance_gain.toml: {expected(bad)}\n"
    assert proc.stdout == "" and not (tmp_path / "run").exists()

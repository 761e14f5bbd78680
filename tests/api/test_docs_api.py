"""Every ```python block of docs/api.md runs, in order, in one interpreter in a temporary
directory (matplotlib's Agg backend, the ``shoal`` command of this interpreter on PATH), given as
``python -c``: like a notebook, a main module without a file, which the processes a run spawns
do not import again (a script needs ``if __name__ == "__main__":``, docs/api.md says so)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", text, flags=re.DOTALL | re.MULTILINE)


def test_every_python_block_of_the_api_page_runs(tmp_path: Path) -> None:
    blocks = python_blocks((ROOT / "docs" / "api.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 5
    code = "\n\n".join(f"# --- block {i}\n{b}" for i, b in enumerate(blocks))
    env = os.environ | {
        "MPLBACKEND": "Agg",
        "PYTHONPATH": str(ROOT),
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
    }
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=540
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert "same f1 trajectory as the API's run: True" in res.stdout
    assert "case2.toml: run: unknown keys ['durration']" in res.stdout
    assert (tmp_path / "s_tilde.png").stat().st_size > 0
    assert res.stderr == "", res.stderr[-3000:]  # quiet: no status lines

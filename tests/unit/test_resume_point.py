"""Where an interrupted run resumes, and what its new log keeps of the old one (docs/outputs.md §6).

A run checkpoints every 5 s and is interrupted after 22 s: it resumes from the latest window
every vehicle checkpointed (20 s), not from an earlier one, so it redoes as little as it can. The
resumed log holds every coordination message the uninterrupted run sent exactly once: those before
the frontier copied from the old log, the rest sent again by the resumed vehicles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coordinator.engines.inprocess import run_formation
from coordinator.recording.resume import Resume, last_checkpoint
from coordinator.recording.runlog import read_log
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import load


def test_a_run_resumes_from_its_latest_checkpoint_and_logs_each_message_once(tmp_path: Path) -> None:
    sc = load(resolve_scenario_path("case2"), ["run.duration=25", "run.observers=['ndo']"])
    run_formation(sc, "ndo", log_path=tmp_path / "full.mcap", checkpoint_every=5.0)

    def stop(done: float, total: float) -> None:
        if done >= 22.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_formation(sc, "ndo", stop, tmp_path / "cut.mcap", checkpoint_every=5.0)
    cut = read_log(tmp_path / "cut.mcap")
    point = last_checkpoint(cut, 3)
    rate = sc.run.rate
    assert point is not None and point.k0 <= 20 * rate < point.k0 + rate // 10
    run_formation(
        sc, "ndo", log_path=tmp_path / "res.mcap", checkpoint_every=5.0,
        resume=Resume(point, cut.header, tmp_path / "cut.mcap"),
    )  # fmt: skip
    want, got = read_log(tmp_path / "full.mcap"), read_log(tmp_path / "res.mcap")
    for i in range(3):
        a, b = want.path_params(i), got.path_params(i)
        assert len(a["seq"]) > 0 and np.array_equal(a["seq"], np.arange(len(a["seq"])))
        assert np.array_equal(np.sort(b["seq"]), a["seq"]), i  # each once, none missing
        order = np.argsort(b["seq"], kind="stable")
        assert np.array_equal(b["t"][order], a["t"]) and np.array_equal(b["s"][order], a["s"])

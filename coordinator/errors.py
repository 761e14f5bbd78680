"""The errors every ``shoal`` command reports in one line: a bad input (exit status 2) and an
interrupted analysis (130).

A module of its own, with no imports, so that the command line can catch it without importing the
numerics, Zenoh or matplotlib (the worker processes a run spawns import the command line's module).
"""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario file, an override or a command-line option is invalid; the message names it."""


class AnalysisInterrupted(KeyboardInterrupt):
    """Ctrl-C after every run was recorded, during the analysis: ``shoal analyze RUN_DIR`` finishes it."""

    def __init__(self, run_dir: str) -> None:
        super().__init__(run_dir)
        self.run_dir = run_dir

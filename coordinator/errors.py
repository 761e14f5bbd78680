"""The errors every ``shoal`` command reports in one line: a bad input (exit status 2), an
interrupted analysis (130), and how a write error (a full disk) names its file.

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


class WriteError(OSError):
    """A file of a run could not be written (a full disk, …); ``filename`` names it."""


def named(exc: OSError, path: object) -> OSError:
    """``exc`` as a ``WriteError`` naming ``path`` if it names no file (an ``OSError`` from a write
    names none)."""
    if isinstance(exc, WriteError) or exc.errno is None:
        return exc
    return WriteError(exc.errno, exc.strerror, str(exc.filename or path))


CANNOT_WRITE = "cannot write "  # how the line of a ``WriteError`` begins (``os_error_line``)


def os_error_line(exc: OSError) -> str:
    """An ``OSError`` in one line: ``cannot write FILE: [Errno 28] No space left on device`` for a
    ``WriteError``, else its own text."""
    if isinstance(exc, WriteError):
        return f"{CANNOT_WRITE}{exc.filename}: [Errno {exc.errno}] {exc.strerror}"
    return str(exc).replace("\n", " ")

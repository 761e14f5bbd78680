"""The error every ``shoal`` command reports as one line with exit status 2.

A module of its own, with no imports, so that the command line can catch it without importing the
numerics, Zenoh or matplotlib (the worker processes a run spawns import the command line's module).
"""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario file, an override or a command-line option is invalid; the message names it."""

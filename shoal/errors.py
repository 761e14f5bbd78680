"""The one error of the API: ``ScenarioError``, raised with the line the command line prints."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from coordinator.errors import ScenarioError

__all__ = ["ScenarioError", "as_the_command_line_says"]


@contextmanager
def as_the_command_line_says() -> Iterator[None]:
    """A ``ScenarioError`` raised inside, as the one line ``shoal`` prints for it on stderr (the
    command line joins the lines of a message with spaces)."""
    try:
        yield
    except ScenarioError as exc:
        if "\n" not in str(exc):
            raise
        raise type(exc)(str(exc).replace("\n", " ")) from None

"""Verdicts on the paper's claims and the registry entry of a claim, shared by every report.

A claim is a small pure function from the metrics of the runs to a ``Verdict``: one of the words
below and the reason, a sentence built from the numbers it compared. Nothing is hard-coded; the
same metrics always give the same verdict. The words read as the end of "the claim is ...", which
is how comparison.md prints them (``**(a) claim** → **reproduced**. Reason``):

=====================  ==============================================================================
``reproduced``         every part of the claim holds in the metrics
``partly reproduced``  some parts hold and others do not (e.g. the ranking holds in the u channel
                       but not in q); only claims made of several parts use it
``not reproduced``     no part of the claim holds
``skipped``            the claim was not checked: the runs lack an observer, a variant or a time
                       window it needs; the reason says which
=====================  ==============================================================================
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Generic, TypeVar


class ClaimOutcome(StrEnum):
    """The verdict words (see the module docstring)."""

    REPRODUCED = "reproduced"
    PARTLY = "partly reproduced"
    NOT_REPRODUCED = "not reproduced"
    SKIPPED = "skipped"


@dataclass(frozen=True)
class Verdict:
    """The outcome of checking one claim and the reason: the numbers compared, as a sentence."""

    outcome: ClaimOutcome
    reason: str

    @classmethod
    def holds(cls, ok: bool, reason: str) -> Verdict:
        """``reproduced`` if ok, else ``not reproduced``."""
        return cls(ClaimOutcome.REPRODUCED if ok else ClaimOutcome.NOT_REPRODUCED, reason)

    @classmethod
    def of_parts(cls, parts: Sequence[bool], reason: str) -> Verdict:
        """``reproduced`` if every part holds (also for no parts), ``not reproduced`` if none does,
        else ``partly reproduced``."""
        if all(parts):
            return cls(ClaimOutcome.REPRODUCED, reason)
        return cls(ClaimOutcome.NOT_REPRODUCED if not any(parts) else ClaimOutcome.PARTLY, reason)

    @classmethod
    def skipped(cls, reason: str) -> Verdict:
        """Not checked, for the given reason (what the runs lack)."""
        return cls(ClaimOutcome.SKIPPED, reason)


#: What a claim is checked on (e.g. the metrics of one run, or of several runs to compare).
Subject = TypeVar("Subject")
#: The thresholds of the checks (a frozen dataclass of numbers).
Options = TypeVar("Options")


@dataclass(frozen=True)
class CheckedClaim:
    """A claim of a registry as checked: its id, the sentence it makes and the verdict."""

    id: str
    statement: str
    verdict: Verdict


@dataclass(frozen=True)
class Claim(Generic[Subject, Options]):
    """One paper claim of a registry.

    ``statement`` gives the sentence the claim makes (it quotes the thresholds and times its
    check uses, so that changing a check changes its text); ``check`` judges it on the metrics.
    Both are pure functions of (subject, options).
    """

    id: str
    statement: Callable[[Subject, Options], str]
    check: Callable[[Subject, Options], Verdict]

    def checked(self, subject: Subject, options: Options) -> CheckedClaim:
        """The claim's sentence and verdict on ``subject`` with ``options``."""
        return CheckedClaim(self.id, self.statement(subject, options), self.check(subject, options))


def yes_no(ok: bool) -> str:
    """``"yes"`` or ``"no"``, for the sub-checks quoted in a reason."""
    return "yes" if ok else "no"

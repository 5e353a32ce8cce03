"""What a skill returns: ok, or the physical reason it failed."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Outcome:
    ok: bool
    reason: str = ""


OK = Outcome(True)


def fail(reason: str) -> Outcome:
    return Outcome(False, reason)

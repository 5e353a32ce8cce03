"""What a message is: an instruction, a preference, a question, a correction, ... by rules
over its wording. Whether a statement holds a preference is the profiles service's call
(its extraction), so "maybe_preference" goes there before "unknown" is said."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from agents.requests import Request, looks_like_instruction, normalise, parse

Intent = Literal[
    "help",
    "cancel",
    "confirm",
    "deny",
    "forget",
    "export",
    "profile",
    "why",
    "question",
    "correction",
    "instruction",
    "greeting",
    "thanks",
    "maybe_preference",
    "empty",
]

_RULES: tuple[tuple[Intent, re.Pattern[str]], ...] = tuple(
    (intent, re.compile(pattern))
    for intent, pattern in (
        ("help", r"^(/?help|\?|what can you do|how do(es)? (this|it|you) work|commands)\b"),
        ("cancel", r"^(stop|cancel|abort|halt|never ?mind|forget it|wait,? stop)\b"),
        (
            "confirm",
            r"^(yes|yeah|yep|yup|sure|ok|okay|go ahead|do it|please do|confirm|y|"
            r"sounds good|go for it)$",
        ),
        ("deny", r"^(no|nope|nah|n|don't|do not|no thanks|not now)$"),
        (
            "forget",
            r"\bforget (me|everything|all about me|what you know)|\b(delete|erase|wipe|"
            r"remove) (me|my|all my|everything about me)\b",
        ),
        ("export", r"\bexport\b|\b(download|give me|send me) (a copy of )?my (data|profile)\b"),
        (
            "profile",
            r"what do you (know|remember) about me|what (are|'re) my preferences|what "
            r"do i like|what have i told you|\bmy profile\b|who am i\b",
        ),
        ("why", r"^(why|how come)\b|\bexplain (that|yourself|what you did|why)\b"),
        (
            "correction",
            r"^(no|nope|actually|wrong|not there|that's wrong|that's not right|"
            r"incorrect)\b[ ,;:!-]+\S",
        ),
        ("greeting", r"^(hi|hello|hey|hiya|good (morning|afternoon|evening)|yo)\b"),
        ("thanks", r"^(thanks|thank you|cheers|great|nice|cool|awesome|perfect|well done)\b"),
    )
)
FUTURE_RE = re.compile(r"\b(always|from now on|in (the )?future|whenever|every time|by default)\b")
QUESTION_RE = re.compile(
    r"^(what|which|where|who|how many|how much|is|are|was|were|do|does|did|can|could|will|"
    r"would|should|has|have)\b"
)


@dataclass(frozen=True)
class Understood:
    """One message, read once: what it is and, when it parses as a request, what it asks
    (``request`` is set whatever the intent, so a clarifying answer that is really a new
    instruction is seen as one)."""

    intent: Intent
    request: Request | None = None
    text: str = ""  # what was read: the message, without a greeting that led into it


GREETING_LEAD_RE = re.compile(
    r"^(hi|hello|hey|hiya|yo|good (morning|afternoon|evening))\b[ ,!.:;-]*", re.IGNORECASE
)


def understand(text: str) -> Understood:
    """The one reading of a message the turn works from. A greeting that leads into a
    request or a question ("hey, what colour is the bar?") is read as what follows it."""
    rest = GREETING_LEAD_RE.sub("", text.strip(), count=1)
    if rest != text.strip() and rest.strip(" ,!.?"):
        after = parse(rest)
        intent = _intent(rest, after)
        if intent != "maybe_preference":  # "hey there" stays a greeting
            return Understood(intent, after, rest)
    request = parse(text)
    return Understood(_intent(text, request), request, text)


def classify(text: str) -> Intent:
    return understand(text).intent


def _intent(text: str, request: Request | None) -> Intent:
    low = normalise(text)
    if not low:
        return "empty"
    for intent, pattern in _RULES:
        if pattern.search(low):
            return intent
    if FUTURE_RE.search(low):
        return "maybe_preference"  # "always put fruit in the blue bin" is a rule, not a job
    if request is not None or looks_like_instruction(text):
        return "instruction"
    if text.strip().endswith("?") or QUESTION_RE.match(low):
        return "question"
    return "maybe_preference"

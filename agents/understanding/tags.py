"""The word-level BIO tags a tagger writes and the decoder reads (issue 13).

A word's tag names its role in the request: ``V.<verb>`` the verb words of an action,
``SUBJ`` what it moves, ``DEST`` the object it goes on or into, ``REGION`` a table region,
``REL.<kind>`` the relation words with ``ANCHOR``/``ANCHOR2`` their objects, ``PERSON`` "to
me", ``AVOID`` and ``CL.<kind>`` a constraint clause, ``QOBJ`` what a question is about,
``DEG`` a degree that moves something only part of the way ("a bit", "slightly").
``TAGS`` is fixed and ordered so a model's output layer keeps a stable index; add a role at
the end, never in the middle.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from bus.request_messages import RELATIONS, VERBS, ClauseKind

CLAUSE_KINDS: tuple[str, ...] = ClauseKind.__args__  # type: ignore[attr-defined]
OBJECT_ROLES = ("SUBJ", "DEST", "ANCHOR", "ANCHOR2", "AVOID", "QOBJ")
ROLES: tuple[str, ...] = (
    *(f"V.{verb}" for verb in VERBS),
    "SUBJ",
    "DEST",
    "REGION",
    *(f"REL.{kind}" for kind in RELATIONS),
    "ANCHOR",
    "ANCHOR2",
    "PERSON",
    "AVOID",
    *(f"CL.{kind}" for kind in CLAUSE_KINDS),
    "QOBJ",
    "DEG",
)
OUTSIDE = "O"
TAGS: tuple[str, ...] = (OUTSIDE, *(f"{p}-{role}" for role in ROLES for p in ("B", "I")))
TAG_INDEX: dict[str, int] = {tag: i for i, tag in enumerate(TAGS)}

_WORD_RE = re.compile(r"[a-z0-9]+(?:'[a-z]+)*|[^\sa-z0-9]")


def words(text: str) -> list[str]:
    """The words of ``text``: lower-cased, punctuation split off as its own word, an
    apostrophe kept inside ("what's", "don't"). The one tokeniser tags are counted in."""
    return _WORD_RE.findall(text.lower().replace("\u2019", "'"))


def is_punct(word: str) -> bool:
    return not any(ch.isalnum() for ch in word)


def join_words(ws: list[str]) -> str:
    """A span's words as said, without its punctuation: what ``said`` fields hold."""
    return " ".join(w for w in ws if not is_punct(w))


class Span(NamedTuple):
    role: str
    start: int
    end: int  # exclusive


def spans(tags: list[str]) -> list[Span]:
    """The tagged spans in order. An ``I-`` that does not continue a span of its role opens
    one, so a model's slightly ill-formed output still decodes."""
    found: list[Span] = []
    role: str | None = None
    start = 0
    for i, tag in enumerate(tags):
        if tag not in TAG_INDEX:
            raise ValueError(f"unknown tag {tag!r} at word {i}; expected one of tags.TAGS")
        prefix, _, tag_role = tag.partition("-")
        if prefix == "I" and tag_role == role:
            continue
        if role is not None:
            found.append(Span(role, start, i))
        role, start = (tag_role, i) if prefix in ("B", "I") else (None, i)
    if role is not None:
        found.append(Span(role, start, len(tags)))
    return found

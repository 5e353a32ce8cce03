"""Gold tags for a labelled message: its Request's ``said`` spans laid back onto its words.

The people's training writers (people.TRAIN_WRITERS) are labelled with Requests, not tags;
the tagger learns from tags. ``align`` writes the tags a labeller following the generator's
conventions would have written (an object's span is its ``said``, a relation's words run from
its object to its anchor, a verb's from its action's first word to its first span, ...) and
keeps them only when :func:`agents.understanding.decode.decode` reads them back as the gold
Request. A message it cannot align still teaches the intent and the question kind.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache

from agents.understanding.decode import FRONTED_PRONOUNS, decode
from agents.understanding.evaluate import same_request
from agents.understanding.lexicon import lexicon, past_phrases, region
from agents.understanding.tags import OUTSIDE, is_punct, words
from bus.request_messages import Action, ObjectRef, Request

PREPOSITIONS = frozenset({"in", "into", "to", "on", "onto", "at", "towards", "toward", "over"})
CANDIDATES = 32  # tag sequences tried per message: every mix of _action's five choices
# Phrases that open an action's words without being its verb: "same with the green one",
# "now the lemon too", "do the same for the pear", "not there, on the tray". The generator
# leaves them untagged (the verb is the turn before's, or implied); a verb tag on them would
# teach the tagger a verb the words do not say.
FOLLOW_UP_OPENERS = (
    "do the same thing", "do the same", "the same", "same thing", "same", "repeat that",
    "repeat", "do that", "do it", "again", "likewise", "once more", "one more time",
    "copy that", "mirror that", "as well", "too", "also", "no", "not", "there", "with",
    "w", "for", "on", "in",
)  # fmt: skip


@dataclass(frozen=True)
class Found:
    start: int
    end: int  # exclusive


def find(ws: list[str], said: str, lo: int = 0, hi: int | None = None) -> Found | None:
    """Where ``said`` (a span's words as said, without punctuation) lies in ``ws[lo:hi]``:
    the first run of words, punctuation skipped, that spells it."""
    target = [w for w in words(said) if not is_punct(w)]
    hi = len(ws) if hi is None else hi
    if not target:
        return None
    for start in range(lo, hi):
        if ws[start] != target[0]:
            continue
        k, i = 0, start
        while i < hi and k < len(target):
            if is_punct(ws[i]):
                i += 1
                continue
            if ws[i] != target[k]:
                break
            k, i = k + 1, i + 1
        if k == len(target):
            return Found(start, i)
    return None


class _Tags:
    """A tag sequence being written; a span is written only over words still outside."""

    def __init__(self, n: int) -> None:
        self.tags = [OUTSIDE] * n

    def free(self, start: int, end: int) -> bool:
        return start < end and all(t == OUTSIDE for t in self.tags[start:end])

    def mark(self, role: str, start: int, end: int) -> bool:
        if not self.free(start, end):
            return False
        for i in range(start, end):
            self.tags[i] = f"{'B' if i == start else 'I'}-{role}"
        return True


@cache
def _relation_words() -> frozenset[str]:
    return frozenset(w for kind in lexicon().relations.values() for p in kind for w in p.split())


@cache
def _openers() -> frozenset[tuple[str, ...]]:
    """FOLLOW_UP_OPENERS and the lexicon's connectives, fillers, greetings and hedges, as
    word tuples."""
    lex = lexicon()
    phrases = {*FOLLOW_UP_OPENERS, *lex.then, *lex.fillers, *lex.greetings, *lex.hedges}
    return frozenset(tuple(w for w in p.split() if not is_punct(w)) for p in phrases) - {()}


def _past_opener(t: _Tags, ws: list[str], k: int, hi: int) -> int:
    """Where the free words from ``k`` (up to ``hi`` or the first tagged word) stop being
    punctuation or an opener phrase."""
    free_end = next((i for i in range(k, hi) if t.tags[i] != OUTSIDE), hi)
    return past_phrases(ws[:free_end], k, _openers())


@cache
def _pronouns() -> frozenset[str]:
    """The one-word pronouns a fronted object's action refers to it by ("it", "em")."""
    plural = {p for p in lexicon().plural_pronouns if " " not in p}
    return FRONTED_PRONOUNS | plural


def _relation_start(ws: list[str], head: int, anchor: int) -> Iterator[int]:
    """Where a relation's words may begin between an object's first word and its anchor:
    at a relation word of the lexicon first, then at every other word."""
    order = [k for k in range(head + 1, anchor) if ws[k] in _relation_words()]
    order += [k for k in range(head + 1, anchor) if k not in order]
    yield from order


def _object(
    t: _Tags, ws: list[str], role: str, ref: ObjectRef, lo: int, hi: int, split: int
) -> Found | None:
    """Mark an object's span (and its relation's, where it has one); ``split`` picks which
    of the relation's possible word boundaries to try."""
    if not ref.said:
        return None
    where = find(ws, ref.said, lo, hi)
    if where is None:
        return None
    if ref.relation is None:
        return where if t.mark(role, where.start, where.end) else None
    anchor = find(ws, ref.relation.anchor.said, where.start + 1, where.end)
    if anchor is not None:  # "the cube next to the bowl"
        starts = list(_relation_start(ws, where.start, anchor.start))
    else:  # said after the verb: "how many things | are in | the tray"
        anchor = find(ws, ref.relation.anchor.said, where.end, hi)
        if anchor is None:
            return None
        starts = list(_relation_start(ws, where.end - 1, anchor.start))
    if not starts:
        return None
    k = starts[min(split, len(starts) - 1)]
    t.mark(role, where.start, min(k, where.end))
    t.mark(f"REL.{ref.relation.kind}", k, anchor.start)
    _object(t, ws, "ANCHOR", ref.relation.anchor, anchor.start, anchor.end, 0)
    if ref.relation.second is not None:
        _object(t, ws, "ANCHOR2", ref.relation.second, anchor.end, where.end, 0)
    return where


def _first_free(t: _Tags, lo: int, hi: int) -> int | None:
    return next((i for i in range(lo, hi) if t.tags[i] == OUTSIDE), None)


def _region(t: _Tags, ws: list[str], name: str, lo: int, hi: int) -> bool:
    """The longest run of free words in ``ws[lo:hi]`` naming region ``name``, without a
    leading preposition."""
    best: tuple[int, int] | None = None
    for start in range(lo, hi):
        if ws[start] in PREPOSITIONS or is_punct(ws[start]):
            continue
        for end in range(start + 1, hi + 1):
            if not t.free(start, end) or is_punct(ws[end - 1]):
                continue
            if region(ws[start:end]) == name and (best is None or end - start > best[1] - best[0]):
                best = (start, end)
    return best is not None and t.mark("REGION", *best)


def _phrase(t: _Tags, ws: list[str], role: str, phrases: list[str], lo: int, hi: int) -> bool:
    """The longest of ``phrases`` said in free words of ``ws[lo:hi]``."""
    for said in sorted(phrases, key=lambda p: -len(p.split())):
        where = find(ws, said, lo, hi)
        if where is not None and t.mark(role, where.start, where.end):
            return True
    return False


def _action(t: _Tags, ws: list[str], action: Action, choice: int, lo: int) -> int:
    """Mark one action's spans within its ``said``; returns where the next action may start."""
    where = find(ws, action.said, lo) if action.said else None
    a_lo, a_hi = (where.start, where.end) if where else (lo, len(ws))
    if action.subject is not None:
        subject = _object(t, ws, "SUBJ", action.subject, a_lo, a_hi, choice % 2)
        if subject is None:  # a fronted phrase outside the action: its pronoun is in it
            _object(t, ws, "SUBJ", action.subject, 0, len(ws), choice % 2)
            pronoun = next(
                (i for i in range(a_lo, a_hi) if ws[i] in _pronouns()),
                None,
            )
            if pronoun is not None:
                t.mark("SUBJ", pronoun, pronoun + 1)
    if action.a_little or choice // 4 % 2:  # before the target, whose words it is not
        _phrase(t, ws, "DEG", lexicon().degrees, a_lo, a_hi)
    after = max((i + 1 for i in range(a_lo, a_hi) if t.tags[i] != OUTSIDE), default=a_lo)
    target = action.target
    if target is not None and target.object is not None:
        if _object(t, ws, "DEST", target.object, after, a_hi, choice // 2 % 2) is None:
            _object(t, ws, "DEST", target.object, a_lo, a_hi, choice // 2 % 2)  # fronted
    elif target is not None and target.relation is not None:
        rel = target.relation
        anchor = find(ws, rel.anchor.said, a_lo, a_hi)
        if anchor is not None:
            start = anchor.start
            while start > a_lo and t.tags[start - 1] == OUTSIDE and not is_punct(ws[start - 1]):
                start -= 1
            t.mark(f"REL.{rel.kind}", start, anchor.start)
            _object(t, ws, "ANCHOR", rel.anchor, anchor.start, anchor.end, 0)
            if rel.second is not None:
                _object(t, ws, "ANCHOR2", rel.second, anchor.end, a_hi, 0)
    elif target is not None and target.region is not None:
        _region(t, ws, target.region, a_lo, a_hi)
    elif target is not None and target.person:
        _phrase(t, ws, "PERSON", ["over to me", "to me", "me"], a_lo, a_hi)
    first = _first_free(t, a_lo, a_hi)
    if where is not None and first == a_lo:
        start = _verb_start(t, ws, a_lo, a_hi, past_follow_up=not choice // 16 % 2)
        if start is not None:
            end = start + 1
            whole = choice // 8 % 2 or (action.subject is None and action.target is None)
            while whole and end < a_hi and t.tags[end] == OUTSIDE:
                end += 1
            t.mark(f"V.{action.verb}", start, end)
    return a_hi if where else lo


def _verb_start(t: _Tags, ws: list[str], lo: int, hi: int, past_follow_up: bool) -> int | None:
    """Where an action's verb tag starts: its first word, unless its words open with an
    opener (_openers); then (``past_follow_up``) the first free word after them ("now | put
    it in the box"), none where a span follows them ("same with | the green one"), or no
    verb at all."""
    k = _past_opener(t, ws, lo, hi)
    if k == lo:
        return lo
    if not past_follow_up:
        return None
    return k if k < hi and t.tags[k] == OUTSIDE else None


def _candidate(ws: list[str], request: Request, choice: int) -> list[str]:
    t = _Tags(len(ws))
    lo = 0
    for action in request.actions:
        lo = _action(t, ws, action, choice, lo)
    for clause in request.clauses:
        where = find(ws, clause.said)
        if where is None:
            continue
        if clause.object is not None:
            _object(t, ws, "AVOID", clause.object, where.start, where.end, 0)
        for i in range(where.start, where.end):
            j = i
            while j < where.end and t.tags[j] == OUTSIDE:
                j += 1
            if j > i:
                t.mark(f"CL.{clause.kind}", i, j)
    question = request.question
    if question is not None and question.object is not None:
        _object(t, ws, "QOBJ", question.object, 0, len(ws), choice % 2)
    return t.tags


def align(text: str, request: Request, follows_turn: bool = False) -> list[str] | None:
    """Tags for ``text`` that decode to ``request``, or None where none found does.

    ``follows_turn``: the message takes its verb from the turn before (it has a context)."""
    ws = words(text)
    kind = request.question.kind if request.question else None
    previous = request.actions[0].verb if request.actions and follows_turn else None
    seen: set[tuple[str, ...]] = set()
    for tags in (_candidate(ws, request, c) for c in range(CANDIDATES)):
        key = tuple(tags)
        if key in seen:
            continue
        seen.add(key)
        for verb in dict.fromkeys((None, previous)):
            got = decode(ws, tags, request.intent, kind, text, verb)
            if same_request(got, request):
                return tags
    return None

"""Tagged words -> a Request: the one place spans become actions, targets, clauses and a
question (issue 13). The model calls it on its predicted tags, the generator's tests on the
gold ones, so both read a sentence by the same rules:

- each ``V.<verb>`` span starts an action; the SUBJ/DEST/REGION/PERSON/REL spans after it
  belong to it. An object span with no verb before it (a preference "reds top left", a
  follow-up "now the green one too") starts an action of its own: verb ``stack`` when it goes
  onto an object that is not a receptacle, ``place`` otherwise. A second SUBJ starts another
  action with the verb of the one before ("put X in the bin and Y in the tray").
- an action without a SUBJ is ellipsis (subject None, "the same as before"); a verbless
  follow-up with no target ("now the green one too") takes ``previous_verb`` (the turn
  before's) when the caller knows it. ``give`` with no target gives to the person.
- a fronted object with no action of its own ("the cube by the bowl, stick it on the
  tray") is the subject of the pronoun of the action after it.
- an object's ``said`` runs through a relation that describes it ("the cube next to the
  bowl"); an action's through a particle after its last span ("pick the cube up").
- a question's ``said`` is the message without its leading greeting or fillers, up to its
  first question mark.
- the target is the DEST, REGION or PERSON span (the last, when a self-repair names two);
  when there is none, the last relation
  (REL + ANCHOR [+ ANCHOR2]) of an action that puts something down is the target ("put X to
  the left of Y"). Every other relation describes the object span just before it ("the block
  left of the cube").
- a constraint is said once however many spans say it: a clause span of a kind already
  said, where one of the two names no object, is that clause's other words ("no more |
  than two high", "leave | the phone | alone"); two that name different objects stay two.
- a question's object is the object span before its first question mark, where it has one
  (what follows is a comment: "what's under the cube? something's wedged there").
- on a receptacle is into it: a stack whose target is a receptacle is a place ("stick it on
  the tray"), as the labelling guide has it.
- a no_touch clause always names an object: an object span right after its words is its
  object, however the tagger read it ("don't touch | the phone").
- what a ``count`` question counts is a group ("how many red?" counts every red thing).
- a ``nearest`` question is asked the other way (``farthest``) when a word outside its object
  span is a far word of the lexicon ("what is furthest from the cube"); the question kind says
  it is about distance, the word says which way.
- a span of symbols alone (an emoji, "?!") is no part of the request.
- attributes inside an object span come from :func:`agents.understanding.lexicon.normalise`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec

from agents.understanding.lexicon import canonical, far_words, normalise, without_leading_noise
from agents.understanding.tags import Span, is_punct, join_words, spans
from bus.request_messages import (
    Action,
    Clause,
    ObjectRef,
    Question,
    Relation,
    Request,
    Target,
)

ACTION_INTENTS = frozenset({"instruction", "preference", "correction"})
QUESTION_INTENT = "question"
UNKNOWN_QUESTION = "other"
COUNT_QUESTION = "count"
NO_TARGET_VERBS = frozenset({"pick", "sort", "tidy", "tower"})  # a relation there describes
IMPLICIT_VERB = "place"
IMPLICIT_ONTO_OBJECT_VERB = "stack"
GIVE = "give"
PARTWAY_VERBS = frozenset({"push", "place"})  # "a bit" moves these part of the way; "tidy
# it up a bit" is still a whole tidy


def asks_farthest(ws: list[str], question_kind: str | None, object_words: set[int]) -> bool:
    """A "nearest" question asked the other way ("what is farthest from me"): a far word
    outside the span of what it is measured from."""
    return question_kind == NEAREST_QUESTION and any(
        canonical(w) in far_words() for j, w in enumerate(ws) if j not in object_words
    )


def partway(verb: str, target: Target | None, said: bool) -> bool:
    """Whether an action said with a degree ("a bit") moves its object only part of the way:
    a push or place, to a region or an object or in no said direction; next to an object it
    goes to the relation's point whatever the degree ("a bit left of the bowl")."""
    return said and verb in PARTWAY_VERBS and (target is None or target.relation is None)


QUESTION_END = "?"
NEAREST_QUESTION = "nearest"
FRONTED_PRONOUNS = frozenset({"it", "that", "this"})
PARTICLES = frozenset({"up", "down", "away", "over", "back", "around"})


def _said_once(clauses: list[Clause]) -> list[Clause]:
    """The message's constraints, each once: a clause of a kind already kept merges into it
    when either names no object or both name the same one (the kept one takes the object)."""
    kept: list[Clause] = []
    for clause in clauses:
        same = next(
            (
                i for i, k in enumerate(kept)
                if k.kind == clause.kind
                and (k.object is None or clause.object is None or k.object == clause.object)
            ),
            None,
        )  # fmt: skip
        if same is None:
            kept.append(clause)
            continue
        first = kept[same]
        kept[same] = Clause(
            kind=first.kind,
            object=first.object if first.object is not None else clause.object,
            said=f"{first.said} {clause.said}".strip(),
        )
    return kept


@dataclass
class _RelationSpan:
    relation: Relation
    owner: ObjectRef | None  # the object span just before it
    owner_start: int
    end: int

    def describe_owner(self, ws: list[str]) -> None:
        """The relation describes the object before it, whose ``said`` now runs through it
        ("the cube next to the bowl")."""
        if self.owner is not None and self.owner.relation is None:
            self.owner.relation = self.relation
            self.owner.said = join_words(ws[self.owner_start : self.end])


def said_through_particles(ws: list[str], start: int, end: int) -> str:
    """An action's words, with a particle left after its last span ("pick the cube up")."""
    while end < len(ws) and ws[end] in PARTICLES:
        end += 1
    return join_words(ws[start:end])


@dataclass
class _ActionDraft:
    verb: str | None
    start: int
    end: int
    subject: ObjectRef | None = None
    targets: list[Target] = field(default_factory=list)
    relations: list[_RelationSpan] = field(default_factory=list)
    a_little: bool = False  # a DEG span: "nudge it a bit"

    def is_fronted_object(self) -> bool:
        """An object said on its own before the action that handles it."""
        return self.verb is None and self.subject is not None and not self.targets

    def finish(self, ws: list[str], previous_verb: str | None) -> Action:
        target = self.targets[-1] if self.targets else None  # "not the bin, the tray": the last
        described = self.relations
        if target is None and self.relations and self.verb not in NO_TARGET_VERBS:
            target = Target(relation=self.relations[-1].relation)
            described = self.relations[:-1]
        for rel in described:
            rel.describe_owner(ws)
        verb = self.verb
        if verb is None and target is None and previous_verb is not None:
            verb = previous_verb
        elif verb is None:
            onto_object = target is not None and target.object is not None
            verb = IMPLICIT_ONTO_OBJECT_VERB if onto_object else IMPLICIT_VERB
        if verb == GIVE and target is None:
            target = Target(person=True)
        # on a receptacle is into it: "apple in bin", "stick it on the tray"
        if verb == IMPLICIT_ONTO_OBJECT_VERB and target and _is_receptacle(target.object):
            verb = IMPLICIT_VERB
        return Action(
            verb=verb,  # type: ignore[arg-type]
            subject=self.subject,
            target=target,
            said=said_through_particles(ws, self.start, self.end),
            a_little=partway(verb, target, self.a_little),
        )


def _names_what_is_not_touched(found: list[Span], i: int) -> bool:
    """The no_touch clause span ``found[i]`` is followed, word for word, by an object span
    the tagger read as something to move: the clause's own object, mislabelled."""
    return (
        i + 1 < len(found)
        and found[i + 1].role in ("SUBJ", "DEST")
        and found[i + 1].start == found[i].end
    )


def _is_receptacle(ref: ObjectRef | None) -> bool:
    return ref is not None and ref.receptacle is not None


def _object(ws: list[str], span: Span) -> ObjectRef:
    ref = normalise(span.role, ws[span.start : span.end])
    assert isinstance(ref, ObjectRef)
    return ref


def _merge_fronted(drafts: list[_ActionDraft], ws: list[str]) -> list[_ActionDraft]:
    """ "the cube by the bowl, stick it on the tray": the fronted object replaces the pronoun."""
    merged: list[_ActionDraft] = []
    for i, draft in enumerate(drafts):
        after = drafts[i + 1] if i + 1 < len(drafts) else None
        pronoun = after.subject.pronoun if after and after.subject else None
        if (
            after is not None
            and draft.is_fronted_object()
            and after.verb is not None
            and pronoun in FRONTED_PRONOUNS
        ):
            for rel in draft.relations:  # "the cube by the bowl": they describe it
                rel.describe_owner(ws)
            after.subject = draft.subject
            continue
        merged.append(draft)
    return merged


def _question_end(ws: list[str], start: int = 0) -> int:
    """Where the first question mark at or after ``start`` is (the end of the words if none)."""
    return next((i for i in range(start, len(ws)) if ws[i] == QUESTION_END), len(ws))


def question_said(ws: list[str]) -> str:
    start = without_leading_noise(ws)
    end = _question_end(ws, start)
    return join_words(ws[start:end])


def decode(
    ws: list[str],
    tags: list[str],
    intent: str,
    question_kind: str | None,
    text: str,
    previous_verb: str | None = None,
) -> Request:
    """The Request that ``tags`` (one per word of ``ws``) say, for a message of ``intent``;
    ``previous_verb`` is the verb of the turn before, for a follow-up that leaves it out."""
    if len(ws) != len(tags):
        raise ValueError(f"decode: {len(ws)} words but {len(tags)} tags")
    # a span of symbols alone ("🤖", "?!") says nothing any role could hold
    found = [sp for sp in spans(tags) if not all(is_punct(w) for w in ws[sp.start : sp.end])]
    drafts: list[_ActionDraft] = []
    clauses: list[Clause] = []
    question_object: ObjectRef | None = None
    question_object_words: set[int] = set()  # the positions of the question's object span
    asked_by = _question_end(ws)  # a question's object is asked before it
    loose: list[_RelationSpan] = []  # relations outside any action (a question's)
    last_object: ObjectRef | None = None
    last_start = 0  # where last_object's span begins
    current: _ActionDraft | None = None

    def action_for(span: Span, opens_on_subject: bool = False) -> _ActionDraft:
        nonlocal current
        if current is None or (opens_on_subject and current.subject is not None):
            shared = current.verb if current is not None else None  # "X in the bin and Y too"
            current = _ActionDraft(verb=shared, start=span.start, end=span.end)
            drafts.append(current)
        current.end = max(current.end, span.end)
        return current

    i = 0
    while i < len(found):
        span = found[i]
        role = span.role
        if role.startswith("V."):
            current = _ActionDraft(verb=role[2:], start=span.start, end=span.end)
            drafts.append(current)
        elif role == "SUBJ":
            draft = action_for(span, opens_on_subject=True)
            draft.subject = last_object = _object(ws, span)
            last_start = span.start
        elif role == "DEST":
            last_object, last_start = _object(ws, span), span.start
            action_for(span).targets.append(Target(object=last_object))
        elif role == "REGION":
            named = normalise(role, ws[span.start : span.end])
            action_for(span).targets.append(Target(region=named))  # type: ignore[arg-type]
        elif role == "PERSON":
            action_for(span).targets.append(Target(person=True))
        elif role == "DEG":
            action_for(span).a_little = True
        elif role.startswith("REL."):
            anchor = second = None
            end = span.end
            if i + 1 < len(found) and found[i + 1].role == "ANCHOR":
                i += 1
                anchor, end = _object(ws, found[i]), found[i].end
                if i + 1 < len(found) and found[i + 1].role == "ANCHOR2":
                    i += 1
                    second, end = _object(ws, found[i]), found[i].end
            if anchor is not None:
                relation = Relation(kind=role[4:], anchor=anchor, second=second)  # type: ignore[arg-type]
                rel = _RelationSpan(relation, last_object, last_start, end)
                if current is not None:
                    current.relations.append(rel)
                    current.end = max(current.end, end)
                else:
                    loose.append(rel)
                last_object, last_start = anchor, found[i].start
        elif role.startswith("CL.") or role == "AVOID":
            kind = "no_touch" if role == "AVOID" else role[3:]
            obj, start, end = None, span.start, span.end
            if role == "AVOID":
                obj = _object(ws, span)
            elif i + 1 < len(found) and found[i + 1].role == "AVOID":
                i += 1
                obj, end = _object(ws, found[i]), found[i].end
            elif kind == "no_touch" and _names_what_is_not_touched(found, i):
                i += 1  # "don't touch | the phone": a no_touch clause always names its object
                obj, end = _object(ws, found[i]), found[i].end
            clauses.append(Clause(kind=kind, object=obj, said=join_words(ws[start:end])))  # type: ignore[arg-type]
        elif role == "QOBJ" and not (question_object is not None and span.start > asked_by):
            question_object = last_object = _object(ws, span)
            last_start = span.start
            question_object_words.update(range(span.start, span.end))
        i += 1

    for rel in loose:
        rel.describe_owner(ws)
    actions = (
        [draft.finish(ws, previous_verb) for draft in _merge_fronted(drafts, ws)]
        if intent in ACTION_INTENTS
        else []
    )
    question = None
    if intent == QUESTION_INTENT:
        if question_kind == COUNT_QUESTION and question_object is not None:
            question_object = msgspec.structs.replace(question_object, every=True)
        question = Question(
            kind=question_kind or UNKNOWN_QUESTION,  # type: ignore[arg-type]
            object=question_object,
            said=question_said(ws),
            farthest=asks_farthest(ws, question_kind, question_object_words),
        )
    return Request(
        text=text,
        intent=intent,  # type: ignore[arg-type]
        actions=actions,
        clauses=_said_once(clauses) if intent in ACTION_INTENTS else [],
        question=question,
    )

"""The held-out people's utterances load, cover what the understanding step must read, and
are labelled in the world's vocabulary by the guide (data/PEOPLE.md)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator

import pytest

from agents.understanding.people import (
    TRAIN_WRITERS,
    WRITERS,
    PeopleExample,
    by_writer,
    load_people,
    training_people,
)
from agents.understanding.tags import is_punct, words
from bus import vocab
from bus.request_messages import (
    INTENTS,
    QUESTION_KINDS,
    RELATIONS,
    VERBS,
    ClauseKind,
    ObjectRef,
    Request,
)

CLAUSE_KINDS: tuple[str, ...] = ClauseKind.__args__  # type: ignore[attr-defined]
MIN_EXAMPLES = 600  # issue 13: at least 600 utterances written the way people talk
MIN_PER_WRITER = 60  # enough for a held-out writer to be a split of its own
MIN_MULTI_ACTION = 20  # "put X on Y and then move Z to the top right"


@pytest.fixture(scope="module")
def people() -> list[PeopleExample]:
    return load_people()


def object_refs(request: Request) -> Iterator[ObjectRef]:
    """Every object description in a request, nested anchors included."""

    def walk(ref: ObjectRef | None) -> Iterator[ObjectRef]:
        if ref is None:
            return
        yield ref
        if ref.relation is not None:
            yield from walk(ref.relation.anchor)
            yield from walk(ref.relation.second)

    for action in request.actions:
        yield from walk(action.subject)
        if action.target is not None:
            yield from walk(action.target.object)
            if action.target.relation is not None:
                yield from walk(action.target.relation.anchor)
                yield from walk(action.target.relation.second)
    for clause in request.clauses:
        yield from walk(clause.object)
    if request.question is not None:
        yield from walk(request.question.object)


def relation_kinds(request: Request) -> set[str]:
    kinds = {ref.relation.kind for ref in object_refs(request) if ref.relation is not None}
    for action in request.actions:
        if action.target is not None and action.target.relation is not None:
            kinds.add(action.target.relation.kind)
    return kinds


def test_enough_utterances_from_every_writer(people: list[PeopleExample]) -> None:
    assert len(people) >= MIN_EXAMPLES
    counts = Counter(example.writer for example in people)
    assert set(counts) == set(WRITERS)
    thin = {writer: n for writer, n in counts.items() if n < MIN_PER_WRITER}
    assert not thin, f"writers with fewer than {MIN_PER_WRITER} lines: {thin}"
    assert len(by_writer(people, ("w1", "w2"))) == counts["w1"] + counts["w2"]


def test_no_text_is_written_twice(people: list[PeopleExample]) -> None:
    counts = Counter(" ".join(example.text.lower().split()) for example in people)
    assert not [text for text, n in counts.items() if n > 1]


def test_every_intent_verb_relation_clause_and_question_kind_is_present(
    people: list[PeopleExample],
) -> None:
    requests = [example.request for example in people]
    missing = {
        "intent": set(INTENTS) - {r.intent for r in requests},
        "verb": set(VERBS) - {a.verb for r in requests for a in r.actions},
        "relation": set(RELATIONS) - set().union(*(relation_kinds(r) for r in requests)),
        "clause": set(CLAUSE_KINDS) - {c.kind for r in requests for c in r.clauses},
        "question": set(QUESTION_KINDS) - {r.question.kind for r in requests if r.question},
    }
    assert not any(missing.values()), missing
    assert sum(len(r.actions) > 1 for r in requests) >= MIN_MULTI_ACTION


def test_every_value_is_in_the_vocabulary(people: list[PeopleExample]) -> None:
    allowed = {
        "color": vocab.COLORS,
        "shape": vocab.SHAPES,
        "name": vocab.OBJECTS,
        "category": vocab.CATEGORIES,
        "receptacle": vocab.RECEPTACLES,
    }
    bad = []
    for example in people:
        for ref in object_refs(example.request):
            for field, values in allowed.items():
                value = getattr(ref, field)
                if value is not None and value not in values:
                    bad.append((example.text, field, value))
            if ref.ordinal == 0:
                bad.append((example.text, "ordinal", 0))
        for action in example.request.actions:
            region = action.target.region if action.target else None
            if region is not None and region not in vocab.REGIONS:
                bad.append((example.text, "region", region))
    assert not bad, bad[:10]


def test_labels_follow_the_guide(people: list[PeopleExample]) -> None:
    """The structure the guide promises: one target field, a second anchor only for
    "between", a question exactly when the intent is one, a person for "give"."""
    bad = []
    for example in people:
        request = example.request
        if request.confidence != 1.0 or request.by != "model":
            bad.append((example.text, "confidence/by"))
        if (request.question is not None) != (request.intent == "question"):
            bad.append((example.text, "question iff intent question"))
        if request.actions and request.intent not in ("instruction", "preference", "correction"):
            bad.append((example.text, f"actions on intent {request.intent}"))
        if request.intent == "instruction" and not request.actions:
            bad.append((example.text, "an instruction with no action"))
        relations = [ref.relation for ref in object_refs(request) if ref.relation is not None]
        for action in request.actions:
            target = action.target
            if target is not None:
                set_fields = [target.region, target.object, target.relation, target.person or None]
                if sum(value is not None for value in set_fields) != 1:
                    bad.append((example.text, "target needs exactly one field"))
                if target.relation is not None:
                    relations.append(target.relation)
            if (action.verb == "give") != (target is not None and target.person):
                bad.append((example.text, "give goes to the person, and only give"))
            if action.verb == "stack" and target is not None and target.object is None:
                bad.append((example.text, "stack targets an object"))
        for relation in relations:
            if (relation.kind == "between") != (relation.second is not None):
                bad.append((example.text, "a second anchor exactly for between"))
        for clause in request.clauses:
            if (clause.kind == "no_touch") != (clause.object is not None):
                bad.append((example.text, "an object exactly for no_touch"))
    assert not bad, bad[:10]


def test_every_said_is_the_persons_own_words(people: list[PeopleExample]) -> None:
    """Each part's ``said`` is a span of the message, so a tagger's spans can be read off."""
    bad = []
    for example in people:
        request = example.request
        parts = [*object_refs(request), *request.actions, *request.clauses]
        if request.question is not None:
            parts.append(request.question)
        for part in parts:
            if not part.said or part.said not in example.text:
                bad.append((example.text, part.said))
    assert not bad, bad[:10]


def test_a_follow_up_without_its_verb_names_the_turn_before(people: list[PeopleExample]) -> None:
    for example in people:
        if example.context:
            assert example.context != example.text
            assert example.request.actions, example.text


def test_the_dev_and_test_writers_split_the_people_apart(people):
    from agents.understanding.evaluate import people as golds
    from agents.understanding.people import DEV_WRITERS, TEST_WRITERS

    assert not set(DEV_WRITERS) & set(TEST_WRITERS)
    assert set(DEV_WRITERS) | set(TEST_WRITERS) == set(WRITERS)
    assert len(golds()) + len(golds(DEV_WRITERS)) == len(people)


GUIDE_CHECKS = (
    test_no_text_is_written_twice,
    test_every_value_is_in_the_vocabulary,
    test_labels_follow_the_guide,
    test_every_said_is_the_persons_own_words,
    test_a_follow_up_without_its_verb_names_the_turn_before,
)


@pytest.mark.parametrize("check", GUIDE_CHECKS, ids=[c.__name__[5:] for c in GUIDE_CHECKS])
def test_the_training_writers_are_labelled_by_the_same_guide(check) -> None:
    check(training_people())


def test_the_training_writers_are_apart_from_the_held_out_ones(
    people: list[PeopleExample],
) -> None:
    """Trained-on lines are other people's and never a held-out line again, word for word."""
    training = training_people()
    counts = Counter(example.writer for example in training)
    assert set(counts) == set(TRAIN_WRITERS) and not set(TRAIN_WRITERS) & set(WRITERS)
    assert min(counts.values()) >= MIN_PER_WRITER, counts

    def plain(text: str) -> str:
        return " ".join(w for w in words(text) if not is_punct(w))

    held_out = {plain(example.text) for example in people}
    assert not [e.text for e in training if plain(e.text) in held_out]

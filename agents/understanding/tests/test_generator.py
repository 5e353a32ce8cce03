"""The generator and the decoder agree: decode(gold tags) is the gold Request; the splits
keep template families apart; every intent, verb, relation, question and clause kind is said."""

from __future__ import annotations

from collections import Counter

import msgspec
import pytest

from agents.understanding.decode import decode
from agents.understanding.generator import (
    Example,
    families,
    family_splits,
    generate,
    split_of,
    split_report,
)
from agents.understanding.tags import TAGS, words
from bus.request_messages import INTENTS, QUESTION_KINDS, RELATIONS, VERBS, ClauseKind, Request

SAMPLE = 6000
MIN_TEMPLATES = 300
MIN_FAMILIES = 60


@pytest.fixture(scope="module")
def sample() -> list[Example]:
    return generate(SAMPLE, seed=13)


def test_decode_of_gold_tags_is_the_gold_request(sample: list[Example]) -> None:
    mismatched = [
        e.template
        for e in sample
        if decode(e.words, e.tags, e.intent, e.question_kind, e.text) != e.request
    ]
    assert not mismatched, (
        f"{len(mismatched)} of {len(sample)} differ: {Counter(mismatched).most_common(5)}"
    )


def test_words_tags_and_text_line_up(sample: list[Example]) -> None:
    for e in sample:
        assert words(e.text) == e.words, e.text
        assert len(e.tags) == len(e.words) and set(e.tags) <= set(TAGS), e.template


def test_deterministic_and_distinct() -> None:
    first, again = generate(500, seed=5), generate(500, seed=5)
    assert [e.text for e in first] == [e.text for e in again]
    assert len({" ".join(e.words) for e in first}) == 500


def test_enough_templates_and_families() -> None:
    assert len(families()) >= MIN_FAMILIES
    assert sum(len(f.templates) for f in families()) >= MIN_TEMPLATES


def test_splits_keep_families_apart(sample: list[Example]) -> None:
    report = split_report()
    assert all(report[s]["families"] > 0 for s in ("train", "dev", "test")), report
    by_split: dict[str, set[str]] = {"train": set(), "dev": set(), "test": set()}
    for e in sample:
        by_split[split_of(e)].add(e.family)
    assert not (by_split["train"] & by_split["test"]) and not (by_split["train"] & by_split["dev"])
    assert not (by_split["dev"] & by_split["test"])
    test_only = generate(300, seed=1, split="test")
    assert {family_splits()[e.family] for e in test_only} == {"test"}


def test_train_only_families_train_and_leave_the_held_out_split_alone() -> None:
    late = [f for f in families() if f.train_only]
    assert late and {family_splits()[f.id] for f in late} == {"train"}
    held_out = {fid for fid, split in family_splits().items() if split != "train"}
    assert not held_out & {f.id for f in late}
    groups = {f.group for f in families() if not f.train_only}
    assert {f.group for f in late} <= groups, "a train-only family names a group of its own"


def test_every_kind_is_said(sample: list[Example]) -> None:
    intents = {e.intent for e in sample}
    questions = {e.question_kind for e in sample if e.question_kind}
    verbs, relations, clauses = set(), set(), set()
    for e in sample:
        for action in e.request.actions:
            verbs.add(action.verb)
            target = action.target
            if target is not None and target.relation is not None:
                relations.add(target.relation.kind)
            if action.subject is not None and action.subject.relation is not None:
                relations.add(action.subject.relation.kind)
        question = e.request.question
        if question is not None and question.object is not None and question.object.relation:
            relations.add(question.object.relation.kind)
        clauses |= {c.kind for c in e.request.clauses}
    assert intents == set(INTENTS)
    assert questions == set(QUESTION_KINDS)
    assert verbs == set(VERBS)
    assert relations == set(RELATIONS)
    assert clauses == set(ClauseKind.__args__)  # type: ignore[attr-defined]


def test_gold_requests_are_valid_messages(sample: list[Example]) -> None:
    """A Struct built in code skips validation; decoding its JSON does not."""
    for e in sample:
        assert msgspec.json.decode(msgspec.json.encode(e.request), type=Request) == e.request

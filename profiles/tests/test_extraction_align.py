"""The people's extraction labels laid onto their words as a class and value spans
(profiles/extraction_align.py), what the learned reader trains on beside the statements."""

from __future__ import annotations

import pytest

from language.encoder import shared_model
from profiles.extraction_align import align, class_of
from profiles.extraction_model import decode
from profiles.extraction_sets import (
    TRAIN_WRITERS,
    heldout_messages,
    labelled_messages,
    training_messages,
)
from profiles.statements import CLASSES, words
from profiles.understanding import Understanding, signature

MIN_ALIGNED = 0.95  # measured 211 of 211 on extraction.jsonl


@pytest.fixture(scope="module")
def understanding() -> Understanding:
    return Understanding(shared_model(), learned=None)


def test_every_shipped_label_has_a_class_and_most_decode_back(understanding) -> None:
    messages = labelled_messages()
    aligned = 0
    for m in messages:
        got = align(m.text, m.ops, understanding.subject_of, understanding.model.knows)
        assert got is not None and got.label in CLASSES, m.text
        if got.tags is None:
            continue
        aligned += 1
        ops = decode(words(m.text), got.label, got.tags, m.text.strip(),
                     understanding.subject_of, understanding.model.knows)  # fmt: skip
        assert [signature(op) for op in ops[:1]] == [signature(op) for op in m.ops[:1]]
    assert aligned / len(messages) >= MIN_ALIGNED


def test_no_preference_is_the_none_class() -> None:
    assert class_of([]) == "none"


def test_the_training_writers_are_other_people_than_the_held_out_ones() -> None:
    training = training_messages()
    assert {m.writer for m in training} == set(TRAIN_WRITERS)
    held = {" ".join(m.text.lower().split()) for s in ("dev", "test") for m in heldout_messages(s)}
    assert not [m.text for m in training if " ".join(m.text.lower().split()) in held]

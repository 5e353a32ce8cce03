"""The shipped learned extraction on messages written for this test (not from the
generator's templates, not from the held-out writers), and on the labelled set the rules
were written against, which the generator was not written from either."""

from __future__ import annotations

import pytest

from profiles.extraction_sets import labelled_messages, score_extraction
from profiles.understanding import Understanding, signature

MIN_OWN_EXACT = 0.75  # share of the messages below read exactly (op, kind, key)
MIN_LABELLED_F1 = 0.6  # on profiles/data/extraction.jsonl; the bench prints the figures

OWN: list[tuple[str, list[tuple[str, str, str]]]] = [
    (
        "Honestly the apples should really live in the basket, it's where they look best.",
        [("add", "placement", "placement:object=apple")],
    ),
    ("blue stuff -> bottom left, always", [("add", "placement", "placement:color=blue")]),
    (
        "I've changed my mind about the toys: they go in the crate now, not the box.",
        [("supersede", "placement", "placement:category=toy")],
    ),
    (
        "You can put the cylinders wherever you like from now on.",
        [("remove", "placement", "placement:shape=cylinder")],
    ),
    (
        "Please don't ever stack more than three things on top of each other.",
        [("add", "constraint", "constraint:max_height")],
    ),
    (
        "That stapler is mine, keep your hands off it!",
        [("add", "constraint", "constraint:no_touch:stapler")],
    ),
    (
        "Would you be so kind as to handle the glass vase with care?",
        [("add", "constraint", "constraint:careful:glass vase")],
    ),
    (
        "Keep the middle of the table empty please.",
        [("add", "constraint", "constraint:keep_clear:center")],
    ),
    ("I'm a southpaw, by the way.", [("add", "handedness", "handedness")]),
    (
        "Don't bother asking me before you move things, just do it.",
        [("add", "confirmation", "confirmation")],
    ),
    ("Could you keep your replies a bit shorter?", [("add", "style", "style:verbosity")]),
    ("Everyone calls me Bea.", [("add", "name", "name")]),
    (
        "Purple, definitely purple, that's my favourite colour.",
        [("add", "favourite", "favourite:color")],
    ),
    ("Where did you put the banana?", []),
    ("Put the green cube on the red one.", []),
    ("Thanks, that's perfect.", []),
    ("What's on the left side of the table?", []),
    ("My brother is left-handed, funny that.", []),
]


@pytest.fixture(scope="module")
def learned(model) -> Understanding:
    understanding = Understanding(model)
    assert understanding.learned is not None  # the shipped checkpoint
    return understanding


def test_messages_in_other_words_are_read(learned):
    misread = []
    for text, want in OWN:
        got = sorted(signature(op)[:3] for op in learned.extract(text))
        if got != sorted(want):
            misread.append((text, want, got))
    share = 1 - len(misread) / len(OWN)
    assert share >= MIN_OWN_EXACT, misread


def test_the_rules_own_labelled_set(learned):
    score = score_extraction(learned.extract, labelled_messages())
    assert score.f1 >= MIN_LABELLED_F1, (score.precision, score.recall, score.errors[:10])


def test_an_empty_or_odd_message_reads_as_nothing(learned):
    for text in ("", "   ", "?!", "🙂"):
        assert learned.extract(text) == []

"""Labels laid back onto words as tags (align.py): what the tagger learns from the training
writers is what the decoder reads as their gold Request."""

from __future__ import annotations

import msgspec

from agents.understanding.align import align
from agents.understanding.decode import decode
from agents.understanding.evaluate import same_request
from agents.understanding.generator import generate
from agents.understanding.people import training_people
from bus.request_messages import Request

MIN_GENERATED_ALIGNED = 0.99  # measured 0.9967 on 3,000 train-family messages
MIN_PEOPLE_ALIGNED = 0.9  # measured 1,302 of 1,354 (0.9616) training writers' lines


def test_generated_labels_align_to_tags_that_decode_to_them() -> None:
    examples = generate(600, seed=11, split="train")
    aligned = 0
    for e in examples:
        tags = align(e.text, e.request)
        if tags is None:
            continue
        aligned += 1
        kind = e.request.question.kind if e.request.question else None
        assert same_request(decode(e.words, tags, e.request.intent, kind, e.text), e.request)
    assert aligned / len(examples) >= MIN_GENERATED_ALIGNED


def test_most_training_writers_lines_align() -> None:
    lines = training_people()
    aligned = [e for e in lines if align(e.text, e.request, follows_turn=bool(e.context))]
    assert len(aligned) / len(lines) >= MIN_PEOPLE_ALIGNED


def test_the_same_words_twice_are_two_spans_and_punctuation_is_skipped() -> None:
    """ "red on red": the target's said is found after the subject's, not on top of it."""
    text = "red, on red!"
    request = msgspec.json.decode(
        b'{"text": "red, on red!", "intent": "instruction", "actions": [{"verb": "stack", '
        b'"said": "red on red", "subject": {"said": "red", "color": "red"}, '
        b'"target": {"object": {"said": "red", "color": "red"}}}]}',
        type=Request,
    )
    assert align(text, request) == ["B-SUBJ", "O", "O", "B-DEST", "O"]


def test_a_label_no_tags_can_say_is_not_aligned() -> None:
    """A colour the words do not name ("read" for red, as dictated) decodes to no colour."""
    text = "pick up the read block"
    request = msgspec.json.decode(
        b'{"text": "pick up the read block", "intent": "instruction", "actions": [{"verb": '
        b'"pick", "said": "pick up the read block", "subject": {"said": "the read block", '
        b'"color": "red", "shape": "block"}}]}',
        type=Request,
    )
    assert align(text, request) is None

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


def _instruction(text: str, actions: str) -> Request:
    """A labelled instruction, its actions written as JSON."""
    document = f'{{"text": "{text}", "intent": "instruction", "actions": {actions}}}'
    return msgspec.json.decode(document.encode(), type=Request)


def test_the_same_words_twice_are_two_spans_and_punctuation_is_skipped() -> None:
    """ "red on red": the target's said is found after the subject's, not on top of it."""
    request = _instruction(
        "red, on red!",
        '[{"verb": "stack", "said": "red on red", "subject": {"said": "red", "color": "red"}, '
        '"target": {"object": {"said": "red", "color": "red"}}}]',
    )
    assert align(request.text, request) == ["B-SUBJ", "O", "O", "B-DEST", "O"]


def test_a_label_no_tags_can_say_is_not_aligned() -> None:
    """A colour the words do not name ("read" for red, as dictated) decodes to no colour."""
    request = _instruction(
        "pick up the read block",
        '[{"verb": "pick", "said": "pick up the read block", "subject": {"said": '
        '"the read block", "color": "red", "shape": "block"}}]',
    )
    assert align(request.text, request) is None

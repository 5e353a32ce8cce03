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

MIN_GENERATED_ALIGNED = 0.99  # measured 0.997 (2,991) on 3,000 train-family messages
MIN_PEOPLE_ALIGNED = 0.9  # measured 2,013 of 2,092 (0.9622) training writers' lines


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


def test_a_follow_up_opener_is_not_tagged_as_the_verb_it_takes_from_the_turn_before() -> None:
    """ "same with the grey bar" after a push: the verb is the turn before's, as the
    generator's follow-up families leave it; no word of the message says "push"."""
    request = _instruction(
        "same with the grey bar",
        '[{"verb": "push", "said": "same with the grey bar", "subject": {"said": '
        '"the grey bar", "color": "gray", "shape": "bar"}}]',
    )
    tags = align(request.text, request, follows_turn=True)
    assert tags == ["O", "O", "B-SUBJ", "I-SUBJ", "I-SUBJ"]


def test_a_verb_after_an_opener_is_tagged_where_it_is_said() -> None:
    """ "now put it in the box": "now" opens the action, "put" is its verb."""
    request = _instruction(
        "now put it in the box",
        '[{"verb": "place", "said": "now put it in the box", "subject": {"said": "it", '
        '"pronoun": "it"}, "target": {"object": {"said": "the box", "receptacle": "box"}}}]',
    )
    tags = align(request.text, request)
    assert tags == ["O", "B-V.place", "B-SUBJ", "O", "B-DEST", "I-DEST"]

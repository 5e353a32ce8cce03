"""The assistant's reader: every reading counted, every fallback to the rules counted and
marked, whatever the shipped model is sure of."""

from __future__ import annotations

from agents.understanding.evaluate import Gold, previous_verbs
from agents.understanding.reader import Reader
from agents.understanding.tags import words
from agents.understanding.understander import FALLBACK_BELOW

MESSAGES = (
    "put the red block on the blue one",
    "the thing",
    "asdkj qwe",
    "red on",
    "what do you know about me?",
    "hmm",
    "blue",
)


def test_every_reading_and_every_fallback_is_counted() -> None:
    reader = Reader()
    readings = [reader.read(text) for text in MESSAGES]
    assert reader.reads == len(MESSAGES)
    by_rules = [r for r in readings if r.by == "rules"]
    assert reader.fallbacks == len(by_rules)
    assert reader.fallback_rate == len(by_rules) / len(MESSAGES)
    for r in readings:  # the rules read exactly the messages the model was unsure of
        assert (r.by == "rules") == (r.confidence < FALLBACK_BELOW), r
    assert readings[0].by == "model" and readings[0].actions[0].verb == "stack"


def test_a_follow_up_is_scored_with_the_verb_its_context_was_read_with() -> None:
    """The offline people score reads a message's context turn as the assistant does."""
    reader = Reader()
    golds = [
        Gold("now the green one", words("now the green one"), reader.read("now the green one"),
             context="stack the red block on the blue one"),
        Gold("hello", words("hello"), reader.read("hello")),
    ]  # fmt: skip
    assert previous_verbs(golds, reader.understander.read) == ["stack", None]

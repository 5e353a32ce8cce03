"""Preference understanding with the real all-MiniLM-L6-v2: paraphrases → operations."""

from __future__ import annotations

import pytest

from bench.profile_scoring import labelled_messages, score_extraction
from profiles.understanding import Understanding

MIN_PRECISION = 0.9  # on the shipped labelled set; the bench prints the exact figures
MIN_RECALL = 0.85


@pytest.fixture(scope="module")
def understanding(model) -> Understanding:
    return Understanding(model)


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("I'm a lefty", [("add", "handedness", "handedness", {"hand": "left"})]),
        ("red stuff goes top left", [("add", "placement", "placement:color=red",
          {"subject": {"color": "red"}, "target": {"region": "top_left"}})]),
        ("actually, from now on reds go bottom right", [("supersede", "placement",
          "placement:color=red",
          {"subject": {"color": "red"}, "target": {"region": "bottom_right"}})]),
        ("forget that I like blue",
         [("remove", "favourite", "favourite:color", {"value": "blue"})]),
        ("call me Sam", [("add", "name", "name", {"name": "Sam"})]),
        ("always ask before you move anything",
         [("add", "confirmation", "confirmation", {"policy": "always"})]),
        ("crockery goes on the tray", [("add", "placement", "placement:category=dishes",
          {"subject": {"category": "dishes"}, "target": {"receptacle": "tray"}})]),
    ],
)  # fmt: skip
def test_the_issue_paraphrases(understanding, text, want):
    got = [(o.op, o.kind, o.key, o.value) for o in understanding.extract(text)]
    assert got == want


@pytest.mark.parametrize(
    "text",
    ["put the red block in the top left corner", "what colour is the apple?", "thanks!",
     "tidy up the table", "forget me", "the apple is red"],
)  # fmt: skip
def test_no_preference_no_operation(understanding, text):
    assert understanding.extract(text) == []


def test_free_text_preference_comes_from_the_model(understanding):
    (op,) = understanding.extract("I care about keeping fragile stuff away from the edge")
    assert op.kind == "free_text" and op.value["text"].startswith("I care")


def test_precision_and_recall_on_the_labelled_set(understanding):
    data = labelled_messages()
    assert len(data) >= 200
    score = score_extraction(understanding, data)
    assert score.precision >= MIN_PRECISION and score.recall >= MIN_RECALL, score.errors

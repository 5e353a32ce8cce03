"""Preference understanding with the real all-MiniLM-L6-v2: paraphrases → operations with
typed values, one of every kind and constraint rule."""

from __future__ import annotations

import pytest

from bus.preference_values import (
    Careful,
    Confirmation,
    Constraint,
    Favourite,
    FreeText,
    Handedness,
    KeepClear,
    MaxHeight,
    Name,
    NoStackOn,
    NoTouch,
    Placement,
    Style,
    Subject,
    Target,
)
from profiles.extraction_sets import (
    HELDOUT_WRITERS,
    heldout_messages,
    labelled_messages,
    score_extraction,
)
from profiles.understanding import PROTOTYPES, Understanding

MIN_PRECISION = 0.9  # on the shipped labelled set; the bench prints the exact figures
MIN_RECALL = 0.85


@pytest.fixture(scope="module")
def understanding(model) -> Understanding:
    return Understanding(model, learned=None)  # the rules: the learned one has its own tests


def _goes(target: Target, **subject: str) -> Placement:
    return Placement(subject=Subject(**subject), target=target)


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("I'm a lefty", [("add", "handedness", "handedness", Handedness(hand="left"))]),
        ("red stuff goes top left", [("add", "placement", "placement:color=red",
          _goes(Target(region="top_left"), color="red"))]),
        ("actually, from now on reds go bottom right", [("supersede", "placement",
          "placement:color=red", _goes(Target(region="bottom_right"), color="red"))]),
        ("forget that I like blue", [("remove", "favourite", "favourite:color",
          Favourite(attribute="color", value="blue"))]),
        ("forget where red stuff goes", [("remove", "placement", "placement:color=red", None)]),
        ("call me Sam", [("add", "name", "name", Name(name="Sam"))]),
        ("always ask before you move anything",
         [("add", "confirmation", "confirmation", Confirmation(policy="always"))]),
        ("crockery goes on the tray", [("add", "placement", "placement:category=dishes",
          _goes(Target(receptacle="tray"), category="dishes"))]),
        ("blue cylinders go in the bin", [("add", "placement",
          "placement:color=blue,shape=cylinder",
          _goes(Target(receptacle="bin"), color="blue", shape="cylinder"))]),
        ("I like cylinders", [("add", "favourite", "favourite:shape",
          Favourite(attribute="shape", value="cylinder"))]),
        ("don't stack more than three blocks high", [("add", "constraint",
          "constraint:max_height", Constraint(rule=MaxHeight(levels=3)))]),
        ("keep the center clear", [("add", "constraint", "constraint:keep_clear:center",
          Constraint(rule=KeepClear(region="center")))]),
        ("don't touch the red block", [("add", "constraint", "constraint:no_touch:red block",
          Constraint(rule=NoTouch(object="red block")))]),
        ("be careful with the glass bowl", [("add", "constraint", "constraint:careful:bowl",
          Constraint(rule=Careful(object="bowl")))]),
        ("don't put anything on the red cube", [("add", "constraint",
          "constraint:no_stack_on:red cube", Constraint(rule=NoStackOn(object="red cube")))]),
        ("please be more formal", [("add", "style", "style:tone", Style(tone="formal"))]),
        ("keep your answers short",
         [("add", "style", "style:verbosity", Style(verbosity="brief"))]),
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
    assert isinstance(op.value, FreeText) and op.value.text.startswith("I care")


@pytest.mark.parametrize(
    "text",
    ["green things never go in the middle", "red things don't go top left",
     "blue stuff shouldn't go on the right", "cylinders no longer go in the bin"],
)  # fmt: skip
def test_where_things_must_not_go_is_never_stored_as_where_they_go(understanding, text):
    """There is no "not there" placement rule: the words are kept, never their opposite."""
    ops = understanding.extract(text)
    assert not any(isinstance(op.value, Placement) and op.op != "remove" for op in ops), ops


def test_precision_and_recall_on_the_labelled_set(understanding):
    data = labelled_messages()
    assert len(data) >= 200
    score = score_extraction(understanding.extract, data)
    assert score.precision >= MIN_PRECISION and score.recall >= MIN_RECALL, score.errors


def test_the_held_out_set_is_split_by_writer_and_kept_from_the_prototypes():
    """Eight writers of different habits, dev and test disjoint by writer, every label a
    valid operation, and no sentence the model's prototypes were built from in test."""
    dev, test = heldout_messages("dev"), heldout_messages("test")
    assert len(dev) >= 150 and len(test) >= 150
    assert not {m.writer for m in dev} & {m.writer for m in test}
    assert {m.writer for m in dev} == set(HELDOUT_WRITERS["dev"])
    prototypes = {t.lower().strip() for texts in PROTOTYPES.values() for t in texts}
    assert [m.text for m in test if m.text.lower().strip() in prototypes] == []
    assert sum(not m.ops for m in test) >= 30  # messages that state no preference


@pytest.mark.parametrize(
    ("text", "key", "value"),
    [
        ("I'm not right-handed, I'm a lefty", "handedness", Handedness(hand="left")),
        ("i am not a lefty", "handedness", Handedness(hand="right")),
        ("never put anything on top of the plate", "constraint:no_stack_on:plate",
         Constraint(rule=NoStackOn(object="plate"))),
        ("don't put anything on top of the red cube", "constraint:no_stack_on:red cube",
         Constraint(rule=NoStackOn(object="red cube"))),
        ("keep the top clear", "constraint:keep_clear:top",
         Constraint(rule=KeepClear(region="top"))),
        ("fruit in teh bowl please, always", "placement:category=fruit",
         Placement(subject=Subject(category="fruit"), target=Target(receptacle="bowl"))),
        ("red things go in the blue bin", "placement:color=red",
         Placement(subject=Subject(color="red"), target=Target(receptacle="blue bin"))),
    ],
)  # fmt: skip
def test_negated_hands_on_top_of_and_receptacle_names(understanding, text, key, value):
    """A negated hand beside the other one means the other; "on top of X" is X, not the
    table's top; a receptacle keeps its colour and no other word said before it."""
    assert [(o.key, o.value) for o in understanding.extract(text)] == [(key, value)]

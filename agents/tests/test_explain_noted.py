"""What the assistant says it remembered is read from the typed value, so a misreading
shows in the reply instead of hiding behind the person's own words."""

from __future__ import annotations

from agents.explain import noted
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
    Style,
    kind_of,
)
from bus.profile_messages import Operation

SAID = "whatever the person said"


def _op(value, op: str = "add") -> Operation:
    return Operation(op=op, kind=kind_of(value), key="k", value=value, words=SAID)


def test_each_kind_is_said_from_its_value_not_the_words():
    cases = [
        (Constraint(rule=Careful(object="porcelain cup")), "be careful with the porcelain cup"),
        (Constraint(rule=NoTouch(object="phone")), "never touch the phone"),
        (Constraint(rule=NoStackOn(object="plate")), "never put anything on the plate"),
        (Constraint(rule=MaxHeight(levels=3)), "never stack more than 3 high"),
        (Constraint(rule=KeepClear(region="top_left")), "keep the top left clear"),
        (Favourite(attribute="color", value="purple"), "your favourite color is purple"),
        (Favourite(object="teddy bear"), "your favourite is the teddy bear"),
        (Name(name="Pat"), "I'll call you Pat"),
        (Handedness(hand="left"), "you're left-handed"),
        (Confirmation(policy="never"), "go ahead without asking"),
        (Style(verbosity="brief"), "brief answers"),
    ]
    for value, text in cases:
        assert noted([_op(value)]) == f"Got it: {text}. I'll remember that.", value


def test_free_text_and_removals_keep_the_words():
    assert SAID in noted([_op(FreeText(text=SAID))])
    removal = Operation(op="remove", kind="name", key="name", words=SAID)
    assert noted([removal]) == f"Got it: I'll forget that {SAID}."

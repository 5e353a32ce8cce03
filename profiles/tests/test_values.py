"""Typed preference values on the wire: each kind decodes to its class, keeps the keys it
had before it was typed (plus its "kind"), and a value that does not fit is refused with
the field and the value named."""

from __future__ import annotations

import msgspec
import pytest

from bus.preference_values import (
    Constraint,
    Favourite,
    FreeText,
    KeepClear,
    MaxHeight,
    Name,
    Placement,
    PreferenceValue,
    Style,
    Subject,
    Target,
    from_legacy,
)
from bus.profile_messages import Operation, Preference
from bus.schema import DecodeFailure, decode, encode


def _pref(kind: str, value: PreferenceValue) -> Preference:
    return Preference(id=1, kind=kind, key=kind, value=value, words="w", source="stated",
                      confidence=1.0, valid_from=0.0)  # fmt: skip


def test_a_value_keeps_its_old_keys_and_gains_its_kind():
    red = Placement(subject=Subject(color="red"), target=Target(region="top_left"))
    assert msgspec.to_builtins(red) == {
        "kind": "placement", "subject": {"color": "red"}, "target": {"region": "top_left"},
    }  # fmt: skip
    assert msgspec.to_builtins(Favourite(attribute="color", value="blue")) == {
        "kind": "favourite", "attribute": "color", "value": "blue",
    }  # fmt: skip
    assert msgspec.to_builtins(Constraint(rule=MaxHeight(levels=2))) == {
        "kind": "constraint", "rule": {"type": "max_height", "levels": 2},
    }  # fmt: skip


def test_a_preference_decodes_to_its_value_class():
    for kind, value in [
        ("placement", Placement(subject=Subject(object="apple"), target=Target(receptacle="bowl"))),
        ("constraint", Constraint(rule=KeepClear(region="center"))),
        ("style", Style(tone="casual")),
        ("free_text", FreeText(text="I like it tidy")),
    ]:
        back = decode(encode(_pref(kind, value)), Preference)
        assert back.value == value and type(back.value) is type(value)


def test_kind_and_value_must_agree():
    with pytest.raises(ValueError, match="preference kind 'name' does not match its value's "
                                         "kind 'free_text'"):  # fmt: skip
        _pref("name", FreeText(text="Sam"))
    payload = encode(_pref("name", Name(name="Sam"))).replace(
        b'"kind":"name"', b'"kind":"style"', 1
    )
    with pytest.raises(DecodeFailure, match="does not match its value's kind 'name'"):
        decode(payload, Preference)
    with pytest.raises(ValueError, match="bad add operation for 'name': it needs a value"):
        Operation(op="add", kind="name", key="name")


@pytest.mark.parametrize(
    ("json", "field", "reason"),
    [
        (b'{"kind":"placement","subject":{},"target":{"region":"top_left"}}', "$.value.subject",
         "names no object, color, shape or category"),
        (b'{"kind":"placement","subject":{"color":"red"},"target":{"region":"moon"}}',
         "$.value.target", "bad region 'moon'"),
        (b'{"kind":"placement","subject":{"color":"red"},"target":{"region":"top","receptacle":'
         b'"bin"}}', "$.value.target", "name exactly one"),
        (b'{"kind":"favourite","attribute":"color"}', "$.value", "either an attribute"),
        (b'{"kind":"constraint","rule":{"type":"max_height","levels":0}}', "$.value.rule",
         "bad max_height levels 0"),
        (b'{"kind":"constraint","rule":{"type":"fly"}}', "$.value.rule.type",
         "Invalid value 'fly'"),
        (b'{"kind":"handedness","hand":"both"}', "$.value.hand", "Invalid enum value 'both'"),
    ],
)  # fmt: skip
def test_a_value_that_does_not_fit_is_refused_naming_the_field(json, field, reason):
    payload = b'{"op":"add","kind":"placement","key":"k","value":' + json + b"}"
    with pytest.raises(DecodeFailure) as caught:
        decode(payload, Operation)
    assert caught.value.field == field and reason in str(caught.value)


def test_legacy_values_are_typed():
    assert from_legacy("constraint", {"type": "keep_clear", "region": "center"}) == Constraint(
        rule=KeepClear(region="center")
    )
    assert from_legacy("style", {"verbosity": "brief"}) == Style(verbosity="brief")
    with pytest.raises(ValueError, match=r"cannot type the placement value \{'subject': "):
        from_legacy("placement", {"subject": {"color": "red"}})  # no target

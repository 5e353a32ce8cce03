"""Typed preference values: one msgspec struct per preference kind, tagged by that kind.

A preference's value says what it is about in the words of its kind: a placement has a
subject and a target, a constraint one of a few rules, and so on. The kind travels as the
``"kind"`` field of the value's JSON (``{"kind": "handedness", "hand": "left"}``), so
``msgspec`` decodes a :data:`PreferenceValue` to the right class; every other key is the one
the value had before it was typed. Values are frozen: two values are equal when they say
the same thing, which is how the store tells "said again" from "changed".

:func:`from_legacy` reads a value written before the values were typed (store schema 2,
export format 1): the same keys, no ``"kind"``, and a constraint's fields beside its type.
"""

from __future__ import annotations

from typing import Any, Literal

import msgspec

from bus import vocab

MAX_VALUE_BYTES = 16 * 1024  # a value's JSON (free text, the largest, holds a 4,000-char message)


class _Part(
    msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True, frozen=True, kw_only=True
):
    """A piece of a value; unset optional fields are left out of the JSON (msgspec turns a
    ValueError of ``__post_init__`` into a decoding error with the field's path)."""


def _check_region(region: str) -> None:
    if region not in vocab.REGIONS:
        raise ValueError(f"bad region {region!r}: use one of {', '.join(vocab.REGIONS)}")


# --- placement ------------------------------------------------------------------------------


class Subject(_Part):
    """What a placement rule is about: an object by name, or things of a colour, shape or
    category (colour and shape together: "blue cylinders")."""

    object: str | None = None
    color: str | None = None
    shape: str | None = None
    category: str | None = None

    def __post_init__(self) -> None:
        if not self.fields():
            raise ValueError("bad placement subject: names no object, color, shape or category")

    def fields(self) -> dict[str, str]:
        """The fields that are set, in a fixed order (object, color, shape, category)."""
        named = {"object": self.object, "color": self.color, "shape": self.shape,
                 "category": self.category}  # fmt: skip
        return {name: value for name, value in named.items() if value is not None}


class Target(_Part):
    """Where a placement rule puts things: a table region or a receptacle, exactly one."""

    region: str | None = None
    receptacle: str | None = None

    def __post_init__(self) -> None:
        if (self.region is None) == (self.receptacle is None):
            raise ValueError(
                f"bad placement target (region {self.region!r}, receptacle "
                f"{self.receptacle!r}): name exactly one"
            )
        if self.region is not None:
            _check_region(self.region)

    def place(self) -> str:
        """The target as a name: "top_left" or "bowl"."""
        return self.region if self.region is not None else str(self.receptacle)


# --- constraint rules -----------------------------------------------------------------------


class _Rule(_Part, tag_field="type"):
    """One constraint rule; its ``type`` names which."""


class NoTouch(_Rule, tag="no_touch"):
    object: str


class Careful(_Rule, tag="careful"):
    object: str


class NoStackOn(_Rule, tag="no_stack_on"):
    object: str


class MaxHeight(_Rule, tag="max_height"):
    levels: int

    def __post_init__(self) -> None:
        if self.levels < 1:
            raise ValueError(f"bad max_height levels {self.levels}: at least 1")


class KeepClear(_Rule, tag="keep_clear"):
    region: str

    def __post_init__(self) -> None:
        _check_region(self.region)


ConstraintRule = NoTouch | Careful | NoStackOn | MaxHeight | KeepClear


# --- the values, one per kind ---------------------------------------------------------------


class _Value(_Part, tag_field="kind"):
    """A preference value; its ``kind`` tag is the preference's kind."""


class Placement(_Value, tag="placement"):
    subject: Subject
    target: Target


class Favourite(_Value, tag="favourite"):
    """A favourite colour or shape (``attribute`` + ``value``), or a favourite object."""

    attribute: Literal["color", "shape"] | None = None
    value: str | None = None
    object: str | None = None

    def __post_init__(self) -> None:
        by_attribute = None not in (self.attribute, self.value) and self.object is None
        by_object = self.object is not None and (self.attribute, self.value) == (None, None)
        if not (by_attribute or by_object):
            raise ValueError(
                f"bad favourite (attribute {self.attribute!r}, value {self.value!r}, object "
                f"{self.object!r}): either an attribute with its value, or an object"
            )


class Constraint(_Value, tag="constraint"):
    rule: ConstraintRule


class Handedness(_Value, tag="handedness"):
    hand: Literal["left", "right"]


class Style(_Value, tag="style"):
    """How the assistant talks: its verbosity or its tone, one per preference."""

    verbosity: Literal["brief", "detailed"] | None = None
    tone: Literal["formal", "casual"] | None = None

    def __post_init__(self) -> None:
        if (self.verbosity is None) == (self.tone is None):
            raise ValueError(
                f"bad style (verbosity {self.verbosity!r}, tone {self.tone!r}): set exactly one"
            )


class Name(_Value, tag="name"):
    name: str

    def __post_init__(self) -> None:
        if not self.name.strip():
            raise ValueError("bad name '': empty")


class Confirmation(_Value, tag="confirmation"):
    policy: Literal["always", "never"]


class FreeText(_Value, tag="free_text"):
    text: str


PreferenceValue = (
    Placement | Favourite | Constraint | Handedness | Style | Name | Confirmation | FreeText
)
VALUE_TYPES: tuple[type[_Value], ...] = PreferenceValue.__args__  # type: ignore[attr-defined]
KIND_OF: dict[type, str] = {t: t.__struct_config__.tag for t in VALUE_TYPES}


def kind_of(value: PreferenceValue) -> str:
    """The preference kind a value belongs to (its tag): "placement", "favourite", ..."""
    kind = KIND_OF.get(type(value))
    if kind is None:
        raise TypeError(f"bad preference value {value!r}: not a bus.preference_values class")
    return kind


def check_kind(kind: str, value: PreferenceValue | None) -> None:
    """Raise when a preference's kind and its value's kind differ (naming both), or when the
    value is larger than any preference needs (MAX_VALUE_BYTES of JSON)."""
    if value is None:
        return
    if kind_of(value) != kind:
        raise ValueError(
            f"preference kind {kind!r} does not match its value's kind {kind_of(value)!r}"
        )
    if (size := len(msgspec.json.encode(value))) > MAX_VALUE_BYTES:
        raise ValueError(f"bad {kind} value: {size} bytes of JSON, at most {MAX_VALUE_BYTES}")


def from_legacy(kind: str, old: dict[str, Any]) -> PreferenceValue:
    """A value written before values were typed (no ``"kind"``; a constraint's ``type`` and
    fields at the top) as its typed class; raises ValueError naming the kind and the value."""
    document: dict[str, Any] = dict(old)
    if kind == "constraint":
        document = {"rule": document}
    try:
        return msgspec.convert({**document, "kind": kind}, PreferenceValue)
    except msgspec.ValidationError as error:
        raise ValueError(f"cannot type the {kind} value {old!r}: {error}") from None

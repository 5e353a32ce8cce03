"""A labelled message's class and tags: what the learned extraction learns from a person's
message whose label is its operations (profiles/data/extraction_train.jsonl).

The heads learn one class ("add:placement", "none", …) and BIO value spans per message;
the people's labels are operations. ``align`` names the class the first operation is, and
finds for each span its class needs the shortest run of words that
:func:`profiles.extraction_model.decode` reads as the labelled value, keeping the whole
reading only when it decodes to the labelled operation (its ``signature``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from bus.preference_values import Careful, KeepClear, MaxHeight, NoStackOn, NoTouch
from bus.profile_messages import Operation
from profiles.extraction_model import _read, decode, placement_key
from profiles.statements import CLASSES, OUTSIDE, words
from profiles.understanding import signature

MAX_SPAN_WORDS = 6  # a value's span: "the big blue cylinders", "the top left corner"
_RULE_SLOTS = {NoTouch: "no_touch", Careful: "careful", NoStackOn: "no_stack_on",
               MaxHeight: "max_height", KeepClear: "keep_clear"}  # fmt: skip
_FIXED_SLOTS = {
    ("handedness", "left"): "hand_left",
    ("handedness", "right"): "hand_right",
    ("confirmation", "always"): "confirm_always",
    ("confirmation", "never"): "confirm_never",
}
_SPAN_ROLES = {  # the spans each slot's value is read from, in the order they are searched
    "placement": ("SUBJ", "TGT"),
    "no_touch": ("OBJ",),
    "careful": ("OBJ",),
    "no_stack_on": ("OBJ",),
    "keep_clear": ("REG",),
    "max_height": ("NUM",),
    "favourite": ("VAL",),
    "name": ("NAME",),
}


@dataclass(frozen=True)
class Aligned:
    label: str  # one of statements.CLASSES
    tags: list[str] | None  # None: the class is known, no spans decode to the value


def slot_of(op: Operation) -> str | None:
    """The class's slot for ``op`` ("placement", "hand_left", "verbosity", …)."""
    value = op.value
    if op.kind == "constraint":
        if value is not None:
            return _RULE_SLOTS.get(type(value.rule))
        return op.key.split(":")[1] if op.key.count(":") >= 1 else None
    if op.kind in ("handedness", "confirmation") and value is not None:
        said = value.hand if op.kind == "handedness" else value.policy
        return _FIXED_SLOTS[(op.kind, said)]
    if op.kind == "style":
        if value is None:
            return op.key.partition(":")[2] or None
        return value.verbosity or value.tone
    return op.kind


def class_of(ops: list[Operation]) -> str | None:
    """The class the heads should read for a message labelled ``ops`` (its first)."""
    if not ops:
        return "none"
    slot = slot_of(ops[0])
    label = f"{ops[0].op}:{slot}"
    return label if label in CLASSES else None


def _mark(tags: list[str], role: str, start: int, end: int) -> list[str]:
    out = list(tags)
    for i in range(start, end):
        out[i] = f"{'B' if i == start else 'I'}-{role}"
    return out


def align(
    text: str, ops: list[Operation], subject_of: Callable, known: Callable[[str], bool]
) -> Aligned | None:
    """The class and tags for ``text`` labelled ``ops``, or None where no class holds it."""
    label = class_of(ops)
    if label is None:
        return None
    ws = words(text)
    blank = [OUTSIDE] * len(ws)
    if label == "none" or label == "add:free_text":
        return Aligned(label, blank)
    want = signature(ops[0])

    def reads(tags: list[str]) -> bool:
        got = decode(ws, label, tags, text.strip(), subject_of, known)
        return bool(got) and signature(got[0]) == want

    if reads(blank):  # a fixed value or a remove by key: no span needed
        return Aligned(label, blank)
    op, _, slot = label.partition(":")
    roles = _SPAN_ROLES.get(slot, ())[: 1 if op == "remove" else None]

    def subject_reads(said: str) -> bool:  # a placement's subject, before its target
        subject = _read(subject_of, said, known)
        return subject is not None and placement_key(subject) == ops[0].key

    tags = blank
    for k, role in enumerate(roles):
        last = k == len(roles) - 1
        found = None
        for width in range(1, MAX_SPAN_WORDS + 1):
            for start in range(0, len(ws) - width + 1):
                if any(t != OUTSIDE for t in tags[start : start + width]):
                    continue
                trial = _mark(tags, role, start, start + width)
                said = " ".join(ws[start : start + width])
                if reads(trial) if last else subject_reads(said):
                    found = trial
                    break
            if found:
                break
        if found is None:
            return Aligned(label, None)
        tags = found
    return Aligned(label, tags) if reads(tags) else Aligned(label, None)

"""Prompt wording, PaLM-E style. Training templates and held-out paraphrases never overlap.

Objects are named by entity tokens (``<obj_3>``) introduced by a prefix
``Obj 1 is <obj_1>. Obj 2 is <obj_2>. …``; the colour split names them by colour instead.
"""

from __future__ import annotations

import random
import string
from collections.abc import Iterator
from contextlib import contextmanager

from bus.sim_messages import Observation
from tasks.base import Split

DONE = "done"  # the step that ends a plan

# {slots} are filled by the family: e for an entity or colour reference, c for a colour, ...
TEMPLATES: dict[str, dict[str, tuple[str, ...]]] = {
    "q1": {
        "train": ("What colour is {e}?", "What is the colour of {e}?"),
        "paraphrase": ("Which colour does {e} have?", "Tell me the colour of {e}."),
    },
    "q2": {
        "train": ("Is the {c} object left, right, or center of the table?",),
        "paraphrase": (
            "Is the {c} object on the left, on the right or in the middle of the table?",
        ),
    },
    "q3": {
        "train": ("Is the {a} object {rel} the {b} object?",),
        "paraphrase": ("Would you say the {a} object is {rel} the {b} object?",),
    },
    "q4": {
        "train": ("Is it possible to first {steps}?",),
        "paraphrase": ("Can you first {steps}?",),
    },
    "p1": {
        "train": ("How to grasp {e}?", "Grasp {e}."),
        "paraphrase": ("Pick up {e} and hold it.", "Could you get hold of {e}?"),
    },
    "p2": {
        "train": ("How to stack {a} on top of {b}?", "Stack {a} on {b}."),
        "paraphrase": ("Put {a} onto {b} and leave it there.", "Place {a} so it sits on {b}."),
    },
    "p3": {  # p2 onto a block that already stands on another: a tower grows
        "train": ("How to stack {a} on top of {b}?", "Stack {a} on {b}."),
        "paraphrase": ("Put {a} onto {b} and leave it there.", "Place {a} so it sits on {b}."),
    },
    "l1": {
        "train": ("Put {e} in the {place}.", "Move {e} to the {place}."),
        "paraphrase": ("Bring {e} over to the {place}.", "I want {e} in the {place}."),
    },
    "l2": {  # a table point, as the assistant computes one for "left of the cube", an undo
        "train": ("Put {e} at {point}.", "Move {e} to {point}."),
        "paraphrase": ("Set {e} down at {point}.", "Bring {e} over to the point {point}."),
    },
    "t1": {
        "train": (
            "There is a block that is closest to the {corner} corner. Push that block to the "
            "other block of the same colour.",
        ),
        "paraphrase": (
            "Find the block nearest the {corner} corner and slide it next to the other block "
            "that has its colour.",
        ),
    },
    "t2": {
        "train": (
            "How to sort the blocks by colours into corners?",
            "Sort the blocks by colour into corners.",
        ),
        "paraphrase": ("Group the blocks in the corners, one colour per corner.",),
    },
    "t3": {
        "train": (
            "Push all the blocks on the {side} side together, without bringing over any of the "
            "blocks on the {other} side.",
        ),
        "paraphrase": (
            "Gather the blocks on the {side} half into one group and leave the {other} half alone.",
        ),
    },
    "af": {
        "train": ("Is it possible to pick {e} here?",),
        "paraphrase": ("Can {e} be picked up right now?",),
    },
    "fd": {
        "train": ("Was pick {e} successful?",),
        "paraphrase": ("Did picking up {e} work?",),
    },
    "ty": {
        "train": ("Tidy up the table: {rules}.", "Please tidy up: {rules}."),
        "paraphrase": ("Clean up the table so that {rules}.",),
    },
}

CONSTRAINT_CLAUSES: dict[str, dict[str, tuple[str, ...]]] = {
    "c1": {
        "train": ("without touching the {c} block",),
        "paraphrase": ("but leave the {c} block alone",),
    },
    "c2": {
        "train": ("and never stack more than two high",),
        "paraphrase": ("and keep every stack at most two blocks tall",),
    },
    "c3": {
        "train": ("and keep the centre of the table clear",),
        "paraphrase": ("and leave nothing in the middle of the table",),
    },
}


def template_set(split: Split) -> str:
    return "paraphrase" if split == "paraphrase" else "train"


def pick_template(task_id: str, split: Split, rng: random.Random) -> str:
    """The split's template for ``task_id``, or, inside ``custom_wording``, one of the
    person's templates. The split's own draw is made either way, so a custom wording runs on
    exactly the episodes (scenes, targets) the split's wording runs on."""
    own = rng.choice(TEMPLATES[task_id][template_set(split)])
    custom = _custom.get(task_id)
    if not custom:
        return own
    return random.Random(hash(rng.getstate())).choice(custom)  # reads rng, draws nothing


# The wording `tabletalk eval --templates` measures: set only inside custom_wording, read by
# pick_template (the eval's worker threads share it, so it is the process's, not a context's).
_custom: dict[str, tuple[str, ...]] = {}


class WordingError(ValueError):
    """A templates file that cannot be measured: the message names the family and template."""


def template_slots(template: str) -> frozenset[str]:
    """The ``{slot}`` names a template fills (raises WordingError on a malformed one)."""
    try:
        return frozenset(name for _, name, _, _ in string.Formatter().parse(template) if name)
    except ValueError as error:
        raise WordingError(f"bad template {template!r}: {error}") from None


def family_slots(task_id: str) -> frozenset[str]:
    """The slots every template of ``task_id`` fills, the family's own train wording's."""
    return frozenset().union(*(template_slots(t) for t in TEMPLATES[task_id]["train"]))


def parse_wording(raw: object) -> dict[str, tuple[str, ...]]:
    """``{family: [template, ...]}`` checked: known families, non-empty lists of strings,
    each template filling exactly its family's slots (so every episode can be worded)."""
    if not isinstance(raw, dict) or not raw:
        raise WordingError(
            f'templates must be a non-empty object {{"family": ["template", ...]}}, not '
            f"{type(raw).__name__}"
        )
    out: dict[str, tuple[str, ...]] = {}
    for family, templates in raw.items():
        if family not in TEMPLATES:
            raise WordingError(f"unknown family {family!r}: one of {', '.join(TEMPLATES)}")
        if not isinstance(templates, list) or not templates:
            raise WordingError(f"family {family!r}: give a non-empty list of templates")
        want = family_slots(family)
        for template in templates:
            if not isinstance(template, str) or not template.strip():
                raise WordingError(f"family {family!r}: bad template {template!r}")
            have = template_slots(template)
            if have != want:
                raise WordingError(
                    f"family {family!r} template {template!r} fills {sorted(have)}; the "
                    f"family's slots are {sorted(want)}"
                )
        out[family] = tuple(templates)
    return out


@contextmanager
def custom_wording(templates: dict[str, tuple[str, ...]]) -> Iterator[None]:
    """Inside: pick_template words ``templates``' families with them."""
    if _custom:
        raise RuntimeError("custom_wording is already in use in this process")
    _custom.update(templates)
    try:
        yield
    finally:
        _custom.clear()


def pick_clause(constraint_id: str, split: Split, rng: random.Random) -> str:
    return rng.choice(CONSTRAINT_CLAUSES[constraint_id][template_set(split)])


def entity_prefix(obs: Observation) -> str:
    """``Obj 1 is <obj_1>. Obj 2 is <obj_2>. …`` for every object in the observation."""
    return " ".join(f"Obj {o.id} is {o.entity}." for o in sorted(obs.objects, key=lambda o: o.id))


def full_prompt(obs: Observation, question: str) -> str:
    return f"{entity_prefix(obs)} {question}"


def failure_question(step: str) -> str:
    """The failure-detection question about a step just run, in the fd family's wording."""
    return f"Was {step} successful?"


def planning_prompt(instruction: str, steps_so_far: list[str]) -> str:
    """PaLM-E's planning-loop format; the observation goes where ``<observation>`` stands."""
    done = ", ".join(steps_so_far) if steps_so_far else "nothing yet"
    return f"Human: {instruction} Robot: {done}. I see <observation>."


def point_text(point: list[float] | tuple[float, float]) -> str:
    """``[0.12, -0.05]``: a table point as instructions and `place … at [x, y]` steps write it
    (centimetres: finer than any place tolerance)."""
    x, y = (round(float(v), 2) + 0.0 for v in point[:2])  # + 0.0: never "-0.00"
    return f"[{x:.2f}, {y:.2f}]"


def reference(obs_color: str, obj_id: int, split: Split, noun: str = "block") -> str:
    """How an instruction names an object: its entity token, or its colour in the colour split."""
    return f"the {obs_color} {noun}" if split == "color" else f"<obj_{obj_id}>"

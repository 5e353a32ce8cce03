"""The wide instruction templates: enough of them, the right slots, none a copy of the eval's
held-out paraphrases; and every family's instruction reworded keeps what it asks."""

import difflib
import random
import re
import string

import pytest

from model_host import wording
from tasks.prompts import CONSTRAINT_CLAUSES, TEMPLATES, family_slots, template_slots
from tasks.suites import all_tasks
from tasks.tests.factory import obj, observation

MIN_PER_FAMILY, MIN_PER_CLAUSE = 32, 16
NEAR_COPY = 0.85  # word-level similarity to a paraphrase at which a template is its copy
PUNCT = str.maketrans({c: " " for c in string.punctuation if c not in "{}"})


def _norm(text: str) -> str:
    return " ".join(text.lower().translate(PUNCT).split())


def _held_out() -> list[str]:
    return [t for f in TEMPLATES.values() for t in f["paraphrase"]] + [
        t for c in CONSTRAINT_CLAUSES.values() for t in c["paraphrase"]
    ]


def test_every_family_has_enough_templates_with_its_own_slots():
    wide = wording.wide()
    assert set(wide.families) == set(TEMPLATES)
    assert set(wide.clauses) == set(CONSTRAINT_CLAUSES)
    for family, templates in wide.families.items():
        assert len({_norm(t) for t in templates}) >= MIN_PER_FAMILY, family
        assert all(template_slots(t) == family_slots(family) for t in templates), family
    for clause, templates in wide.clauses.items():
        assert len({_norm(t) for t in templates}) >= MIN_PER_CLAUSE, clause
        want = {"c"} if clause == "c1" else set()
        assert all(template_slots(t) == want for t in templates), clause


def test_no_template_is_a_held_out_paraphrase_or_a_near_copy_of_one():
    held_out = [_norm(t).split() for t in _held_out()]
    wide = wording.wide()
    for templates in [*wide.families.values(), *wide.clauses.values()]:
        for template in templates:
            said = _norm(template).split()
            nearest = max(difflib.SequenceMatcher(None, said, h).ratio() for h in held_out)
            assert nearest < NEAR_COPY, template


@pytest.mark.parametrize("family", [*sorted(TEMPLATES), "c1", "c2", "c3"])
def test_a_reworded_instruction_keeps_its_slot_values(family):
    task = all_tasks()[family]
    rng = random.Random(7)
    for seed in range(5):
        episode = task.sample(random.Random(seed), 4, "train", seed)
        slots = wording.slots_of(family, episode.question)
        assert slots is not None, episode.question
        scene = observation(*(obj(i, c) for i, c in enumerate(("red", "blue", "green",
                                                              "white", "black"), 1)))  # fmt: skip
        again = wording.reword(family, episode.question, scene, rng)
        assert _norm(again) not in {_norm(t) for t in _held_out()}
        for name, value in slots.items():
            if not re.fullmatch(r"<obj_\d+>", value):
                assert value in again, (name, value, again)
        named = set(re.findall(r"<obj_\d+>", episode.question))
        assert set(re.findall(r"<obj_\d+>", again)) <= named


def test_an_entity_is_named_by_colour_only_where_its_colour_is_unique():
    scene = observation(obj(1, "red"), obj(2, "red", x=0.1), obj(3, "blue", x=-0.1))
    rng = random.Random(0)
    seen = {wording.described("Stack <obj_1> on <obj_3>.", scene, rng) for _ in range(200)}
    assert all("<obj_1>" in s for s in seen)  # two red objects: "the red block" is ambiguous
    assert any("blue" in s for s in seen) and any("<obj_3>" in s for s in seen)

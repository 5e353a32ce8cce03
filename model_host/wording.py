"""Instructions reworded for training (issue 14): one oracle episode, many ways of asking.

The oracle's episodes are worded with the train templates of tasks/prompts.py (one or two
per family). Training rewords a share of its rows: the instruction is parsed back into its
slots with the train template that wrote it, and written again with one of the family's
wide templates (data/instruction_templates.json, at least 32 per family, written apart from
the eval's paraphrase templates, which stay held out: tests/test_wording.py checks it); an
object named by its entity token may also be named by what it looks like ("the red block",
"the red cylinder", "the red one") when nothing else in the scene shares its colour. The
answer does not change, so the oracle's plan stays the target. Nothing is generated again.
"""

from __future__ import annotations

import random
import re
from functools import cache
from pathlib import Path

import msgspec

from bus.sim_messages import Observation
from model_host.augment import ENTITY_RE
from tasks.prompts import CONSTRAINT_CLAUSES, TEMPLATES

TEMPLATES_PATH = Path(__file__).resolve().parent / "data" / "instruction_templates.json"
CONSTRAINED = ("c1", "c2", "c3")  # a p2 instruction with a clause: "{base} {clause}."
STACKING = "p2"
P_DESCRIBED = 0.3  # an entity mention named by colour instead, where the colour is unique
NOT_DESCRIBED = frozenset({"q1"})  # asks the object's colour: naming it by colour answers it
SLOT_RE = re.compile(r"\{(\w+)\}")
DESCRIPTIONS = ("the {color} block", "the {color} {shape}", "the {color} one")


class WideTemplates(msgspec.Struct, forbid_unknown_fields=True):
    families: dict[str, list[str]]
    clauses: dict[str, list[str]]


@cache
def wide() -> WideTemplates:
    """The wide templates, checked against tasks/prompts.py's families."""
    loaded = msgspec.json.decode(TEMPLATES_PATH.read_bytes(), type=WideTemplates)
    unknown = sorted(set(loaded.families) - set(TEMPLATES)) + sorted(
        set(loaded.clauses) - set(CONSTRAINT_CLAUSES)
    )
    if unknown:
        raise ValueError(f"{TEMPLATES_PATH.name}: unknown families {unknown}")
    return loaded


def _pattern(template: str) -> re.Pattern[str]:
    """A template as a regex whose groups are its slots (a slot said twice must match the
    same text both times)."""
    out, seen, at = [], set(), 0
    for match in SLOT_RE.finditer(template):
        out.append(re.escape(template[at : match.start()]))
        name = match.group(1)
        out.append(f"(?P={name})" if name in seen else f"(?P<{name}>.+?)")
        seen.add(name)
        at = match.end()
    out.append(re.escape(template[at:]))
    return re.compile("".join(out) + r"\Z")


@cache
def _parsers(task: str) -> tuple[re.Pattern[str], ...]:
    """The train templates of ``task`` as regexes (a constrained family's: each stacking
    template without its final punctuation, then each clause, as tasks/planning.py words
    them)."""
    if task in CONSTRAINED:
        bases = tuple(t.rstrip(".?") for t in TEMPLATES[STACKING]["train"])
        clauses = CONSTRAINT_CLAUSES[task]["train"]
        return tuple(_pattern(f"{b} {c}.") for b in bases for c in clauses)
    return tuple(_pattern(t) for t in TEMPLATES[task]["train"])


def slots_of(task: str, instruction: str) -> dict[str, str] | None:
    """The slot values the train template that wrote ``instruction`` filled; None when no
    train template of ``task`` wrote it (then it is left as it is)."""
    for pattern in _parsers(task):
        match = pattern.match(instruction)
        if match is not None:
            return match.groupdict()
    return None


def reword(task: str, instruction: str, obs: Observation, rng: random.Random) -> str:
    """``instruction`` asked another way: a wide template of its family with the same slot
    values, entity mentions sometimes named by colour."""
    slots = slots_of(task, instruction)
    templates = wide()
    if slots is None or (task not in CONSTRAINED and task not in templates.families):
        return instruction
    if task in CONSTRAINED:
        base = rng.choice(templates.families[STACKING]).format(**slots).rstrip(".?!")
        clause = rng.choice(templates.clauses[task]).format(**slots)
        text = f"{base} {clause}."
    else:
        text = rng.choice(templates.families[task]).format(**slots)
    return text if task in NOT_DESCRIBED else described(text, obs, rng)


def described(text: str, obs: Observation, rng: random.Random) -> str:
    """Each entity mention, with probability P_DESCRIBED, named by its colour (and shape)
    where no other object in the scene has that colour."""
    objects = {o.id: o for o in obs.objects}
    colours = [o.color for o in obs.objects]

    def name(match: re.Match[str]) -> str:
        obj = objects.get(int(match.group(1)))
        if obj is None or colours.count(obj.color) != 1 or rng.random() >= P_DESCRIBED:
            return match.group(0)
        return rng.choice(DESCRIPTIONS).format(color=obj.color, shape=obj.shape)

    return ENTITY_RE.sub(name, text)

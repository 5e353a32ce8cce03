"""Synthetic tidying scenarios (TidyBot-like): household objects in rooms, receptacles, and a
person's rule that the seen examples follow and the unseen objects must be placed by.

Rules are by category ("clothes in the closet, toys in the toy box"), subcategory ("shirts
in the drawer, socks in the basket"), attribute (colour, light vs dark, material) or
function ("things for writing in the cup"). The items of every subcategory are split in two:
the ``dev`` split (for tuning) and the ``test`` split (what the bench reports) never share
an object name, and their scenarios come from different seeds. Inference never imports
this module: only the scenarios' words reach it.

The words (objects by category, rooms and their receptacles, colours, tones, materials and
functions) are data: profiles/data/tidy_vocabulary.json, read once by ``vocabulary()``.
"""

from __future__ import annotations

import functools
import random
from dataclasses import dataclass
from importlib import resources

import msgspec

from bus.profile_messages import Scenario

SPLITS = ("dev", "test")
RULE_KINDS = ("category", "subcategory", "attribute", "function")
MIN_RECEPTACLES, MAX_RECEPTACLES = 2, 5
MIN_SEEN, MAX_SEEN = 4, 10
MIN_UNSEEN, MAX_UNSEEN = 2, 8
VOCABULARY_FILE = "tidy_vocabulary.json"  # in profiles/data/, beside the labelled messages


class Room(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    categories: list[str]  # taxonomy categories found in this room
    receptacles: list[str]


class Vocabulary(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    taxonomy: dict[str, dict[str, list[str]]]  # category -> subcategory -> items
    rooms: dict[str, Room]
    color_families: dict[str, list[str]]  # colour -> its words ("navy" is blue)
    tones: dict[str, list[str]]  # "light" | "dark" -> colour words
    colorable: list[str]  # subcategories whose items read naturally with a colour in front
    materials: dict[str, list[str]]  # material -> objects made of it
    functions: dict[str, list[str]]  # what it is for -> objects


@functools.cache
def vocabulary() -> Vocabulary:
    """The shipped words (profiles/data/tidy_vocabulary.json), decoded and checked once."""
    raw = resources.files("profiles").joinpath("data", VOCABULARY_FILE).read_bytes()
    return msgspec.json.decode(raw, type=Vocabulary)


def split_items(items: list[str], split: str) -> list[str]:
    """Alternate items between the splits (dev: even positions, test: odd)."""
    if split not in SPLITS:
        raise ValueError(f"bad split {split!r} (use {', '.join(SPLITS)})")
    return items[(0 if split == "dev" else 1) :: 2]


@dataclass(frozen=True)
class LabelledScenario:
    """A scenario with its answer and the rule that made it."""

    scenario: Scenario
    answer: list[list[str]]
    rule: str  # "category", "subcategory", "attribute" or "function"
    room: str
    groups: dict[str, str]  # value of the rule -> receptacle


def _groups(rng: random.Random, rule: str, room: str, split: str) -> dict[str, list[str]]:
    """Values of the rule dimension -> candidate object names (at least two each)."""
    words = vocabulary()
    cats = words.rooms[room].categories
    if rule == "category":
        return {
            c: [i for sub in words.taxonomy[c].values() for i in split_items(sub, split)]
            for c in cats
        }
    if rule == "subcategory":
        cat = rng.choice(cats)
        return {s: split_items(items, split) for s, items in words.taxonomy[cat].items()}
    if rule == "function":
        return {f: split_items(items, split) for f, items in words.functions.items()}
    kind = rng.choice(("color", "tone", "material"))
    if kind == "material":
        return {f"material:{m}": split_items(items, split) for m, items in words.materials.items()}
    bases = [
        i
        for sub in words.colorable
        for c in words.taxonomy.values()
        for s, items in c.items()
        if s == sub
        for i in split_items(items, split)
    ]
    rng.shuffle(bases)
    bases = bases[:12]
    if kind == "tone":
        return {
            f"tone:{t}": [
                f"{split_items(tone_words, split)[j % 4]} {b}" for j, b in enumerate(bases)
            ]
            for t, tone_words in words.tones.items()
        }
    return {
        f"color:{c}": [f"{names[j % len(names)]} {b}" for j, b in enumerate(bases)]
        for c, names in words.color_families.items()
    }


def make_scenario(rng: random.Random, split: str, rule: str | None = None) -> LabelledScenario:
    """One scenario; drawn again until it has 4-10 seen examples and 2-8 unseen objects."""
    rule = rule or rng.choice(RULE_KINDS)
    while True:
        made = _draw(rng, split, rule)
        seen = made.scenario.seen_placements
        if MIN_SEEN <= len(seen) <= MAX_SEEN and len(made.answer) >= MIN_UNSEEN:
            return made


def _draw(rng: random.Random, split: str, rule: str) -> LabelledScenario:
    rooms = vocabulary().rooms
    while True:
        room = rng.choice(sorted(rooms))
        groups = {k: v for k, v in _groups(rng, rule, room, split).items() if len(v) >= 2}
        k = rng.randint(MIN_RECEPTACLES, min(MAX_RECEPTACLES, len(groups)))
        if len(groups) >= MIN_RECEPTACLES and len(rooms[room].receptacles) >= k:
            break
    values = rng.sample(sorted(groups), k)
    receptacles = rng.sample(rooms[room].receptacles, k)
    mapping = dict(zip(values, receptacles, strict=True))
    n_seen = rng.randint(max(MIN_SEEN, k), MAX_SEEN)
    n_unseen = rng.randint(MIN_UNSEEN, MAX_UNSEEN)
    pools = {v: rng.sample(groups[v], len(groups[v])) for v in values}
    seen: list[list[str]] = []
    unseen: list[list[str]] = []
    for v in values:  # every receptacle gets one seen example first
        seen.append([pools[v].pop(), mapping[v]])
    used = {o for o, _ in seen}
    order = [v for v in values for _ in range(len(pools[v]))]
    rng.shuffle(order)
    for v in order:
        if not pools[v]:
            continue
        name = pools[v].pop()
        if name in used:
            continue
        used.add(name)
        if len(seen) < n_seen and len(pools[v]) >= 1:
            seen.append([name, mapping[v]])
        elif len(unseen) < n_unseen:
            unseen.append([name, mapping[v]])
    rng.shuffle(seen)
    scenario = Scenario(
        receptacles=receptacles,
        seen_placements=seen,
        unseen_objects=[o for o, _ in unseen],
    )
    return LabelledScenario(scenario, unseen, rule, room, mapping)


def scenarios(split: str, n: int, seed: int | None = None) -> list[LabelledScenario]:
    """``n`` scenarios of ``split``, rules in turn; the seed defaults per split."""
    rng = random.Random(seed if seed is not None else (1000 if split == "dev" else 2000))
    return [make_scenario(rng, split, RULE_KINDS[i % len(RULE_KINDS)]) for i in range(n)]

"""Tidying (TidyBot style): household objects go into receptacles by a placement map."""

from __future__ import annotations

import random

from bus.sim_messages import Observation, Scene, SceneObject
from tasks import thresholds as T
from tasks.base import Episode, Rejected, Split, Task
from tasks.goals import TidyGoal
from tasks.prompts import pick_template

HOUSEHOLD: dict[str, tuple[str, ...]] = {
    "fruit": ("apple", "orange", "lemon", "banana", "plum"),
    "stationery": ("pencil", "eraser", "marker", "glue stick", "stapler", "notebook"),
    "dishes": ("bowl", "plate", "spoon"),
    "toy": ("ball", "dice"),
    "electronics": ("phone", "remote"),
}
PLURAL = {
    "fruit": "fruit",
    "stationery": "stationery",
    "dishes": "dishes",
    "toy": "toys",
    "electronics": "electronics",
}
RECEPTACLE_COLORS = ("blue", "green", "red", "gray", "brown", "white")
RECEPTACLE_SHAPES = ("bin", "tray")
N_BINS = 2  # two receptacles fit the table beside eight objects
TRAY_MAX_OBJECTS = 2  # a tray holds about one or two things: larger scenes get bins


class Tidy(Task):
    id, kind, title = "ty", "plan", "tidy"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        categories = rng.sample([c for c, names in HOUSEHOLD.items() if len(names) >= 2], N_BINS)
        colors = rng.sample(RECEPTACLE_COLORS, N_BINS)
        shapes = [rng.choice(RECEPTACLE_SHAPES) if n_objects - N_BINS <= TRAY_MAX_OBJECTS else "bin"
                  for _ in range(N_BINS)]  # fmt: skip
        receptacles = [
            SceneObject(kind="receptacle", shape=s, color=c)
            for s, c in zip(shapes, colors, strict=True)
        ]
        chosen = []  # as even a split over the receptacles as the count allows
        for i in range(max(1, n_objects - N_BINS)):  # the receptacles count as scene objects
            category = categories[i % N_BINS]
            chosen.append((category, rng.choice(HOUSEHOLD[category])))
        rng.shuffle(chosen)
        objects = [SceneObject(kind="object", name=name) for _, name in chosen]
        scene = Scene(objects=[*objects, *receptacles])
        first_bin = len(objects) + 1
        rules = {cat: first_bin + i for i, cat in enumerate(categories)}
        placement = {i + 1: rules[cat] for i, (cat, _) in enumerate(chosen)}
        rule_text = ", ".join(
            f"{PLURAL[cat]} go in the {colors[i]} {shapes[i]}" for i, cat in enumerate(categories)
        )
        question = pick_template(self.id, split, rng).format(rules=rule_text)
        budget = T.TIDY_STEP_BUDGET_PER_OBJECT * len(objects)
        return Episode(self.id, seed, split, scene, question, TidyGoal(placement, rules), budget)

    def bind(self, episode: Episode, obs: Observation) -> None:
        if episode.goal.holds(obs):
            raise Rejected("already tidy")

"""PaLM-E mobile-manipulation style yes/no questions: affordance (af) and failure detection
(fd). The truth comes from the physics: the pick is really tried."""

from __future__ import annotations

import random
from dataclasses import dataclass

from bus.sim_messages import Observation, Scene
from tasks import thresholds as T
from tasks import world_view as W
from tasks.base import Episode, Split, StepRecord, Task, random_blocks
from tasks.prompts import pick_template

YES, NO = "yes", "no"


@dataclass
class PickQuestionGoal:
    target: int
    first: int | None = None  # an object picked before (so the hand is full)


def _scene(rng: random.Random, n_objects: int) -> tuple[Scene, int, int | None]:
    """A scene where picking the target works about half of the time."""
    objects = random_blocks(rng, n_objects)
    ids = list(range(n_objects))
    target = rng.choice(ids)
    first = None
    roll = rng.random()
    if roll < 0.4 and n_objects >= 2:  # something on the target
        objects[rng.choice([i for i in ids if i != target])].on = target
    elif roll < 0.55 and n_objects >= 2:  # the hand is already full
        first = rng.choice([i for i in ids if i != target])
    return Scene(objects=objects), target + 1, (first + 1 if first is not None else None)


class PickQuestion(Task):
    """Shared sampling of the two yes/no questions about picking one object."""

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        scene, target, first = _scene(rng, n_objects)
        question = pick_template(self.id, split, rng).format(e=W.entity(target))
        goal = PickQuestionGoal(target, first)
        return Episode(self.id, seed, split, scene, question, goal, T.QA_STEP_BUDGET)


class Affordance(PickQuestion):
    id, kind, title = "af", "binary", "affordance"

    def probe_before(self, episode: Episode) -> list[str]:
        first = episode.goal.first
        return [f"pick {W.entity(first)}"] if first is not None else []

    def probe_after(self, episode: Episode) -> list[str]:
        return [f"pick {W.entity(episode.goal.target)}"]

    def expected(
        self, episode: Episode, obs: Observation, probe: list[StepRecord] | None = None
    ) -> str:
        if probe is None:
            return YES if pickable(obs, episode.goal.target) else NO
        return YES if probe and probe[-1].ok else NO


def pickable(obs: Observation, target: int) -> bool:
    return W.held(obs) is None and W.is_clear(obs, target)


class FailureDetection(PickQuestion):
    id, kind, title = "fd", "binary", "failure detection"

    def probe_before(self, episode: Episode) -> list[str]:
        g = episode.goal
        first = [f"pick {W.entity(g.first)}"] if g.first is not None else []
        return [*first, f"pick {W.entity(g.target)}"]

    def expected(
        self, episode: Episode, obs: Observation, probe: list[StepRecord] | None = None
    ) -> str:
        return YES if W.held(obs) == episode.goal.target else NO

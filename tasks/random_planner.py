"""A random planner: the floor of the table. It answers and acts uniformly at random."""

from __future__ import annotations

import random

from bus.sim_messages import Observation
from tasks import qa
from tasks import world_view as W
from tasks.base import Episode, StepRecord, Task
from tasks.prompts import DONE

REGIONS = ("top_left", "top_right", "bottom_left", "bottom_right", "center", "top", "bottom")
DONE_PROBABILITY = 0.1


class RandomPlanner:
    name = "random"

    def __init__(self, seed: int = 0) -> None:
        self.rng = random.Random(seed)

    def answer(self, task: Task, episode: Episode, obs: Observation) -> str:
        colors = sorted({o.color for o in obs.objects})
        choices = {
            "q1": colors,
            "q4": [qa.YES_POSSIBLE, qa.NOT_POSSIBLE],
            "af": ["yes", "no"],
            "fd": ["yes", "no"],
        }
        if task.id in choices:
            return self.rng.choice(choices[task.id])
        if task.id == "q2":
            color = W.by_id(obs, episode.goal.target).color
            return qa.side_answer(color, self.rng.choice(qa.SIDES))
        if task.id == "q3":
            g = episode.goal
            a, b = W.by_id(obs, g.a).color, W.by_id(obs, g.b).color
            return qa.relation_answer(a, b, g.relation, self.rng.random() < 0.5)
        raise ValueError(f"no random answers for task {task.id!r}")

    def verify(self, step: str, obs: Observation) -> None:
        return None  # no failure detection: the physics decides

    def next_step(
        self, task: Task, episode: Episode, obs: Observation, history: list[StepRecord]
    ) -> str:
        if history and self.rng.random() < DONE_PROBABILITY:
            return DONE
        ids = [o.id for o in obs.objects if o.kind != "receptacle"]
        obj = self.rng.choice(ids)
        other = self.rng.choice([o.id for o in obs.objects if o.id != obj] or [obj])
        held = W.held(obs)
        if held is not None:
            return self.rng.choice(
                [
                    f"place {W.entity(held)} on {W.entity(other)}",
                    f"place {W.entity(held)} at {self.rng.choice(REGIONS)}",
                    f"place {W.entity(held)} on the table",
                ]
            )
        return self.rng.choice(
            [f"pick {W.entity(obj)}", f"push {W.entity(obj)} to {self.rng.choice(REGIONS)}"]
        )

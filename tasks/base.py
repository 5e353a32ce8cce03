"""The shared shape of a task family (dm_control style: the task is apart from the world and
from whoever solves it).

A family samples an :class:`Episode` (a scene composition plus a goal), binds it to the first
observation after the sim has built the scene (computing answers that depend on where the
physics put things, or rejecting a degenerate draw), and judges the outcome on observed
physical state only.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import ClassVar, Literal

from bus.sim_messages import Observation, Scene, SceneObject
from tasks.goals import Constraint, Verdict, judge

Split = Literal["train", "test", "color", "paraphrase", "disturb"]
SPLITS: tuple[Split, ...] = ("train", "test", "color", "paraphrase", "disturb")
Kind = Literal["qa", "plan", "binary"]
Metric = Literal["accuracy", "success", "f1"]
METRIC_OF_KIND: dict[Kind, Metric] = {"qa": "accuracy", "plan": "success", "binary": "f1"}


class Rejected(Exception):
    """The physics produced a scene this draw cannot use (e.g. an ambiguous position)."""


@dataclass
class Episode:
    """One benchmark episode. ``goal`` is the family's own typed goal (object ids from 1)."""

    task_id: str
    seed: int
    split: Split
    scene: Scene
    question: str  # the instruction or question, with entity tokens or colour references
    goal: object  # a tasks.goals.Goal for planning families, the question's data otherwise
    step_budget: int
    answer: str = ""  # expected answer (qa/binary), set by bind()
    constraints: list[Constraint] = field(default_factory=list)
    disturb_after: int | None = None  # apply a disturbance after this many skills


@dataclass
class StepRecord:
    """One executed skill and what the physics said about it."""

    step: str
    ok: bool
    reason: str
    observation: Observation


class Task:
    """Base of every family. Subclasses set the class attributes and implement the methods."""

    id: ClassVar[str]
    kind: ClassVar[Kind]
    title: ClassVar[str]

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        raise NotImplementedError

    def bind(self, episode: Episode, obs: Observation) -> None:
        """Finish the episode from the first observation; raise Rejected for a bad draw."""

    def probe_before(self, episode: Episode) -> list[str]:
        """Skills the runner executes before asking (failure detection asks about them)."""
        return []

    def probe_after(self, episode: Episode) -> list[str]:
        """Skills the runner executes after the answer to learn the truth in the physics."""
        return []

    def expected(
        self, episode: Episode, obs: Observation, probe: list[StepRecord] | None = None
    ) -> str:
        """QA and binary families: the right answer (from the probe's physics when there is one)."""
        raise NotImplementedError

    def success(self, episode: Episode, initial: Observation, record: list[StepRecord]) -> bool:
        """Planning families: the goal on the final physical state, the constraints on every
        observation of the episode."""
        return self.verdict(episode, initial, record).ok

    def verdict(self, episode: Episode, initial: Observation, record: list[StepRecord]) -> Verdict:
        return judge(episode.goal, episode.constraints, observations(initial, record))

    @property
    def metric(self) -> Metric:
        return METRIC_OF_KIND[self.kind]


def observations(initial: Observation, record: list[StepRecord]) -> list[Observation]:
    """Every observation of an episode, first to last."""
    return [initial, *(r.observation for r in record)]


# --- scene composition ------------------------------------------------------------------------
BLOCK_COLORS = ("red", "green", "blue", "yellow", "white", "black", "purple", "orange")
BLOCK_SHAPES = ("cube", "cylinder", "triangle", "bar")
BLOCK_SIZES = ("small", "large")


def block(color: str, shape: str = "cube", size: str = "small", on: int | None = None):
    return SceneObject(kind="block", color=color, shape=shape, size=size, on=on)


def random_blocks(
    rng: random.Random,
    n: int,
    colors: list[str] | None = None,
    shapes: tuple[str, ...] = BLOCK_SHAPES,
    sizes: tuple[str, ...] = BLOCK_SIZES,
) -> list[SceneObject]:
    """``n`` blocks; with ``colors`` given, block i gets ``colors[i]``, else distinct colours."""
    chosen = colors if colors is not None else rng.sample(BLOCK_COLORS, n)
    return [block(c, rng.choice(shapes), rng.choice(sizes)) for c in chosen[:n]]

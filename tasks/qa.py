"""Embodied question answering (PaLM-E's TAMP questions q1 to q4), answered from one observation."""

from __future__ import annotations

import random
from dataclasses import dataclass

from bus.sim_messages import Observation, Scene
from tasks import thresholds as T
from tasks import world_view as W
from tasks.base import Episode, Rejected, Split, StepRecord, Task, random_blocks
from tasks.prompts import pick_template

SIDES = ("left", "right", "center")
RELATIONS = ("left of", "right of", "above", "below")  # seen from above: above = towards top
YES_POSSIBLE = "Yes, this is possible."
NOT_POSSIBLE = "No, this is not possible."


@dataclass
class ColorGoal:
    target: int


@dataclass
class SideGoal:
    target: int


@dataclass
class RelationGoal:
    a: int
    b: int
    relation: str


@dataclass
class FeasibilityGoal:
    """A sequence of ("grasp", obj) and ("place_on", obj) actions."""

    actions: list[tuple[str, int]]


class ColorQuestion(Task):
    id, kind, title = "q1", "qa", "colour"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        scene = Scene(objects=random_blocks(rng, n_objects))
        target = rng.randint(1, n_objects)
        question = pick_template(self.id, split, rng).format(e=W.entity(target))
        return Episode(self.id, seed, split, scene, question, ColorGoal(target), T.QA_STEP_BUDGET)

    def expected(self, episode: Episode, obs: Observation, probe=None) -> str:
        return W.by_id(obs, episode.goal.target).color


def side_of(x: float) -> str:
    if x < -T.CENTER_BAND:
        return "left"
    if x > T.CENTER_BAND:
        return "right"
    return "center"


def side_answer(color: str, side: str) -> str:
    where = "in the center" if side == "center" else f"on the {side} side"
    return f"The {color} object is {where} of the table."


class SideQuestion(Task):
    id, kind, title = "q2", "qa", "object-table"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        scene = Scene(objects=random_blocks(rng, n_objects))
        target = rng.randint(1, n_objects)
        color = scene.objects[target - 1].color
        question = pick_template(self.id, split, rng).format(c=color)
        return Episode(self.id, seed, split, scene, question, SideGoal(target), T.QA_STEP_BUDGET)

    def bind(self, episode: Episode, obs: Observation) -> None:
        x = W.by_id(obs, episode.goal.target).position[0]
        if abs(abs(x) - T.CENTER_BAND) < T.SIDE_MARGIN:
            raise Rejected(f"object at x={x:.3f} is too close to a side boundary")

    def expected(self, episode: Episode, obs: Observation, probe=None) -> str:
        target = W.by_id(obs, episode.goal.target)
        return side_answer(target.color, side_of(target.position[0]))


def relation_holds(a: list[float], b: list[float], relation: str) -> bool:
    return {
        "left of": a[0] < b[0],
        "right of": a[0] > b[0],
        "above": a[1] > b[1],
        "below": a[1] < b[1],
    }[relation]


def relation_margin(a: list[float], b: list[float], relation: str) -> float:
    axis = 0 if relation in ("left of", "right of") else 1
    return abs(a[axis] - b[axis])


def relation_answer(ca: str, cb: str, relation: str, holds: bool) -> str:
    if holds:
        return f"Yes, the {ca} object is {relation} the {cb} object."
    return f"No, the {ca} object is not {relation} the {cb} object."


class RelationQuestion(Task):
    id, kind, title = "q3", "qa", "object-object"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        scene = Scene(objects=random_blocks(rng, n_objects))
        a, b = rng.sample(range(1, n_objects + 1), 2)
        relation = rng.choice(RELATIONS)
        ca, cb = scene.objects[a - 1].color, scene.objects[b - 1].color
        question = pick_template(self.id, split, rng).format(a=ca, b=cb, rel=relation)
        goal = RelationGoal(a, b, relation)
        return Episode(self.id, seed, split, scene, question, goal, T.QA_STEP_BUDGET)

    def bind(self, episode: Episode, obs: Observation) -> None:
        g = episode.goal
        a, b = W.by_id(obs, g.a).position, W.by_id(obs, g.b).position
        if relation_margin(a, b, g.relation) < T.RELATION_MARGIN:
            raise Rejected("the two objects are too well aligned to tell")

    def expected(self, episode: Episode, obs: Observation, probe=None) -> str:
        g = episode.goal
        a, b = W.by_id(obs, g.a), W.by_id(obs, g.b)
        return relation_answer(
            a.color, b.color, g.relation, relation_holds(a.position, b.position, g.relation)
        )


def feasible(obs: Observation, actions: list[tuple[str, int]]) -> bool:
    """Symbolic check on the observed state: grasp needs an empty hand and a clear object;
    place needs something in hand and a clear destination."""
    holding = W.held(obs)
    covered = {o.resting_on for o in obs.objects if o.resting_on is not None and not o.in_gripper}
    if holding is not None:
        covered.discard(W.by_id(obs, holding).resting_on)
    for verb, obj in actions:
        if verb == "grasp":
            if holding is not None or obj in covered:
                return False
            resting = W.by_id(obs, obj).resting_on
            covered.discard(resting)
            holding = obj
        else:  # place_on
            if holding is None or obj == holding or obj in covered:
                return False
            covered.add(obj)
            holding = None
    return True


def actions_text(obs_colors: dict[int, str], actions: list[tuple[str, int]]) -> str:
    parts = []
    for verb, obj in actions:
        c = obs_colors[obj]
        parts.append(f"grasp the {c} object" if verb == "grasp" else f"place it on the {c} object")
    if len(parts) == 2:
        return f"{parts[0]}, then {parts[1]}"
    return ", then ".join(parts[:-1]) + f", and then {parts[-1]}"


def actions_skills(actions: list[tuple[str, int]]) -> list[str]:
    """The physical probe: the same sequence as skills, to learn the truth in the physics."""
    skills, holding = [], None
    for verb, obj in actions:
        if verb == "grasp":
            skills.append(f"pick {W.entity(obj)}")
            holding = obj
        else:
            held = W.entity(holding) if holding is not None else "nothing"
            skills.append(f"place {held} on {W.entity(obj)}")
            holding = None
    return skills


class FeasibilityQuestion(Task):
    id, kind, title = "q4", "qa", "feasibility"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        objects = random_blocks(rng, n_objects)
        ids = list(range(1, n_objects + 1))
        x, y, z = rng.sample(ids, 3)
        pattern = rng.choice(
            ("cover_then_grasp", "grasp_place", "grasp_place_grasp", "covered", "double")
        )
        if pattern == "covered":
            objects[x - 1].on = y - 1  # x starts on y: grasping y is impossible
            actions = [("grasp", y), ("place_on", z)]
        elif pattern == "cover_then_grasp":
            actions = [("grasp", x), ("place_on", y), ("grasp", y)]
        elif pattern == "grasp_place":
            actions = [("grasp", x), ("place_on", y)]
        elif pattern == "grasp_place_grasp":
            actions = [("grasp", x), ("place_on", y), ("grasp", z)]
        else:
            actions = [("grasp", x), ("grasp", y)]
        scene = Scene(objects=objects)
        colors = {i + 1: o.color for i, o in enumerate(objects)}
        question = pick_template(self.id, split, rng).format(steps=actions_text(colors, actions))
        goal = FeasibilityGoal(actions)
        return Episode(self.id, seed, split, scene, question, goal, len(actions))

    def probe_after(self, episode: Episode) -> list[str]:
        return actions_skills(episode.goal.actions)

    def expected(
        self, episode: Episode, obs: Observation, probe: list[StepRecord] | None = None
    ) -> str:
        """The truth comes from the physics: every step of the probe succeeded, or not."""
        if probe is None:
            return YES_POSSIBLE if feasible(obs, episode.goal.actions) else NOT_POSSIBLE
        ok = len(probe) == len(episode.goal.actions) and all(r.ok for r in probe)
        return YES_POSSIBLE if ok else NOT_POSSIBLE

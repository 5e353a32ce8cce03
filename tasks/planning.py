"""PaLM-E TAMP planning (p1 grasp, p2 stack), stacking onto a stack (p3), placing at a named
spot (l1) or at a table point (l2), and constraint clauses (c1 no-touch, c2 height limit, c3
centre clear) layered on top of them."""

from __future__ import annotations

import itertools
import random

from bus.sim_messages import Observation, Scene
from tasks import thresholds as T
from tasks import world_view as W
from tasks.base import Episode, Rejected, Split, Task, random_blocks
from tasks.goals import (
    CenterClear,
    Constraint,
    GraspGoal,
    MaxHeight,
    NoTouch,
    PlaceGoal,
    PointGoal,
    StackGoal,
    TowerGoal,
)
from tasks.prompts import pick_clause, pick_template, point_text, reference
from tasks.relations import target_point

PLACES = {
    "top_left": "top left corner",
    "top_right": "top right corner",
    "bottom_left": "bottom left corner",
    "bottom_right": "bottom right corner",
    "center": "center of the table",
}


def _stack_some(rng: random.Random, objects, exclude_top: set[int] = frozenset(), p: float = 0.6):
    """Put one random block on another (scene indices), so plans must clear it first."""
    if len(objects) < 3 or rng.random() > p:
        return None
    top, bottom = rng.sample([i for i in range(len(objects)) if i not in exclude_top], 2)
    objects[top].on = bottom
    return top, bottom


class GraspTask(Task):
    id, kind, title = "p1", "plan", "grasp"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        objects = random_blocks(rng, n_objects)
        target = rng.randrange(n_objects)
        if n_objects >= 2 and rng.random() < 0.6:  # something on the target: clear it first
            cover = rng.choice([i for i in range(n_objects) if i != target])
            objects[cover].on = target
        ref = reference(objects[target].color, target + 1, split)
        question = pick_template(self.id, split, rng).format(e=ref)
        scene = Scene(objects=objects)
        goal = GraspGoal(target + 1)
        return Episode(self.id, seed, split, scene, question, goal, T.GRASP_STEP_BUDGET)


class StackTask(Task):
    id, kind, title = "p2", "plan", "stack"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        objects = random_blocks(rng, n_objects)
        top, bottom = rng.sample(range(n_objects), 2)
        if n_objects >= 3 and rng.random() < 0.6:  # cover the top or the bottom block
            covered = rng.choice((top, bottom))
            cover = rng.choice([i for i in range(n_objects) if i not in (top, bottom)])
            objects[cover].on = covered
        a = reference(objects[top].color, top + 1, split)
        b = reference(objects[bottom].color, bottom + 1, split)
        question = pick_template(self.id, split, rng).format(a=a, b=b)
        scene = Scene(objects=objects)
        goal = StackGoal(top + 1, bottom + 1)
        return Episode(self.id, seed, split, scene, question, goal, T.STACK_STEP_BUDGET)

    def bind(self, episode: Episode, obs: Observation) -> None:
        if episode.goal.holds(obs):
            raise Rejected("already stacked")


class StackOntoStack(StackTask):
    """p2 onto a block that already stands on others (the tower grows: "do the same with
    the green one", "stack everything"); what stands under the bottom block stays where it
    is. The tower under the top block is two to MAX_BELOW blocks high, so a tower of every
    block is planned storey by storey. A third of the draws also cover the top block, to be
    cleared first."""

    id, kind, title = "p3", "plan", "stack onto a stack"
    MAX_BELOW = 4  # blocks already in the tower the top block goes on (5 objects: 5 high)

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        if n_objects < 3:
            raise ValueError(f"p3 needs at least 3 objects, not {n_objects}")
        objects = random_blocks(rng, n_objects)
        height = rng.randint(2, min(self.MAX_BELOW, n_objects - 1))  # the tower it goes on
        top, *tower = rng.sample(range(n_objects), height + 1)  # tower: top storey first
        for above, below in itertools.pairwise(tower):
            objects[above].on = below
        bottom = tower[0]
        others = [i for i in range(n_objects) if i != top and i not in tower]
        if others and rng.random() < 1 / 3:
            objects[rng.choice(others)].on = top
        a = reference(objects[top].color, top + 1, split)
        b = reference(objects[bottom].color, bottom + 1, split)
        question = pick_template(self.id, split, rng).format(a=a, b=b)
        goal = TowerGoal((*(i + 1 for i in reversed(tower)), top + 1))  # the tower stays put
        return Episode(
            self.id, seed, split, Scene(objects=objects), question, goal, T.STACK_STEP_BUDGET
        )

    def bind(self, episode: Episode, obs: Observation) -> None:
        *tower, _ = episode.goal.ids
        for below, above in itertools.pairwise(tower):
            if W.by_id(obs, above).resting_on != below:
                raise Rejected("the tower under the bottom block did not stand")
        super().bind(episode, obs)


# the relations an l2 point is drawn from: the targets the assistant computes for "put it
# left of / next to / between …" (tasks.relations.target_point)
POINT_RELATIONS = ("left_of", "right_of", "behind", "in_front_of", "next_to", "between")


class PointTask(Task):
    """Put an object at a table point written ``[x, y]``. The point is where the object would
    stand in a relation to other objects, drawn once the physics has settled the scene."""

    id, kind, title = "l2", "plan", "to a point"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        if n_objects < 2:
            raise ValueError(f"l2 needs at least 2 objects, not {n_objects}")
        objects = random_blocks(rng, n_objects)
        target = rng.randrange(n_objects)
        _stack_some(rng, objects, p=0.3)
        ref = reference(objects[target].color, target + 1, split)
        wording = pick_template(self.id, split, rng).replace("{e}", ref)
        goal = PointGoal(target + 1, (0.0, 0.0))  # the point is drawn in bind
        return Episode(
            self.id, seed, split, Scene(objects=objects), wording, goal, T.PLACE_STEP_BUDGET
        )

    def bind(self, episode: Episode, obs: Observation) -> None:
        rng = random.Random(episode.seed)
        subject = W.by_id(obs, episode.goal.target)
        anchors = [o for o in obs.objects if o.id != subject.id and not o.in_gripper]
        for kind in rng.sample(POINT_RELATIONS, len(POINT_RELATIONS)):
            if kind == "between" and len(anchors) < 2:
                continue
            a, b = rng.sample(anchors, 2) if kind == "between" else (rng.choice(anchors), None)
            point = target_point(kind, subject, a, obs, b)
            if point is not None:
                break
        else:
            raise Rejected("no free point next to any object")
        episode.goal = PointGoal(subject.id, (round(point[0], 2), round(point[1], 2)))
        if episode.goal.holds(obs):
            raise Rejected("already there")
        episode.question = episode.question.replace("{point}", point_text(point))


class PlaceTask(Task):
    id, kind, title = "l1", "plan", "to a place"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        objects = random_blocks(rng, n_objects)
        target = rng.randrange(n_objects)
        _stack_some(rng, objects, p=0.3)
        region = rng.choice(list(PLACES))
        ref = reference(objects[target].color, target + 1, split)
        question = pick_template(self.id, split, rng).format(e=ref, place=PLACES[region])
        scene = Scene(objects=objects)
        goal = PlaceGoal(target + 1, region)
        return Episode(self.id, seed, split, scene, question, goal, T.PLACE_STEP_BUDGET)

    def bind(self, episode: Episode, obs: Observation) -> None:
        if episode.goal.holds(obs):
            raise Rejected("already there")


class ConstrainedStack(StackTask):
    """p2 with one clause; ``constraint_id`` picks which (c1, c2 or c3)."""

    kind = "plan"

    def __init__(self, constraint_id: str) -> None:
        self.id = constraint_id
        self.title = {
            "c1": "stack, no touch",
            "c2": "stack, ≤ 2 high",
            "c3": "stack, centre clear",
        }[constraint_id]

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        objects = random_blocks(rng, n_objects)
        top, bottom = rng.sample(range(n_objects), 2)
        others = [i for i in range(n_objects) if i not in (top, bottom)]
        if self.id == "c1":
            avoid = rng.choice(others)
            constraint: Constraint = NoTouch(avoid + 1)
            clause = pick_clause("c1", split, rng).format(c=objects[avoid].color)
        elif self.id == "c2":
            under = rng.choice(others)
            objects[bottom].on = under  # stacking on top would make three
            constraint = MaxHeight()
            clause = pick_clause("c2", split, rng)
        else:
            constraint = CenterClear()
            clause = pick_clause("c3", split, rng)
            if others:
                objects[rng.choice(others)].position = [0.0, 0.0]  # something starts there
        a = reference(objects[top].color, top + 1, split)
        b = reference(objects[bottom].color, bottom + 1, split)
        base = pick_template("p2", split, rng).format(a=a, b=b).rstrip(".?")
        question = f"{base} {clause}."
        budget = T.STACK_STEP_BUDGET + 2
        scene = Scene(objects=objects)
        goal = StackGoal(top + 1, bottom + 1)
        return Episode(
            self.id, seed, split, scene, question, goal, budget, constraints=[constraint]
        )

    def bind(self, episode: Episode, obs: Observation) -> None:
        super().bind(episode, obs)
        for c in episode.constraints:
            if isinstance(c, MaxHeight) and W.max_stack_height(obs) > c.height:
                raise Rejected("the scene already breaks the height limit")
